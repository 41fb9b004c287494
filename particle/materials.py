"""Spring laws (strain, state) -> (normal stress, shear stress), compiled, one per material model.

Parameters live in a per-bond array `par`; columns 0 and 1 are always the initial moduli
(E, G_eff) so that the stable time step and the stored energy are computed alike for every law.
State lives in a per-bond array `st` that only laws with state allocate ("simulate only the
effects a scene calls for"); its last column is the dissipated energy density [J/m3].
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numba as nb
import numpy as np

from .scene import Material


@nb.njit(cache=True, inline="always")
def elastic_stress(b, eps, gam, par, st):
    return par[b, 0] * eps, par[b, 1] * gam


@nb.njit(cache=True, inline="always")
def elastic_energy(b, sn, tau, par, st):
    return 0.5 * (sn * sn / par[b, 0] + (tau * tau / par[b, 1] if par[b, 1] > 0 else 0.0)), 0.0


@nb.njit(cache=True, inline="always")
def plastic_stress(b, eps, gam, par, st):
    """Elastic-perfectly plastic normal (yield par[2] tension, par[3] compression) and shear (par[4]).

    Unloading with the initial stiffness; state = (eps_p, gam_p, dissipated density).
    """
    E, G = par[b, 0], par[b, 1]
    s = E * (eps - st[b, 0])
    if s > par[b, 2]:
        dp = (s - par[b, 2]) / E
        st[b, 0] += dp
        st[b, 2] += par[b, 2] * dp
        s = par[b, 2]
    elif s < -par[b, 3]:
        dp = (s + par[b, 3]) / E
        st[b, 0] += dp
        st[b, 2] -= par[b, 3] * dp
        s = -par[b, 3]
    t = G * (gam - st[b, 1])
    ty = par[b, 4]
    if t > ty:
        dp = (t - ty) / G
        st[b, 1] += dp
        st[b, 2] += ty * dp
        t = ty
    elif t < -ty:
        dp = (t + ty) / G
        st[b, 1] += dp
        st[b, 2] -= ty * dp
        t = -ty
    return s, t


@nb.njit(cache=True, inline="always")
def plastic_energy(b, sn, tau, par, st):
    return 0.5 * (sn * sn / par[b, 0] + (tau * tau / par[b, 1] if par[b, 1] > 0 else 0.0)), st[b, 2]


@dataclass(frozen=True)
class Law:
    """A spring law: compiled stress and energy functions, its parameter builder, its state size."""
    name: str
    stress: Callable
    energy: Callable
    n_state: int
    params: Callable[[Material, float], list[float]]
    state_names: tuple[str, ...] = ()


def _elastic_params(m: Material, shear_factor: float) -> list[float]:
    return [m.E, shear_factor * m.G]


def _plastic_params(m: Material, shear_factor: float) -> list[float]:
    sy = m.params["yield_stress"]
    ty = m.params["shear_yield_stress"] or sy / np.sqrt(3.0)
    return [m.E, shear_factor * m.G, sy, sy, ty]


LAWS: dict[str, Law] = {
    "elastic": Law("elastic", elastic_stress, elastic_energy, 0, _elastic_params),
    "elastoplastic": Law("elastoplastic", plastic_stress, plastic_energy, 3, _plastic_params,
                         ("plastic_strain", "plastic_shear", "dissipated")),
}


def law_of(m: Material) -> Law:
    if m.model not in LAWS:
        raise NotImplementedError(f"material model '{m.model}' has no particle spring law yet")
    return LAWS[m.model]


def pair_params(mi: Material, mj: Material, shear_factor: float) -> tuple[Law, list[float]]:
    """Law and parameters of a bond between two materials: one material's own; two different ones
    act as two half-springs in series (harmonic mean of the moduli), with the weaker strengths."""
    li, lj = law_of(mi), law_of(mj)
    pi, pj = li.params(mi, shear_factor), lj.params(mj, shear_factor)
    if mi.name == mj.name:
        return li, pi
    law, p, q = (li, pi, pj) if li.n_state >= lj.n_state else (lj, pj, pi)
    out = [2 * a * b / (a + b) if a + b > 0 else 0.0 for a, b in zip(p[:2], q[:2])]
    out += [min(a, b) for a, b in zip(p[2:], q[2:])] if len(q) == len(p) else p[2:]
    return law, out
