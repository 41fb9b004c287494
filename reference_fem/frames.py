"""VTU frames of the FEM state: every element split into order^dim linear sub-cells on its nodes.

Point data: displacement, velocity (3 components). Cell data per sub-cell: the mean of the element's
quadrature-point values that fall inside the sub-cell: stress components, von Mises stress,
equivalent plastic strain, damage (crack band).
"""
from __future__ import annotations

import itertools

import numpy as np
import scipy.sparse as sp

from .mesh import FemMesh
from .plasticity import von_mises

NAMES = {2: ("xx", "yy", "xy"), 3: ("xx", "yy", "zz", "xy", "yz", "xz")}


def subcells(fm: FemMesh) -> tuple[str, np.ndarray, sp.csr_matrix]:
    """(meshio cell type, sub-cell connectivity, averaging matrix sub-cells x quadrature points)."""
    p, d, ne, nq = fm.order, fm.dim, fm.n_elements, fm.n_qp
    x = fm.nodes[fm.conn]                                          # (ne, nl, d)
    lo, step = x.min(axis=1), (x.max(axis=1) - x.min(axis=1)) / p
    lat = np.rint((x - lo[:, None]) / step[:, None]).astype(int)   # lattice index of each local node
    lut = np.zeros((ne,) + (p + 1,) * d, int)
    lut[(np.repeat(np.arange(ne), x.shape[1]), *lat.reshape(-1, d).T)] = fm.conn.ravel()
    square = [(0, 0), (1, 0), (1, 1), (0, 1)]
    corners = square if d == 2 else [c + (0,) for c in square] + [c + (1,) for c in square]
    cells = []
    for ijk in itertools.product(range(p), repeat=d):
        cells.append(np.stack([lut[(np.arange(ne), *(np.add(ijk, c)))] for c in corners], axis=1))
    cells = np.stack(cells, axis=1).reshape(-1, len(corners))      # sub-cell = e * p^d + local
    xq = fm.qp.reshape(ne, nq, d)
    sq = np.clip(np.floor((xq - lo[:, None]) / step[:, None] + 1e-9).astype(int), 0, p - 1)
    local = np.ravel_multi_index(tuple(sq.reshape(-1, d).T), (p,) * d)
    rows = np.repeat(np.arange(ne), nq) * p ** d + local
    A = sp.csr_matrix((np.ones(ne * nq), (rows, np.arange(ne * nq))), shape=(ne * p ** d, ne * nq))
    A = sp.diags(1.0 / np.asarray(A.sum(axis=1)).ravel()) @ A
    return ("quad" if d == 2 else "hexahedron"), cells, A.tocsr()


def frame_data(fm: FemMesh, A: sp.csr_matrix, u: np.ndarray, v: np.ndarray, sigma: np.ndarray,
               ebar: np.ndarray | None, damage: np.ndarray | None = None) -> tuple[dict, dict]:
    """(point_data, cell_data) for particle.core.output.FrameWriter.write (one cell block)."""
    pad = lambda a: np.column_stack([a.reshape(-1, fm.dim), np.zeros((fm.n_nodes, 3 - fm.dim))])
    point = {"displacement": pad(u), "velocity": pad(v)}
    cell = {f"stress_{n}": [A @ sigma[:, k]] for k, n in enumerate(NAMES[fm.dim])}
    cell["von_mises"] = [A @ von_mises(sigma)]
    cell["eq_plastic_strain"] = [A @ ebar if ebar is not None else np.zeros(A.shape[0])]
    cell["damage"] = [A @ damage if damage is not None else np.zeros(A.shape[0])]
    return point, cell
