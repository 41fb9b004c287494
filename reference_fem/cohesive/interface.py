"""The cohesive interface's traction with its history (the largest opening kappa), and its energies.

Normal traction of the opening w [m] (per unit area, Pa), penalty K0 [Pa/m], w_0 = f_t / K0, law sigma_L:
    envelope T(w) = K0 w (w <= w_0), sigma_L(w - w_0) (w > w_0);
    sigma = T(w) on loading (w >= kappa, w > w_0), K0 w in contact (w <= 0), T(kappa) w / kappa otherwise.
Dissipated energy per area D(kappa) = int_0^kappa T - T(kappa) kappa / 2; stored energy per area sigma w / 2.
"""
from __future__ import annotations

import numpy as np

from .laws import Law


def envelope(w: np.ndarray, law: Law, f_t: float, G_F: float, K0: float) -> tuple[np.ndarray, np.ndarray]:
    """T(w) and dT/dw."""
    w0 = f_t / K0
    s, ds = law.stress(np.maximum(w - w0, 0.0), f_t, G_F)
    elastic = w <= w0
    return np.where(elastic, K0 * w, s), np.where(elastic, K0, ds)


def traction(w: np.ndarray, kappa: np.ndarray, law: Law, f_t: float, G_F: float, K0: float
             ) -> tuple[np.ndarray, np.ndarray]:
    """sigma(w | kappa) and its consistent tangent (the history kappa taken at the step's start)."""
    T, dT = envelope(w, law, f_t, G_F, K0)
    Tk, _ = envelope(kappa, law, f_t, G_F, K0)
    secant = np.where(kappa > f_t / K0, Tk / np.maximum(kappa, 1e-300), K0)
    loading = (w >= kappa) & (w > f_t / K0)
    contact = w <= 0.0
    sig = np.where(loading, T, np.where(contact, K0 * w, secant * w))
    tan = np.where(loading, dT, np.where(contact, K0, secant))
    return sig, tan


def dissipated(kappa: np.ndarray, law: Law, f_t: float, G_F: float, K0: float) -> np.ndarray:
    """D(kappa) per area [J/m2]."""
    w0 = f_t / K0
    k = np.maximum(kappa, 0.0)
    work = 0.5 * K0 * np.minimum(k, w0) ** 2 + law.work(np.maximum(k - w0, 0.0), f_t, G_F)
    return np.where(k > w0, work - 0.5 * envelope(k, law, f_t, G_F, K0)[0] * k, 0.0)
