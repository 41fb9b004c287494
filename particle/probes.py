"""Probes: named scalar read-outs of the particle state, resolved to indices once.

Particle stress is the virial average  sigma_i = 1/(2 D^2 b) sum_b k_b (A sn e + A tau t) (x) r0 e
over the bonds of i (k_b = ki or kj), which gives sigma = E eps for a uniform strain on the beta = 1
lattice. A section force is the force that the part beyond a line exerts on the part before it,
summed over the bonds that cross the line (x component = normal force for a line x = const).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .model import Model
from .scene import Probe


@dataclass
class State:
    """What a probe may read at t_n."""
    t: float
    U: np.ndarray
    V: np.ndarray
    kinetic: float
    strain: float
    dissipated: float
    external: float


def _bond_locator(model: Model, ids: np.ndarray) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """For each group: (group number, local bond indices, position in `ids`); `ids` sorted ascending."""
    out = []
    for k, g in enumerate(model.groups):
        hit = np.isin(g.index, ids)
        if hit.any():
            out.append((k, np.flatnonzero(hit), np.searchsorted(ids, g.index[hit])))
    return out


def bond_stress_of(model: Model, ids: np.ndarray, loc=None) -> tuple[np.ndarray, np.ndarray]:
    """Normal and shear stress [Pa] of the bonds `ids` at the last force call (`loc` from _bond_locator)."""
    sn, tau = np.zeros(len(ids)), np.zeros(len(ids))
    for k, local, pos in _bond_locator(model, ids) if loc is None else loc:
        sn[pos], tau[pos] = model.groups[k].sn[local], model.groups[k].tau[local]
    return sn, tau


def bond_strain(model: Model, U: np.ndarray, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Normal and shear strain of the bonds `ids` (small-strain measures)."""
    b = model.bonds
    i, j = b.i[ids], b.j[ids]
    dux = b.sx[ids] * U[j, 0] - U[i, 0]
    duy = b.sy[ids] * U[j, 1] - U[i, 1]
    eps = (dux * b.ex[ids] + duy * b.ey[ids]) / b.r0[ids]
    gam = (duy * b.ex[ids] - dux * b.ey[ids]) / b.r0[ids] - 0.5 * (U[i, 2] + b.sr[ids] * U[j, 2])
    return eps, gam


def particle_stress(model: Model, sn: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Virial stress (N, 3) = [xx, yy, xy] of every particle from all bond stresses [Pa]."""
    b, p = model.bonds, model.particles
    A = model.area
    fx = A * (sn * b.ex - tau * b.ey)
    fy = A * (sn * b.ey + tau * b.ex)
    dx, dy = b.r0 * b.ex, b.r0 * b.ey
    vol2 = 2.0 * p.spacing ** 2 * p.thickness
    out = np.zeros((p.n, 3))
    for col, val in enumerate((fx * dx, fy * dy, 0.5 * (fx * dy + fy * dx))):
        out[:, col] = (np.bincount(b.i, b.ki * val, p.n) + np.bincount(b.j, b.kj * val, p.n)) / vol2
    return out


def _nearest_bond(model: Model, at, horizontal: bool) -> int:
    b, x = model.bonds, model.particles.x
    mid = x[b.i] + 0.5 * b.r0[:, None] * np.column_stack([b.ex, b.ey])
    along = np.abs(b.ex) if horizontal else np.abs(b.ey)
    cand = np.flatnonzero(along > 1 - 1e-9)
    d = np.hypot(mid[cand, 0] - at[0], mid[cand, 1] - at[1])
    return int(cand[np.argmin(d)])


def compile_probe(model: Model, pr: Probe) -> Callable[[State], float]:
    """A function of the state that returns the probe's value (SI, see Probe.unit)."""
    p = model.particles
    if pr.kind == "energy":
        if pr.component == "error":
            return lambda s: s.kinetic + s.strain + s.dissipated - s.external
        return lambda s: getattr(s, pr.component)
    if pr.kind in ("displacement", "velocity", "rotation"):
        k = int(np.argmin(np.hypot(p.x[:, 0] - pr.at[0], p.x[:, 1] - pr.at[1])))
        c = {"x": 0, "y": 1, "z": 2}[pr.component]
        if pr.kind == "velocity":
            return lambda s: float(s.V[k, c])
        return lambda s: float(s.U[k, c])
    if pr.kind in ("bond_stress", "bond_strain"):
        quantity, axis = pr.component.split("_")
        ids = np.array([_nearest_bond(model, pr.at, axis == "x")])
        col = 0 if quantity == "normal" else 1
        loc = _bond_locator(model, ids)
        if pr.kind == "bond_stress":
            return lambda s: float(bond_stress_of(model, ids, loc)[col][0])
        return lambda s: float(bond_strain(model, s.U, ids)[col][0])
    if pr.kind == "particle_stress":
        k = int(np.argmin(np.hypot(p.x[:, 0] - pr.at[0], p.x[:, 1] - pr.at[1])))
        ids = np.flatnonzero((model.bonds.i == k) | ((model.bonds.j == k) & (model.bonds.kj > 0)))
        col = {"xx": 0, "yy": 1, "xy": 2}[pr.component]
        loc = _bond_locator(model, ids)
        return lambda s: _one_particle_stress(model, k, ids, loc)[col]
    return _section_probe(model, pr)


def _one_particle_stress(model: Model, k: int, ids: np.ndarray, loc) -> np.ndarray:
    b = model.bonds
    sn, tau = bond_stress_of(model, ids, loc)
    weight = np.where(b.i[ids] == k, b.ki[ids], b.kj[ids])
    A = model.area
    ex, ey, r0 = b.ex[ids], b.ey[ids], b.r0[ids]
    fx, fy = A * (sn * ex - tau * ey), A * (sn * ey + tau * ex)
    vol2 = 2.0 * model.particles.spacing ** 2 * model.particles.thickness
    return np.array([np.sum(weight * fx * r0 * ex), np.sum(weight * fy * r0 * ey),
                     np.sum(weight * 0.5 * (fx * r0 * ey + fy * r0 * ex))]) / vol2


def _section_probe(model: Model, pr: Probe) -> Callable[[State], float]:
    b, x = model.bonds, model.particles.x
    axis, at = pr.line
    k = 0 if axis == "x" else 1
    xi = x[b.i, k]
    xj = xi + b.r0 * (b.ex if k == 0 else b.ey)
    i_before = (xi < at) & (xj > at)
    j_before = (xj < at) & (xi > at)
    ids = np.flatnonzero(i_before | j_before)
    if len(ids) == 0:
        return lambda s: 0.0
    sign = np.where(i_before[ids], b.ki[ids], -b.kj[ids])
    comp = k if pr.component == "normal" else 1 - k
    A = model.area
    ex, ey = b.ex[ids], b.ey[ids]
    loc = _bond_locator(model, ids)

    def value(s: State) -> float:
        sn, tau = bond_stress_of(model, ids, loc)
        f = A * (sn * ex - tau * ey) if comp == 0 else A * (sn * ey + tau * ex)
        return float(np.sum(sign * f))
    return value
