"""Concrete springs (paper Fig. 28): compression elastic-perfectly plastic, tension softening
(linear, exponential, the bilinear law of fib Model Code 2010 5.1.5.2 or the curve of Cornelissen,
Hordijk & Reinhardt 1986: `particle.core.softening`, chosen by the row: one compiled law serves all),
Mohr-Coulomb shear.

Row (E, G_eff, ft, fc, Es, c, tan phi, c_residual, fades, law); state in `STATE`.
"""
from __future__ import annotations


import numba as nb
import numpy as np

from particle.core.scene import Material
from particle.core.softening import LAWS as SOFTENING_LAWS, curve
from . import Law, register


@nb.njit(cache=True, inline="always", error_model="numpy")
def _envelope(k, E, ft, Es, law):
    """Tensile envelope of the normal concrete spring at the largest strain k: linear to ft at
    et = ft/E, then softening sigma = ft phi(x), x = Es (k - et) / ft, phi the normalised curve of
    softening law `law` (`particle.core.softening`: Es is the initial slope for linear and
    exponential); work 1/2 ft et + ft^2/Es int_0^x phi, i.e. 1/2 ft et + ft^2/Es PHI in all.
    Returns (stress, work under the envelope up to k)."""
    et = ft / E
    if k <= et:
        return E * k, 0.5 * E * k * k
    phi, psi = curve(Es * (k - et) / ft, law)
    return ft * phi, 0.5 * ft * et + ft * ft / Es * psi


@nb.njit(cache=True, inline="always", error_model="numpy")
def concrete_stress(b, p, eps, gam, par, st, dt):
    """Concrete springs (paper Fig. 28). par = (E, G, ft, fc, Es, c, tan phi, c_residual, fades,
    law: the softening law's index in `particle.core.softening.LAWS`).

    Normal: elastic-perfectly plastic in compression (fc, strain state st0); in tension linear to ft,
    then softening (strain scale ft/Es, the law's curve, see `_envelope`), unloading secant to the origin (damage: st1 = largest
    tensile strain); a fully opened spring carries no tension but closes again in compression.
    Shear: Mohr-Coulomb  |tau| <= max(c - sigma tan phi, 0), perfectly plastic (st2 = plastic shear);
    after the first failure (st3 = 1) the cohesion drops to c_residual, and past the tensile peak it
    fades with the softening envelope (c sigma_env / ft; kept if fades = 0), so an open crack transmits
    only friction. st4 = plastic work density, st5 = last shear stress. As the limit moves with sigma,
    the shear dissipation is booked as the work in minus the change of stored energy,
    (tau_old + tau) (tau_trial - tau) / 2G (exact for a fixed limit). Row and state are read first and
    written last, the scalar code between in `_concrete_update`, inlined (`particle.pm.laws`).
    """
    E, G, ft, fc, Es, c0, tanphi, cres, fades, law = (par[p, 0], par[p, 1], par[p, 2], par[p, 3], par[p, 4],
                                                      par[p, 5], par[p, 6], par[p, 7], par[p, 8], int(par[p, 9]))
    ep, k, gp, failed, w, t_last = st[b, 0], st[b, 1], st[b, 2], st[b, 3], st[b, 4], st[b, 5]
    s, t, ep, k, gp, failed, w = _concrete_update(eps, gam, E, G, ft, fc, Es, c0, tanphi, cres, fades, law, ep, k, gp,
                                                  failed, w, t_last)
    st[b, 0], st[b, 1], st[b, 2], st[b, 3], st[b, 4], st[b, 5] = ep, k, gp, failed, w, t
    return s, t


@nb.njit(cache=True, inline="always", error_model="numpy")
def _concrete_update(eps, gam, E, G, ft, fc, Es, c0, tanphi, cres, fades, law, ep, k, gp, failed, w, t_last):
    """`concrete_stress` on scalars: (sigma, tau) and the new state (ep, k, gp, failed, w)."""
    ee = eps - ep
    if ee > k and ee >= 0.0:
        k = ee
    env, _ = _envelope(k, E, ft, Es, law)      # once: the stress and the cohesion's fading share it
    if ee >= 0.0:
        s = env / k * ee if k > 0.0 else 0.0
    else:
        s = E * ee
        if s < -fc:
            dp = (s + fc) / E
            ep += dp
            w -= fc * dp
            s = -fc
    c = cres if failed > 0.0 else c0
    if ft <= 0.0:                               # no tensile strength (a cut weakened to 0): no cohesion
        c = 0.0
    elif fades > 0.0 and k > ft / E:            # cohesion fades with the tensile softening
        c *= env / ft
    lim = c - s * tanphi
    if lim < 0.0:
        lim = 0.0
    t = G * (gam - gp)
    if t > lim or t < -lim:
        sign = 1.0 if t > 0.0 else -1.0
        gp += (t - sign * lim) / G
        w += 0.5 * (t_last + sign * lim) * (t - sign * lim) / G
        failed = 1.0
        t = sign * lim
    return s, t, ep, k, gp, failed, w


@nb.njit(cache=True, inline="always", error_model="numpy")
def concrete_energy(b, p, eps, gam, sn, tau, par, st):
    """Stored: 1/2 sn^2 / E_secant (tension) or / E, plus 1/2 tau^2 / G. Dissipated: plastic work plus
    the tensile work released, W_envelope(k) - 1/2 sigma_env(k) k."""
    E, G, ft, Es, law = par[p, 0], par[p, 1], par[p, 2], par[p, 4], int(par[p, 9])
    k, w = st[b, 1], st[b, 4]
    env, work = _envelope(k, E, ft, Es, law)
    if sn > 0.0:
        stored = 0.5 * sn * sn * k / env if env > 0.0 else 0.0
    else:
        stored = 0.5 * sn * sn / E
    if G > 0.0:
        stored += 0.5 * tau * tau / G
    return stored, w + work - 0.5 * env * k


def _params(m: Material, shear_factor: float) -> list[float]:
    p = m.params
    return [m.E, shear_factor * m.G, p["tensile_strength"], p["compressive_strength"], p["softening_modulus"],
            p["cohesion"], np.tan(np.radians(p["friction_angle"])), p["residual_cohesion"],
            float(p["cohesion_fades"]), float(SOFTENING_LAWS.index(m.softening))]


STATE = ("compressive_plastic_strain", "max_tensile_strain", "plastic_shear", "shear_failed",
         "plastic_work", "shear_stress")
PARAMETERS = (("E", "Pa"), ("nu", "-"), ("tensile_strength", "Pa"), ("compressive_strength", "Pa"),
              ("softening_modulus", "Pa"), ("cohesion", "Pa"), ("friction_angle", "deg"),
              ("residual_cohesion", "Pa"), ("cohesion_fades", "-"), ("softening", " | ".join(SOFTENING_LAWS)))
register(Law("concrete", PARAMETERS, _params, concrete_stress, concrete_energy, lambda m: m.model == "concrete",
             STATE, (2, 3, 5, 7), 4, module=__name__))
