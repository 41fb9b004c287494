"""Elastic-perfectly plastic springs, for the `elastoplastic` and `composite` materials (eq. 11-12).

Row (E, G_eff, tensile yield, compressive yield, shear yield); state (eps_p, gam_p, dissipated).
"""
from __future__ import annotations

import numba as nb
import numpy as np

from particle.core.scene import Material
from . import Law, register


@nb.njit(cache=True, inline="always", error_model="numpy")
def _return_map(s, yt, yc, K, xp, w):
    """One elastic-perfectly plastic spring: trial stress s, yield yt in tension and yc in compression,
    modulus K, plastic strain xp, dissipated density w -> (stress, xp, w)."""
    if s > yt:
        dp = (s - yt) / K
        xp += dp
        w += yt * dp
        s = yt
    elif s < -yc:
        dp = (s + yc) / K
        xp += dp
        w -= yc * dp
        s = -yc
    return s, xp, w


@nb.njit(cache=True, inline="always", error_model="numpy")
def plastic_stress(b, p, eps, gam, par, st, dt):
    """Elastic-perfectly plastic normal (yield par[2] tension, par[3] compression) and shear (par[4]).

    Unloading with the initial stiffness; state = (eps_p, gam_p, dissipated density). Row and state
    are read first and written last (scalar code between: `particle.pm.laws`)."""
    E, G, yt, yc, ty = par[p, 0], par[p, 1], par[p, 2], par[p, 3], par[p, 4]
    ep, gp, w = st[b, 0], st[b, 1], st[b, 2]
    s, ep, w = _return_map(E * (eps - ep), yt, yc, E, ep, w)
    t, gp, w = _return_map(G * (gam - gp), ty, ty, G, gp, w)
    st[b, 0], st[b, 1], st[b, 2] = ep, gp, w
    return s, t


@nb.njit(cache=True, inline="always", error_model="numpy")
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
