"""Scene probes as functions of the FEM state. A probe reads the nearest nodes or points of material
elements (a notch's slot, notches.slot, holds none).

- displacement / velocity at a point: mean over the nodes nearest to it (in 3D: through the thickness).
- rotation: (dv/dx - du/dy) / 2 at the nearest quadrature point(s).
- bond_stress / particle_stress: normal_x|xx -> sigma_xx, normal_y|yy -> sigma_yy, shear_*|xy -> sigma_xy
  at the nearest quadrature point(s); bond_strain the same strains (tensor shear eps_xy = gamma_xy / 2).
- section_force on line x = a (or y = a): the line is snapped to the nearest element boundary; the
  force is the sum, over the nodes on the line, of the internal nodal forces of the elements on the
  low side (x < a): normal -> along x (= int sigma_xx dA, tension positive), shear -> along y
  (= int sigma_xy dA). This is the stress resultant in the weak (work-conjugate) sense; it is exact
  for a static state and needs no stress extrapolation to the line.
- a rigid body's contact force, displacement, velocity, rotation: its record (`particle.core.contact`).
- energy: kinetic, strain (elastic), dissipated (plastic work, fracture), external, error = KE + SE + D - Wext.
- opening: u(p2) - u(p1), each the mean over the nodes nearest to the point; component x, y or normal
  (along the unit vector from p1 to p2) [m].
- reaction: the force the support exerts on the body, summed over its held DOFs in that direction:
  R = f_int - f_ext on those DOFs (static: the held nodes' own inertia is the support's) [N], split
  evenly on a DOF that several supports hold (their reactions sum to the total); 2D forces carry the
  thickness, so this is over the full width.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.sparse as sp

from particle.core.contact import RECORD, record_entry
from particle.core.scene import Probe, Scene, SceneError
from .mesh import FemMesh


@dataclass
class State:
    u: np.ndarray
    v: np.ndarray
    eps: np.ndarray            # (n_qp, ncomp) engineering shear
    sigma: np.ndarray          # (n_qp, ncomp)
    energy: dict[str, float]
    f_int: np.ndarray | None = None    # (n_dofs,) internal nodal forces B^T (w sigma)
    f_ext: np.ndarray | None = None    # (n_dofs,) applied loads
    rigid: np.ndarray | None = None    # the rigid bodies' records (`particle.core.contact.RECORD` entries each)


COMPONENT = {"normal_x": "xx", "normal_y": "yy", "shear_x": "xy", "shear_y": "xy", "xx": "xx", "yy": "yy", "xy": "xy"}


def voigt_index(dim: int, comp: str) -> int:
    return {"xx": 0, "yy": 1, "xy": 2 if dim == 2 else 3}[comp]


def _nearest(points: np.ndarray, at, tol: float, solid: np.ndarray) -> np.ndarray:
    """The points nearest to `at` (in-plane) among those `solid` (of material elements)."""
    d = np.where(solid, np.hypot(*(points[:, :2] - np.asarray(at)).T), np.inf)
    return np.flatnonzero(d <= d.min() + tol)


def _spin_row(fm: FemMesh, grads: np.ndarray, qps: np.ndarray) -> sp.csr_matrix:
    """Row over DOFs: mean over qps of (dv/dx - du/dy) / 2."""
    row = np.zeros(fm.n_dofs)
    for q in qps:
        e, k = divmod(int(q), fm.n_qp)
        g = grads[e, k]
        np.add.at(row, fm.dim * fm.conn[e] + 1, 0.5 * g[0] / len(qps))
        np.add.at(row, fm.dim * fm.conn[e] + 0, -0.5 * g[1] / len(qps))
    return sp.csr_matrix(row)


def _section_row(fm: FemMesh, B: sp.csr_matrix, probe: Probe, w: np.ndarray, ncomp: int) -> np.ndarray:
    """Vector s with section force = s @ sigma.ravel()."""
    axis, at = {"x": 0, "y": 1}[probe.line[0]], probe.line[1]
    verts = np.unique(fm.basis.mesh.p[axis].round(12))
    at = verts[np.argmin(np.abs(verts - at))]
    tol = 1e-9 * fm.h
    on_line = np.flatnonzero(np.abs(fm.nodes[:, axis] - at) <= tol)
    direction = axis if probe.component == "normal" else 1 - axis
    cols = B.tocsc()[:, fm.dim * on_line + direction]
    s = np.asarray(cols.sum(axis=1)).ravel()
    centroid = fm.nodes[fm.conn, axis].mean(axis=1)
    low = np.repeat(centroid < at, fm.n_qp * ncomp)
    return s * low * np.repeat(w, ncomp)


def _opening_row(fm: FemMesh, probe: Probe, tol: float) -> np.ndarray:
    """Row over DOFs: opening = row @ u."""
    (p1, p2) = probe.between
    e = np.subtract(p2, p1) / np.hypot(*np.subtract(p2, p1))
    comp = {"x": (1.0, 0.0), "y": (0.0, 1.0), "normal": tuple(e)}[probe.component]
    row = np.zeros(fm.n_dofs)
    ends = [_nearest(fm.nodes, pt, tol, fm.solid_nodes) for pt in (p1, p2)]
    if np.array_equal(np.sort(ends[0]), np.sort(ends[1])):
        raise SceneError(f"probes.{probe.name}.between", [list(p1), list(p2)], "both points are nearest the same "
                         f"node(s): the opening would read 0; put them at least a node spacing apart")
    for sign, nodes in zip((-1.0, 1.0), ends):
        for k in range(2):
            np.add.at(row, fm.dim * nodes + k, sign * comp[k] / len(nodes))
    return row


ENERGIES = ("kinetic", "strain", "dissipated", "external", "error")
BLOCKS = ("u", "v", "eps", "sigma", "f_int", "f_ext", "energy", "rigid")   # the state vector z, end to end


@dataclass
class ProbeMap:
    """Every probe as one row of a sparse map over the state vector z = (u, v, eps, sigma, f_int, f_ext,
    energies `ENERGIES`, the rigid bodies' records `particle.core.contact.RECORD` each), the blocks end to
    end from `offsets`: values = P z. The compiled step (`compiled.record`, scenes without rigid bodies:
    an empty last block) applies the same map in the same order."""
    names: list[str]
    P: sp.csr_matrix
    offsets: np.ndarray         # (len(BLOCKS) + 1,) start of each block in z

    def z(self, s: State) -> np.ndarray:
        parts = [s.u, s.v, s.eps, s.sigma, s.f_int, s.f_ext, [s.energy.get(k, 0.0) for k in ENERGIES],
                 s.rigid]
        out = np.zeros(self.offsets[-1])
        for k, a in enumerate(parts):
            if a is not None:
                out[self.offsets[k]:self.offsets[k + 1]] = np.ravel(a)
        return out

    def __call__(self, s: State) -> np.ndarray:
        return self.P @ self.z(s)


def probe_map(fm: FemMesh, probes: dict[str, Probe], B: sp.csr_matrix, w: np.ndarray, grads: np.ndarray,
              tol: float, supports: dict[str, dict[int, np.ndarray]] | None = None,
              scene: Scene | None = None) -> ProbeMap:
    """The probes' rows over z (`ProbeMap`; `supports`: name -> direction -> held DOFs; `scene`: its
    rigid bodies, for a body's probes)."""
    ncomp = B.shape[0] // len(w)
    nd, nq = fm.n_dofs, len(w) * ncomp
    n_rigid = RECORD * len(scene.rigid) if scene is not None else 0
    offsets = np.cumsum([0, nd, nd, nq, nq, nd, nd, len(ENERGIES), n_rigid])
    at = dict(zip(BLOCKS, offsets[:-1]))
    solid_qp = np.repeat(fm.solid, fm.n_qp)
    rows = []
    for name, p in probes.items():
        row = np.zeros(offsets[-1])
        if p.body is not None:                # a rigid body's record
            row[at["rigid"] + record_entry(scene, p)] = 1.0
        elif p.kind in ("displacement", "velocity"):
            dofs = fm.dim * _nearest(fm.nodes, p.at, tol, fm.solid_nodes) + {"x": 0, "y": 1}[p.component]
            row[at["u" if p.kind == "displacement" else "v"] + dofs] = 1.0 / len(dofs)
        elif p.kind == "rotation":
            row[at["u"]:at["u"] + nd] = _spin_row(fm, grads, _nearest(fm.qp, p.at, tol, solid_qp)).toarray().ravel()
        elif p.kind in ("bond_stress", "particle_stress", "bond_strain"):
            qps = _nearest(fm.qp, p.at, tol, solid_qp)
            c = voigt_index(fm.dim, COMPONENT[p.component])
            f = (0.5 if c >= fm.dim else 1.0) if p.kind == "bond_strain" else 1.0
            row[at["eps" if p.kind == "bond_strain" else "sigma"] + ncomp * qps + c] = f / len(qps)
        elif p.kind == "section_force":
            row[at["sigma"]:at["sigma"] + nq] = _section_row(fm, B, p, w, ncomp)
        elif p.kind == "opening":
            row[at["u"]:at["u"] + nd] = _opening_row(fm, p, tol)
        elif p.kind == "reaction":            # a DOF held by n supports: 1/n of its reaction to each
            k = {"x": 0, "y": 1}[p.component]
            dofs = supports[p.support][k]
            holders = np.concatenate([h[k] for h in supports.values() if k in h])
            share = 1.0 / np.bincount(holders, minlength=nd)[dofs]
            row[at["f_int"] + dofs], row[at["f_ext"] + dofs] = share, -share
        elif p.kind == "energy":
            row[at["energy"] + ENERGIES.index(p.component)] = 1.0
        else:
            raise ValueError(f"probe kind {p.kind!r} has no FEM evaluator (capabilities.check refuses it)")
        rows.append(sp.csr_matrix(row))
    P = sp.vstack(rows, format="csr") if rows else sp.csr_matrix((0, offsets[-1]))
    P.sort_indices()
    return ProbeMap(list(probes), P, offsets)


def build_probes(fm: FemMesh, probes: dict[str, Probe], B: sp.csr_matrix, w: np.ndarray,
                 grads: np.ndarray, tol: float, supports: dict[str, dict[int, np.ndarray]] | None = None,
                 scene: Scene | None = None) -> dict[str, Callable[[State], float]]:
    """name -> evaluator of the probe on a State: its row of `probe_map`."""
    pm = probe_map(fm, probes, B, w, grads, tol, supports, scene)
    return {name: (lambda k: lambda s: float(pm(s)[k]))(k) for k, name in enumerate(pm.names)}
