"""Scene selections on the FEM nodes: supports (at rest or moving), symmetry planes, loads, initial velocities.

Selections act on the in-plane position (x, y) of the nodes of material elements (not a notch's slot,
notches.slot); in 3D every node through the thickness at that position is selected. point -> the one in-plane node position nearest to the point; box -> nodes inside
(inclusive); edge -> nodes on the outer edge (of `body`, else of the bodies' bounding box) whose
coordinate along the edge lies in `span` (inclusive, tolerance 1e-9 of the model size); a zero-length
span -> the one node position of that edge nearest to the point. A point acts as one point: holding
every node around it would clamp the rotation there. At a tie the position of smallest coordinates
(x, then y) is taken: the point moves by at most half a node spacing (h / (2 order); 0 where a node
lies on it). A `fixed` support holds displacements only (no node has a rotation): on one node
position it would be a pin, and is refused by name (use pinned, or select several nodes). Edge loads
are a uniform traction over the part of the edge inside `span`, as consistent nodal forces (Gauss rule on the
overlap of each element facet with the span: exact for partial facets); point and box loads are
split equally among the selected nodes.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from particle.core.nearest import nearest
from particle.core.ramp import ramp, ramp_integral
from particle.core.scene import Body, History, Scene, SceneError, Selection
from .mesh import FemMesh

AXES = {"x": 0, "y": 1, "z": 2}
EDGE_AXIS = {"top": (1, 1), "bottom": (1, 0), "left": (0, 0), "right": (0, 1)}  # (normal axis, max?)


def _box(scene: Scene, body: str | None) -> tuple[float, float, float, float]:
    bodies = [scene.bodies[body]] if body else list(scene.bodies.values())
    return (min(b.origin[0] for b in bodies), min(b.origin[1] for b in bodies),
            max(b.origin[0] + b.size[0] for b in bodies), max(b.origin[1] + b.size[1] for b in bodies))


def _tol(scene: Scene) -> float:
    x0, y0, x1, y1 = _box(scene, None)
    return 1e-9 * max(x1 - x0, y1 - y0)


def _edge_line(scene: Scene, edge: str, body: str | None) -> tuple[int, float]:
    """(normal axis, coordinate) of the selected outer edge."""
    axis, upper = EDGE_AXIS[edge]
    box = _box(scene, body)
    return axis, box[axis + 2] if upper else box[axis]


def select_nodes(fm: FemMesh, sel: Selection, scene: Scene) -> np.ndarray:
    """Indices of the nodes a selection picks (sorted, unique)."""
    xy = fm.nodes[:, :2]
    tol = _tol(scene)
    ok = fm.solid_nodes
    if sel.body:
        x0, y0, x1, y1 = _box(scene, sel.body)
        ok &= (xy[:, 0] >= x0 - tol) & (xy[:, 0] <= x1 + tol) & (xy[:, 1] >= y0 - tol) & (xy[:, 1] <= y1 + tol)
    if sel.kind == "point":
        pick = _nearest_position(xy, np.where(ok, np.hypot(*(xy - np.asarray(sel.point)).T), np.inf), tol)
    elif sel.kind == "box":
        x0, y0, x1, y1 = sel.box
        pick = ok & (xy[:, 0] >= x0 - tol) & (xy[:, 0] <= x1 + tol) & (xy[:, 1] >= y0 - tol) & (xy[:, 1] <= y1 + tol)
    else:
        axis, at = _edge_line(scene, sel.edge, sel.body)
        pick = ok & (np.abs(xy[:, axis] - at) <= tol)
        if sel.span is not None:
            s = xy[:, 1 - axis]
            if sel.span[1] - sel.span[0] <= tol:
                pick = _nearest_position(xy, np.where(pick, np.abs(s - sel.span[0]), np.inf), tol)
            else:
                pick &= (s >= sel.span[0] - tol) & (s <= sel.span[1] + tol)
    return np.flatnonzero(pick)


def _nearest_position(xy: np.ndarray, dist: np.ndarray, tol: float) -> np.ndarray:
    """Mask of the nodes at the one in-plane position of smallest `dist` (inf: not a candidate; none if
    all are); at a tie within tol the position of smallest (x, y)."""
    if not np.isfinite(dist.min()):
        return np.zeros(len(xy), bool)
    at = xy[nearest(dist, xy, tol)]
    return np.all(np.abs(xy - at) <= tol, axis=1)


def support_dofs(fm: FemMesh, scene: Scene) -> dict[str, dict[int, np.ndarray]]:
    """Per support: direction -> the DOFs it holds (fixed and pinned hold every direction, z included in 3D)."""
    out = {}
    for name, sup in scene.supports.items():
        nodes = select_nodes(fm, sup.select, scene)
        if nodes.size == 0:
            raise SceneError(f"supports.{name}.select", sup.select, "selects no FEM node")
        if sup.kind == "fixed" and len(np.unique(np.round(fm.nodes[nodes, :2] / _tol(scene)), axis=0)) == 1:
            raise SceneError(f"supports.{name}.kind", sup.kind, "holds one FEM node position, which has no "
                             "rotation to fix: allowed there pinned or roller (or select several nodes for fixed)")
        dirs = range(fm.dim) if sup.kind in ("fixed", "pinned") else [AXES[d] for d in sup.dofs]
        out[name] = {k: fm.dim * nodes + k for k in dirs}
    return out


def fixed_dofs(fm: FemMesh, scene: Scene) -> np.ndarray:
    """Boolean mask of constrained DOFs (supports and symmetry planes)."""
    fixed = np.zeros(fm.n_dofs, bool)
    tol = _tol(scene)
    for s in scene.symmetry.values():
        k = AXES[s.axis]
        fixed[fm.dim * np.flatnonzero(np.abs(fm.nodes[:, k] - s.at) <= tol) + k] = True
    for held in support_dofs(fm, scene).values():
        for dofs in held.values():
            fixed[dofs] = True
    return fixed


@dataclass(frozen=True)
class Motion:
    """Held DOFs moving at velocity[k] r(t) (particle.core.ramp, duration `ramp`): u = velocity R(t)."""
    dofs: np.ndarray
    velocity: np.ndarray
    ramp: float

    def displacement(self, t: float) -> np.ndarray:
        return self.velocity * ramp_integral(t, self.ramp)

    def speed(self, t: float) -> np.ndarray:
        return self.velocity * ramp(t, self.ramp)


def motions(fm: FemMesh, scene: Scene) -> list[Motion]:
    """The moving supports as prescribed motions of their held DOFs. A DOF held at rest by another
    support or a symmetry plane, or moved at another velocity, is refused by name."""
    held = support_dofs(fm, scene)
    rest = fixed_dofs(fm, dataclasses.replace(scene, supports={n: s for n, s in scene.supports.items()
                                                               if s.velocity == (0.0, 0.0)}))
    out, taken = [], {}
    for name, sup in scene.supports.items():
        if sup.velocity == (0.0, 0.0):
            continue
        dofs = np.concatenate([held[name][k] for k in sorted(held[name]) if k < 2])
        vel = np.concatenate([np.full(len(held[name][k]), sup.velocity[k]) for k in sorted(held[name]) if k < 2])
        if rest[dofs[vel != 0.0]].any():
            raise SceneError(f"supports.{name}.velocity", list(sup.velocity),
                             "moves DOFs that another support or a symmetry plane holds at rest")
        for d, v in zip(dofs[vel != 0.0].tolist(), vel[vel != 0.0].tolist()):
            if taken.setdefault(d, (name, v, sup.velocity_ramp))[1:] != (v, sup.velocity_ramp):
                raise SceneError(f"supports.{name}.velocity", list(sup.velocity),
                                 f"moves DOFs that support '{taken[d][0]}' moves differently")
        out.append(Motion(dofs, vel, sup.velocity_ramp))
    return out


def lagrange_1d(order: int, s: np.ndarray) -> np.ndarray:
    """(len(s), order+1) equispaced Lagrange shape functions on [0, 1]."""
    nodes = np.linspace(0.0, 1.0, order + 1)
    out = np.ones((len(s), order + 1))
    for i in range(order + 1):
        for j in range(order + 1):
            if j != i:
                out[:, i] *= (s - nodes[j]) / (nodes[i] - nodes[j])
    return out


def line_weights(a: float, n_el: int, h: float, order: int, span: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Node coordinates of a 1D Lagrange mesh on [a, a + n_el h] and int_span N_i ds (exact)."""
    s = a + np.arange(n_el * order + 1) * h / order
    w = np.zeros(len(s))
    g, gw = np.polynomial.legendre.leggauss(order + 1)
    for e in range(n_el):
        lo, hi = max(a + e * h, span[0]), min(a + (e + 1) * h, span[1])
        if hi <= lo:
            continue
        x = (lo + hi) / 2.0 + (hi - lo) / 2.0 * g
        N = lagrange_1d(order, (x - a - e * h) / h)
        w[e * order:(e + 1) * order + 1] += (gw * (hi - lo) / 2.0) @ N
    return s, w


def _body_edge(b: Body, axis: int, at: float, tol: float) -> bool:
    return abs(b.origin[axis] - at) <= tol or abs(b.origin[axis] + b.size[axis] - at) <= tol


def edge_load_weights(fm: FemMesh, sel: Selection, scene: Scene, field: str) -> np.ndarray:
    """Per-node fraction of an edge load (sums to 1): uniform traction over edge ∩ span."""
    axis, at = _edge_line(scene, sel.edge, sel.body)
    tol = _tol(scene)
    along = 1 - axis
    frac = np.zeros(fm.n_nodes)
    bodies = [scene.bodies[sel.body]] if sel.body else list(scene.bodies.values())
    for b in bodies:
        if not _body_edge(b, axis, at, tol):
            continue
        a0, length = b.origin[along], b.size[along]
        n_el = round(length / fm.h)
        s, w = line_weights(a0, n_el, fm.h, fm.order, sel.span or (a0, a0 + length))
        pts = np.zeros((len(s), fm.dim))
        pts[:, along], pts[:, axis] = s, at
        if fm.dim == 3:
            bz = fm.thickness
            z, wz = line_weights(-bz / 2.0, fm.nz, bz / fm.nz, fm.order, (-bz / 2.0, bz / 2.0))
            pts = np.repeat(pts, len(z), axis=0)
            pts[:, 2] = np.tile(z, len(s))
            w = np.outer(w, wz).ravel()
        idx = _node_index(fm, pts[w != 0], tol)
        np.add.at(frac, idx, w[w != 0])
    if frac.sum() <= 0:
        raise SceneError(field, sel, "edge ∩ span has zero length: no FEM facet to carry the traction")
    return frac / frac.sum()


def _node_index(fm: FemMesh, pts: np.ndarray, tol: float) -> np.ndarray:
    from scipy.spatial import cKDTree
    d, idx = cKDTree(fm.nodes).query(pts)
    if np.any(d > max(tol, 1e-9 * fm.h)):
        raise RuntimeError("edge load node not found in the mesh")
    return idx


def load_vectors(fm: FemMesh, scene: Scene) -> list[tuple[np.ndarray, History]]:
    """Per load: (nodal force vector at history factor 1 [N], history)."""
    out = []
    for name, ld in scene.loads.items():
        field = f"loads.{name}.select"
        if ld.select.kind == "edge":
            frac = edge_load_weights(fm, ld.select, scene, field)
        else:
            nodes = select_nodes(fm, ld.select, scene)
            if nodes.size == 0:
                raise SceneError(field, ld.select, "selects no FEM node")
            frac = np.zeros(fm.n_nodes)
            frac[nodes] = 1.0 / nodes.size
        f = np.zeros((fm.n_nodes, fm.dim))
        f[:, 0], f[:, 1] = frac * ld.force * ld.direction[0], frac * ld.force * ld.direction[1]
        out.append((f.ravel(), ld.history))
    return out


def initial_velocity(fm: FemMesh, scene: Scene) -> np.ndarray:
    """Initial velocity per DOF [m/s] (in-plane components; z stays 0)."""
    v = np.zeros((fm.n_nodes, fm.dim))
    for iv in scene.initial_velocity.values():
        v[select_nodes(fm, iv.select, scene), :2] = iv.value
    return v.ravel()
