"""Steel springs with linear isotropic hardening and optional Cowper-Symonds rate dependence, for an
`elastoplastic` material that sets `hardening_modulus` H > 0 or `rate` (otherwise the perfectly
plastic law of `plastic.py` runs, unchanged).

Per spring (normal: strain eps, modulus E, yield sy; shear: gam, G_eff, ty = shear_yield_stress or
sy/sqrt 3), with kappa the accumulated plastic strain of that spring:

    yield(kappa, rate) = (y0 + H kappa) R,   R = 1 + (rate / D)^(1/q)   (R = 1 without `rate`)
    trial s* = K (x - x_p);  if |s*| > yield:  dl = (|s*| - yield) / (K + H R),
    x_p += sign(s*) dl,  kappa += dl,  s = sign(s*) (yield + H R dl)

The dissipated work of the step is 1/2 (s_old + s) (x_p - x_p,old), the work in along the step by the
trapezoidal rule minus the change of the stored 1/2 s^2 / K: exact for hardening at a fixed rate, and it
keeps the energy balance closed when the rate, and with it the yield stress, changes between steps.
The rate is the spring's own strain rate over the last step, |x_n - x_(n-1)| / dt (shear: the von
Mises equivalent |gam_n - gam_(n-1)| / (sqrt 3 dt)), explicit (known before the return); a force call
outside a time step (dt = 0) uses R = 1 and leaves the last strain. The shear spring hardens with
H / 3 per unit plastic shear (von Mises: ty = (sy + H e_p)/sqrt 3, e_p = gam_p / sqrt 3).
Row (E, G_eff, sy, sy, ty, H, H/3, D, 1/q) with 1/q = 0 for no rate dependence.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from particle.core.scene import Material
from . import Law, register

SQRT3 = math.sqrt(3.0)


@nb.njit(cache=True, error_model="numpy")
def rate_factor(x_prev, x, scale, D, inv_q, dt):
    """Cowper-Symonds factor 1 + (|x - x_prev| scale / (dt D))^(1/q); 1 if inv_q = 0 or dt = 0."""
    if inv_q <= 0.0 or dt <= 0.0:
        return 1.0
    return 1.0 + (abs(x - x_prev) * scale / (dt * D)) ** inv_q


@nb.njit(cache=True, error_model="numpy")
def hardening_return(trial, K, y0, H, R, kappa):
    """(stress, plastic increment dl >= 0) of one spring."""
    y = (y0 + H * kappa) * R
    a = abs(trial)
    if a <= y:
        return trial, 0.0
    dl = (a - y) / (K + H * R)
    s = y + H * R * dl
    return (s if trial > 0.0 else -s), dl


@nb.njit(cache=True, inline="always", error_model="numpy")
def hardening_stress(b, p, eps, gam, par, st, dt):
    """state = (eps_p, gam_p, kappa normal, kappa shear, last eps, last gam, dissipated density); row and
    state read first and written last (scalar code between: `particle.pm.laws`)."""
    E, G, yt, yc, ty, H, Hs, D, iq = (par[p, 0], par[p, 1], par[p, 2], par[p, 3], par[p, 4], par[p, 5], par[p, 6],
                                      par[p, 7], par[p, 8])
    ep, gp, kn, ks, e_last, g_last, w = st[b, 0], st[b, 1], st[b, 2], st[b, 3], st[b, 4], st[b, 5], st[b, 6]
    R = rate_factor(e_last, eps, 1.0, D, iq, dt)
    Rs = rate_factor(g_last, gam, 1.0 / SQRT3, D, iq, dt)
    s_old, t_old = E * (e_last - ep), G * (g_last - gp)
    if dt > 0.0:
        e_last, g_last = eps, gam
    trial = E * (eps - ep)
    s, dl = hardening_return(trial, E, yt if trial >= 0.0 else yc, H, R, kn)
    if dl > 0.0:
        dl = dl if trial > 0.0 else -dl
        ep += dl
        kn += abs(dl)
        w += 0.5 * (s_old + s) * dl
    trial = G * (gam - gp)
    t, dl = hardening_return(trial, G, ty, Hs, Rs, ks)
    if dl > 0.0:
        dl = dl if trial > 0.0 else -dl
        gp += dl
        ks += abs(dl)
        w += 0.5 * (t_old + t) * dl
    st[b, 0], st[b, 1], st[b, 2], st[b, 3], st[b, 4], st[b, 5], st[b, 6] = ep, gp, kn, ks, e_last, g_last, w
    return s, t


@nb.njit(cache=True, inline="always", error_model="numpy")
def hardening_energy(b, p, eps, gam, sn, tau, par, st):
    """Stored 1/2 (sn (eps - eps_p) + tau (gam - gam_p)); dissipated: the plastic work st6."""
    return 0.5 * (sn * (eps - st[b, 0]) + tau * (gam - st[b, 1])), st[b, 6]


def uses(m: Material) -> bool:
    """An elastoplastic material with hardening or rate dependence."""
    return m.model == "elastoplastic" and (m.params.get("hardening_modulus", 0.0) > 0.0
                                           or m.params.get("rate_q", 0.0) > 0.0)


def _params(m: Material, shear_factor: float) -> list[float]:
    p = m.params
    sy = p["yield_stress"]
    ty = p["shear_yield_stress"] or sy / np.sqrt(3.0)
    H = p["hardening_modulus"]
    return [m.E, shear_factor * m.G, sy, sy, ty, H, H / 3.0, p["rate_D"] or 1.0,
            1.0 / p["rate_q"] if p["rate_q"] > 0.0 else 0.0]


register(Law("elastoplastic_hardening",
             (("E", "Pa"), ("nu", "-"), ("yield_stress", "Pa"), ("shear_yield_stress", "Pa"),
              ("hardening_modulus", "Pa"), ("rate_D", "1/s"), ("rate_q", "-")),
             _params, hardening_stress, hardening_energy, uses,
             ("plastic_strain", "plastic_shear", "hardening_strain", "hardening_shear", "last_strain", "last_shear",
              "dissipated"), (2, 3, 4), priority=1, module=__name__))
