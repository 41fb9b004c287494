"""Quasi-static cohesive crack in a notched beam (Hillerborg, Modeer & Petersson 1976, the fictitious crack):
a linear elastic plane-stress continuum (scikit-fem, 'quad2' 9-node or 'quad1' 4-node elements) split
along the crack line x = x_n, its two faces joined along the ligament by a cohesive interface, solved by
Newton under CMOD control.

Interface (per unit area, lumped at the face nodes: trapezoid rule on 'quad1' edges, Simpson on 'quad2'
edges, which keeps a stiff interface free of traction oscillations; Schellekens & de Borst 1993): normal
traction sigma(w) of the opening w = u_x(right) - u_x(left), tangential traction K0 s of the slip s (mode I;
the slip stays elastic). sigma = K0 w until sigma = f_t (w_0 = f_t / K0, the penalty of an initially
rigid crack, K0 = PENALTY E / depth), then the law sigma_law(w - w_0) on loading (w >= kappa = max w), the
secant sigma(kappa) w / kappa on unloading, K0 w in contact (w < 0). The energy dissipated per area at
full separation is G_F + f_t w_0 / 2 (w_0 / w_c ~ 1e-5 for concrete).

Solution: the bulk is linear, so it is condensed once onto the interface, load and CMOD dofs
(S = K_BB - K_BI K_II^-1 K_IB, one sparse LU); Newton then runs on that small dense system with the load
P as unknown and the constraint CMOD(u) = target (bordered: [[S + K_coh, -g], [c^T, 0]]), the target
raised in equal steps, a step halved when Newton does not converge.
Supports and load act on one node each (a point load on the crack line is shared by its two face nodes);
no rotation is held. Self-weight is not applied.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import skfem as fe
from scipy.sparse.linalg import splu
from skfem.models.elasticity import lame_parameters, linear_elasticity

from particle.core.scene import SceneError

from .beam import Beam

ELEMENTS = {"quad1": fe.ElementQuad1, "quad2": fe.ElementQuad2}
PENALTY = 1.0e4          # K0 = PENALTY * E / depth [Pa/m]
TOL = 1.0e-9             # Newton: |residual| <= TOL * f_t * thickness * ligament
MAX_ITER = 30


def axis(lo: float, hi: float, h: float, keys) -> np.ndarray:
    """Coordinates from lo to hi through every key inside, each interval cut in equal parts <= h."""
    pts = np.unique(np.round([lo, hi, *[k for k in keys if lo < k < hi]], 12))
    segs = [np.linspace(a, b, max(1, int(np.ceil((b - a) / h - 1e-9))) + 1)[:-1] for a, b in zip(pts[:-1], pts[1:])]
    return np.append(np.concatenate(segs), hi)


@dataclass
class Part:
    """One side of the crack line: its basis, the dof locations and components, the first global dof."""
    basis: fe.CellBasis
    locs: np.ndarray      # (n_dofs, 2)
    comp: np.ndarray      # (n_dofs,) 0 = x, 1 = y
    offset: int

    def dof(self, at, c: int) -> tuple[int, float]:
        """Global index of the component c dof nearest `at`, and its distance from `at` [m]."""
        own = np.flatnonzero(self.comp == c)
        dist = np.hypot(*(self.locs[own] - np.asarray(at)).T)
        k = int(np.argmin(dist))
        return self.offset + int(own[k]), float(dist[k])

    def line(self, x: float, c: int) -> tuple[np.ndarray, np.ndarray]:
        """(y, global dof) of the component c dofs on the line x, sorted by y."""
        on = np.flatnonzero((np.abs(self.locs[:, 0] - x) <= 1e-9 * max(1.0, abs(x))) & (self.comp == c))
        order = np.argsort(self.locs[on, 1])
        return self.locs[on[order], 1], self.offset + on[order]


def _part(xs: np.ndarray, ys: np.ndarray, element: str, offset: int) -> Part:
    basis = fe.Basis(fe.MeshQuad.init_tensor(xs, ys), fe.ElementVector(ELEMENTS[element]()))
    comp = np.zeros(basis.N, dtype=int)
    comp[basis.split_indices()[1]] = 1
    return Part(basis, basis.doflocs.T.copy(), comp, offset)


def _weights(ys: np.ndarray, nodes_y: np.ndarray, beam: Beam, element: str) -> np.ndarray:
    """Lumped interface length per face node on the line (trapezoid / Simpson on each ligament edge) [m]."""
    w = np.zeros(len(nodes_y))
    rule = {"quad1": ((0.0, 0.5), (1.0, 0.5)), "quad2": ((0.0, 1 / 6), (0.5, 2 / 3), (1.0, 1 / 6))}[element]
    for a, b in zip(ys[:-1], ys[1:]):
        if any(lo - 1e-12 <= a and b <= hi + 1e-12 for lo, hi in beam.notches):
            continue
        for s, wt in rule:
            w[np.argmin(np.abs(nodes_y - (a + s * (b - a))))] += wt * (b - a)
    return w


@dataclass
class Model:
    beam: Beam
    element: str
    h: float
    n_elements: int
    n_dofs: int
    S: np.ndarray          # condensed stiffness on the kept dofs B
    g: np.ndarray          # load direction on B (weights sum to 1, sign of the load)
    c: np.ndarray          # CMOD = c . u_B
    pairs: np.ndarray      # (n_pairs, 4) indices into B: left x, right x, left y, right y
    area: np.ndarray       # (n_pairs,) interface area per pair [m2]
    K0: float
    offsets: dict          # name -> distance from the asked point to the node used [m]


def build(beam: Beam, h: float, element: str = "quad2") -> Model:
    """Mesh, stiffness, interface and the condensation onto the interface, load and CMOD dofs."""
    if element not in ELEMENTS:
        raise SceneError("--element", element, f"must be one of {', '.join(ELEMENTS)}")
    if not h > 0.0:
        raise SceneError("--h", h, "must be > 0 [m]")
    (x0, y0), (lx, ly) = beam.origin, beam.size
    points = [p.at for p in (*beam.supports, beam.load)] + list(beam.cmod)
    ys = axis(y0, y0 + ly, h, [y for lo_hi in beam.notches for y in lo_hi] + [p[1] for p in points])
    left = _part(axis(x0, beam.x_n, h, [p[0] for p in points]), ys, element, 0)
    right = _part(axis(beam.x_n, x0 + lx, h, [p[0] for p in points]), ys, element, left.basis.N)
    lam, mu = lame_parameters(beam.E, beam.nu)
    lam = 2.0 * lam * mu / (lam + 2.0 * mu)                       # plane stress
    K = sp.block_diag([fe.asm(linear_elasticity(lam, mu), p.basis) * beam.thickness for p in (left, right)],
                      format="csr")

    def nearest(name: str, at, c: int, first: bool = True) -> int:
        """The dof nearest `at` on its side of the crack line (on the line: left if `first`)."""
        part = left if at[0] < beam.x_n or (at[0] == beam.x_n and first) else right
        dof, offsets[name] = part.dof(at, c)
        return dof

    offsets: dict[str, float] = {}
    fixed = [nearest(p.name, p.at, c) for p in beam.supports for c in p.dofs]
    on_line = abs(beam.load.at[0] - beam.x_n) <= 1e-12 * lx
    load = [nearest("load", beam.load.at, beam.load.dofs[0], first)
            for first in ((True, False) if on_line else (True,))]
    cmod = [nearest("cmod_0", beam.cmod[0], 0, True), nearest("cmod_1", beam.cmod[1], 0, False)]
    (yl, lx_), (_, rx) = left.line(beam.x_n, 0), right.line(beam.x_n, 0)
    (_, ly_), (_, ry) = left.line(beam.x_n, 1), right.line(beam.x_n, 1)
    wts = _weights(ys, yl, beam, element)
    keep = wts > 0.0
    pair_dofs = np.stack([lx_, rx, ly_, ry], axis=1)[keep]
    B = np.unique(np.concatenate([pair_dofs.ravel(), load, cmod]))
    if np.intersect1d(B, fixed).size:
        raise SceneError("supports", [p.name for p in beam.supports], "a support on the ligament, the load or a "
                         "CMOD point is not implemented by the cohesive reference")
    free = np.setdiff1d(np.arange(K.shape[0]), fixed)
    inner = np.setdiff1d(free, B)
    lu = splu(K[inner][:, inner].tocsc())
    K_IB = K[inner][:, B].toarray()
    S = K[B][:, B].toarray() - K[B][:, inner] @ lu.solve(K_IB)
    where = {d: k for k, d in enumerate(B)}
    g = np.zeros(len(B))
    for d in load:
        g[where[d]] += beam.load_sign / len(load)
    c = np.zeros(len(B))
    c[where[cmod[1]]] += 1.0
    c[where[cmod[0]]] -= 1.0
    n_el = sum(p.basis.mesh.t.shape[1] for p in (left, right))
    return Model(beam, element, h, n_el, K.shape[0], 0.5 * (S + S.T), g, c, np.vectorize(where.get)(pair_dofs),
                 wts[keep] * beam.thickness, PENALTY * beam.E / ly, offsets)
