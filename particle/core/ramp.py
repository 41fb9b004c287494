"""Smooth start of a prescribed velocity: v(t) = v r(t), u(t) = v R(t) (shared by every solver).

r(t) = (1 - cos(pi t / T)) / 2 for 0 <= t < T, 1 after (from rest; r' = 0 at t = 0 and t = T, so the
acceleration has no jump); R(t) = int_0^t r = t/2 - T/(2 pi) sin(pi t / T) for t < T, t - T/2 after;
r'(t) = pi/(2T) sin(pi t / T) for t < T, 0 after. T = 0: r = 1, R = t, r' = 0.
"""
from __future__ import annotations

import math


def ramp(t: float, T: float) -> float:
    """Velocity factor r(t) in [0, 1]."""
    if t <= 0.0:
        return 0.0 if T > 0.0 else 1.0
    if t >= T:
        return 1.0
    return 0.5 * (1.0 - math.cos(math.pi * t / T))


def ramp_integral(t: float, T: float) -> float:
    """Displacement factor R(t) = int_0^t r(s) ds [s]."""
    if t <= 0.0:
        return 0.0
    if t >= T:
        return t - 0.5 * T
    return 0.5 * t - T / (2.0 * math.pi) * math.sin(math.pi * t / T)


def ramp_rate(t: float, T: float) -> float:
    """Acceleration factor r'(t) [1/s]."""
    if t <= 0.0 or t >= T:
        return 0.0
    return math.pi / (2.0 * T) * math.sin(math.pi * t / T)
