"""Weight functions w(r; Cr, Ar) of the pair distance (paper eq. 1 and alternatives).

All equal 1 for r <= Cr and 0 for r >= Ar; they differ in the taper between Cr and Ar.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

WeightFn = Callable[[np.ndarray, float, float], np.ndarray]


def paper(r: np.ndarray, cr: float, ar: float) -> np.ndarray:
    """Eq. 1b: w = (r - Ar)^2 / [Cr (1 - sqrt(beta))]^2 = ((Ar - r) / (Ar - Cr))^2 between Cr and Ar."""
    return _taper(r, cr, ar, lambda s: s * s)


def linear(r: np.ndarray, cr: float, ar: float) -> np.ndarray:
    """Linear taper: w = (Ar - r) / (Ar - Cr)."""
    return _taper(r, cr, ar, lambda s: s)


def cosine(r: np.ndarray, cr: float, ar: float) -> np.ndarray:
    """C1-smooth taper: w = (1 + cos(pi (r - Cr) / (Ar - Cr))) / 2."""
    return _taper(r, cr, ar, lambda s: 0.5 * (1.0 - np.cos(np.pi * s)))


def _taper(r, cr, ar, f) -> np.ndarray:
    """Lattice distances carry round-off: r within 1e-9 relative of Cr or Ar is taken as equal."""
    r = np.asarray(r, float)
    r = np.where(np.abs(r - cr) <= 1e-9 * cr, cr, np.where(np.abs(r - ar) <= 1e-9 * ar, ar, r))
    w = np.where(r <= cr, 1.0, 0.0)
    if ar > cr:
        mid = (r > cr) & (r < ar)
        w = np.where(mid, f(np.clip((ar - r) / (ar - cr), 0.0, 1.0)), w)
    return w


WEIGHTS: dict[str, WeightFn] = {"paper": paper, "linear": linear, "cosine": cosine}


def influence_radius(beta: float, cr: float, radius_factor: float = 1.0) -> float:
    """Ar = radius_factor * sqrt(beta) * Cr (radius_factor = 1 is the paper)."""
    return radius_factor * np.sqrt(beta) * cr
