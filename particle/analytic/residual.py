"""Residual (permanent) displacement of an undamped elasto-plastic beam, shared by all solvers.

Definition: after the last yielding the beam vibrates freely and elastically about a permanent
set. The residual displacement is the time average of the displacement over the last full
free-vibration period in the record (between the last two up-crossings of the mean level,
found with hysteresis so that higher-mode ripple does not count as a crossing), iterated until
the averaging window and the mean agree. Over a whole period the fundamental mode averages out
exactly; higher modes average out approximately.

"Last yielding": an undamped elastic-perfectly plastic beam keeps yielding a little in every cycle
for a long time (reverse yielding of the outer fibres, with decaying increments; T2: still ~1e-3 of
the plastic work per cycle after 0.2 s). So the last yielding is taken as the time after which the
plastic work grows by less than `rtol` (default 1 %) of its final value.
"""
from __future__ import annotations

import numpy as np


def up_crossings(t: np.ndarray, y: np.ndarray, level: float, band: float) -> np.ndarray:
    """Times where y rises through `level` after having been below level - band (linear interpolation)."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    out, armed = [], False
    for k in range(1, len(y)):
        if y[k - 1] < level - band:
            armed = True
        if armed and y[k - 1] < level <= y[k]:
            out.append(t[k - 1] + (level - y[k - 1]) / (y[k] - y[k - 1]) * (t[k] - t[k - 1]))
            armed = False
    return np.array(out)


def _window_mean(t: np.ndarray, y: np.ndarray, ta: float, tb: float) -> float:
    tt = np.concatenate([[ta], t[(t > ta) & (t < tb)], [tb]])
    yy = np.interp(tt, t, y)
    return float(np.trapezoid(yy, tt) / (tb - ta))


def last_period(t: np.ndarray, y: np.ndarray, t_from: float | None = None, band_frac: float = 0.25,
                max_iter: int = 10) -> tuple[float, float, float]:
    """(mean, t_a, t_b) of the last full oscillation of y about its mean, after t_from."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    if t_from is not None:
        keep = t >= t_from
        t, y = t[keep], y[keep]
    if len(t) < 3:
        raise ValueError("too few samples after t_from for a free-vibration period")
    level = float(np.mean(y))
    band = band_frac * 0.5 * float(np.ptp(y))
    for _ in range(max_iter):
        up = up_crossings(t, y, level, band)
        if len(up) < 2:
            raise ValueError("the record after t_from holds no full free-vibration period")
        ta, tb = up[-2], up[-1]
        new = _window_mean(t, y, ta, tb)
        if abs(new - level) <= 1e-12 * max(abs(new), band):
            break
        level = new
    return new, ta, tb


def residual_displacement(t: np.ndarray, y: np.ndarray, t_last_yield: float | None = None) -> float:
    """Mean of y over the last full free-vibration period after t_last_yield (see module doc)."""
    return last_period(t, y, t_last_yield)[0]


def last_yield_time(t: np.ndarray, dissipated: np.ndarray, rtol: float = 1e-2) -> float:
    """First time after which the plastic work stays within rtol of its final value."""
    t, w = np.asarray(t, float), np.asarray(dissipated, float)
    below = np.flatnonzero(w < w[-1] * (1.0 - rtol))
    return float(t[below[-1] + 1]) if below.size and w[-1] > 0 else float(t[0])
