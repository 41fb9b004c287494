"""Scene bodies -> one structured scikit-fem mesh and its scalar Lagrange basis.

Element edge h = body spacing / solver.fem_refine. 2D elements live in the (x, y) plane (plane
stress, thickness = body thickness); 3D elements extrude the bodies through the thickness,
z in [-b/2, b/2], with nz = max(1, round(b / h)) layers. Nodes = the scalar basis' DOF locations
(vertices, edge, face and cell nodes of the Lagrange element); vector DOF of node n, direction c is
dim * n + c.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import skfem as fe

from particle.core.scene import Scene, SceneError

# name -> (dimension, polynomial order, mesh class, element class, Gauss points per direction)
ELEMENTS = {
    "quad2": (2, 2, fe.MeshQuad, fe.ElementQuad2, 3),
    "quad1": (2, 1, fe.MeshQuad, fe.ElementQuad1, 2),
    "hex2": (3, 2, fe.MeshHex, fe.ElementHex2, 3),
    "hex1": (3, 1, fe.MeshHex, fe.ElementHex1, 2),
}


@dataclass
class FemMesh:
    element: str
    dim: int
    order: int
    h: float                 # in-plane element edge [m]
    thickness: float         # out-of-plane width b [m] (2D: weight factor; 3D: extrusion depth)
    nz: int                  # element layers through the thickness (1 in 2D)
    basis: fe.CellBasis      # scalar basis with the tensor Gauss rule
    nodes: np.ndarray        # (n_nodes, dim) coordinates
    conn: np.ndarray         # (n_elements, n_local) node indices
    body: np.ndarray         # (n_elements,) index into body_names
    body_names: list[str]
    qp: np.ndarray           # (n_elements * n_qp, dim) quadrature point coordinates
    qp_ref: np.ndarray       # (dim, n_qp) reference coordinates of the Gauss rule on [0, 1]^dim
    void: np.ndarray | None = None   # (n_elements,) True: no material (a notch's slot, notches.slot)

    @property
    def n_nodes(self) -> int:
        return len(self.nodes)

    @property
    def n_dofs(self) -> int:
        return self.dim * len(self.nodes)

    @property
    def n_elements(self) -> int:
        return len(self.conn)

    @property
    def n_qp(self) -> int:
        return self.qp_ref.shape[1]

    @property
    def solid(self) -> np.ndarray:
        """(n_elements,) True where the element holds material (not `void`)."""
        return np.ones(self.n_elements, bool) if self.void is None else ~self.void

    @property
    def solid_nodes(self) -> np.ndarray:
        """(n_nodes,) True on the nodes of a material element: the only ones a selection or probe picks."""
        out = np.zeros(self.n_nodes, bool)
        out[self.conn[self.solid].ravel()] = True
        return out


def gauss_rule(dim: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Tensor Gauss-Legendre rule with n points per direction on the reference cell [0, 1]^dim."""
    x, w = np.polynomial.legendre.leggauss(n)
    x, w = (x + 1.0) / 2.0, w / 2.0
    X = np.array([g.ravel() for g in np.meshgrid(*[x] * dim, indexing="ij")])
    W = np.prod([g.ravel() for g in np.meshgrid(*[w] * dim, indexing="ij")], axis=0)
    return X, W


def build_mesh(scene: Scene) -> FemMesh:
    """The mesh of all scene bodies (shared nodes on common edges), element and rule from scene.solver."""
    name = scene.solver.fem_element
    if name not in ELEMENTS:
        raise SceneError("solver.fem_element", name, f"must be one of {', '.join(ELEMENTS)}")
    dim, order, mesh_cls, elem_cls, ngauss = ELEMENTS[name]
    h = scene.spacing / scene.solver.fem_refine
    b = scene.thickness
    nz = max(1, round(b / h))
    meshes, body = [], []
    for k, bd in enumerate(scene.bodies.values()):
        nx, ny = (n * scene.solver.fem_refine for n in bd.shape)
        axes = [np.linspace(bd.origin[0], bd.origin[0] + bd.size[0], nx + 1),
                np.linspace(bd.origin[1], bd.origin[1] + bd.size[1], ny + 1)]
        if dim == 3:
            axes.append(np.linspace(-b / 2.0, b / 2.0, nz + 1))
        m = mesh_cls.init_tensor(*axes)
        meshes.append(m)
        body.append(np.full(m.nelements, k))
    mesh = meshes[0]
    for m in meshes[1:]:
        mesh = mesh + m          # skfem joins meshes and merges coincident vertices, keeping element order
    X, W = gauss_rule(dim, ngauss)
    basis = fe.Basis(mesh, elem_cls(), quadrature=(X, W))
    qp = basis.mapping.F(X)                                  # (dim, n_el, n_qp)
    return FemMesh(
        element=name, dim=dim, order=order, h=h, thickness=b, nz=nz if dim == 3 else 1,
        basis=basis, nodes=basis.doflocs.T.copy(), conn=basis.element_dofs.T.copy(),
        body=np.concatenate(body), body_names=list(scene.bodies),
        qp=qp.reshape(dim, -1).T.copy(), qp_ref=X,
    )
