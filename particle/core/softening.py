"""Tension-softening curves of concrete, normalised: sigma / ft = phi(x), x = w / w_ref, with
G_F = ft w_ref PHI (PHI = int_0^inf phi dx), so w_ref = G_F / (ft PHI). One code per law (its index in
LAWS = the scene's SOFTENING choices):

    linear       phi = 1 - x on [0, 1]                                       PHI = 1/2  (w_c = 2 G_F / ft)
    exponential  phi = exp(-x)                                               PHI = 1    (w_ref = G_F / ft)
    bilinear     fib Model Code 2010 (fib 2013), 5.1.5.2, eq. (5.1-9): x = w / w_1, w_1 = G_F / ft,
                 phi = 1 - 0.8 x on [0, 1], 0.25 - 0.05 x on [1, 5] (kink at 0.2 ft, w_c = 5 w_1), PHI = 1
    cornelissen  Cornelissen, Hordijk & Reinhardt (1986), Heron 31(2) 45-56: x = w / w_c,
                 phi = (1 + (c1 x)^3) exp(-c2 x) - x (1 + c1^3) exp(-c2) on [0, 1], c1 = 3, c2 = 6.93;
                 PHI = 0.194702, so w_c = G_F / (ft PHI) = 5.136 G_F / ft (the source's 5.14 G_F / ft)

In a crack band of width h the opening is taken as w = h (kappa - e0), kappa the band's largest strain and
e0 = ft / E its strain at the peak; the band's energy per volume to full softening,
ft e0 / 2 + ft delta PHI with delta = w_ref / h scaled so that it equals G_F / h, is then G_F per crack area
at every h (delta = (G_F / h - ft e0 / 2) / (ft PHI); the shape in w is the source's as h e0 -> 0).
`curve(x, law)` gives (phi, int_0^x phi); plain scalar code compiled by numba, callable from the solvers'
kernels and from Python.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from particle.core.scene.types import SOFTENING as LAWS

C1, C2 = 3.0, 6.93
_A, _E2 = C1 ** 3, math.exp(-C2)


@nb.njit(cache=True, inline="always", error_model="numpy")
def curve(x: float, law: int) -> tuple[float, float]:
    """(phi(x), int_0^x phi) of law `law` (index into LAWS), x >= 0."""
    if law == 1:
        e = math.exp(-x)
        return e, 1.0 - e
    if law == 2:
        if x <= 1.0:
            return 1.0 - 0.8 * x, x - 0.4 * x * x
        if x <= 5.0:
            return 0.25 - 0.05 * x, 0.6 + 0.25 * (x - 1.0) - 0.025 * (x * x - 1.0)
        return 0.0, 1.0
    if law == 3:
        xc = min(x, 1.0)
        e = math.exp(-C2 * xc)
        cubic = 6.0 / C2 ** 4 - e * (xc ** 3 / C2 + 3.0 * xc * xc / C2 ** 2 + 6.0 * xc / C2 ** 3 + 6.0 / C2 ** 4)
        work = (1.0 - e) / C2 + _A * cubic - 0.5 * xc * xc * (1.0 + _A) * _E2
        if x >= 1.0:
            return 0.0, work
        return (1.0 + _A * x ** 3) * e - x * (1.0 + _A) * _E2, work
    if x >= 1.0:
        return 0.0, 0.5
    return 1.0 - x, x - 0.5 * x * x


@nb.njit(cache=True, error_model="numpy")
def curve_array(x: np.ndarray, law: int) -> np.ndarray:
    """phi(x) over an array."""
    out = np.empty_like(x)
    for i in range(x.size):
        out.flat[i] = curve(x.flat[i], law)[0]
    return out


PHI = (0.5, 1.0, 1.0, curve(1.0, 3)[1])


def band_delta(G_F: float, ft: float, E: float, h: float, law: str) -> float:
    """delta = (G_F / h - ft^2 / (2 E)) / (ft PHI) [-]: the band strain beyond the peak per unit x
    (<= 0: a snap-back, h >= 2 E G_F / ft^2, for every law)."""
    return (G_F / h - 0.5 * ft * ft / E) / (ft * PHI[LAWS.index(law)])
