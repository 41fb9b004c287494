"""Elastic-perfectly plastic springs, for the `elastoplastic` and `composite` materials (eq. 11-12).

Row (E, G_eff, tensile yield, compressive yield, shear yield); state (eps_p, gam_p, dissipated).
"""
from __future__ import annotations

import numba as nb
import numpy as np

from ..scene import Material
from . import Law, register


@nb.njit(cache=True, error_model="numpy")
def plastic_stress(b, p, eps, gam, par, st, dt):
    """Elastic-perfectly plastic normal (yield par[2] tension, par[3] compression) and shear (par[4]).

    Unloading with the initial stiffness; state = (eps_p, gam_p, dissipated density).
    """
    E, G = par[p, 0], par[p, 1]
    s = E * (eps - st[b, 0])
    if s > par[p, 2]:
        dp = (s - par[p, 2]) / E
        st[b, 0] += dp
        st[b, 2] += par[p, 2] * dp
        s = par[p, 2]
    elif s < -par[p, 3]:
        dp = (s + par[p, 3]) / E
        st[b, 0] += dp
        st[b, 2] -= par[p, 3] * dp
        s = -par[p, 3]
    t = G * (gam - st[b, 1])
    ty = par[p, 4]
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


@nb.njit(cache=True, error_model="numpy")
def plastic_energy(b, p, eps, gam, sn, tau, par, st):
    """Stored 1/2 (sn (eps - eps_p) + tau (gam - gam_p)) with the state after the return map; dissipated st2."""
    return 0.5 * (sn * (eps - st[b, 0]) + tau * (gam - st[b, 1])), st[b, 2]


def _plastic_params(m: Material, shear_factor: float) -> list[float]:
    sy = m.params["yield_stress"]
    ty = m.params["shear_yield_stress"] or sy / np.sqrt(3.0)
    return [m.E, shear_factor * m.G, sy, sy, ty]


def _composite_params(m: Material, shear_factor: float) -> list[float]:
    p = m.params
    ty = p["shear_yield_stress"] or min(p["tensile_yield"], p["compressive_yield"]) / np.sqrt(3.0)
    return [m.E, shear_factor * m.G, p["tensile_yield"], p["compressive_yield"], ty]


STATE = ("plastic_strain", "plastic_shear", "dissipated")
register(Law("elastoplastic", (("E", "Pa"), ("nu", "-"), ("yield_stress", "Pa"), ("shear_yield_stress", "Pa")),
             _plastic_params, plastic_stress, plastic_energy, lambda m: m.model == "elastoplastic", STATE, (2, 3, 4),
             module=__name__))
register(Law("composite", (("E", "Pa"), ("nu", "-"), ("tensile_yield", "Pa"), ("compressive_yield", "Pa"),
                           ("shear_yield_stress", "Pa")),
             _composite_params, plastic_stress, plastic_energy, lambda m: m.model == "composite", STATE, (2, 3, 4),
             module=__name__))
