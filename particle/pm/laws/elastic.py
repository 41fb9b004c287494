"""Elastic springs: sn = E eps, tau = G_eff gam; row (E, G_eff)."""
from __future__ import annotations

import numba as nb

from particle.core.scene import Material
from . import Law, register


@nb.njit(cache=True, inline="always", error_model="numpy")
def elastic_stress(b, p, eps, gam, par, st, dt):
    return par[p, 0] * eps, par[p, 1] * gam


@nb.njit(cache=True, inline="always", error_model="numpy")
def elastic_energy(b, p, eps, gam, sn, tau, par, st):
    return 0.5 * (sn * eps + tau * gam), 0.0


def _params(m: Material, shear_factor: float) -> list[float]:
    return [m.E, shear_factor * m.G]


register(Law("elastic", (("E", "Pa"), ("nu", "-")), _params, elastic_stress, elastic_energy,
             lambda m: m.model == "elastic", module=__name__))
