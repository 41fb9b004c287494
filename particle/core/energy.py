"""Energy bookkeeping shared by every solver: the balance error and the inertia ratio of a run,
from its energy series (kinetic KE, strain SE, dissipated D, external work W)."""
from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

TERMS = ("kinetic", "strain", "dissipated", "external")


def energy_error(energy: Mapping[str, Sequence[float]], threshold: float = 0.01) -> float:
    """max |KE + SE + D - W - E0| / (W + E0) over the samples after W + E0 has reached `threshold` of
    its final value; E0 = KE + SE + D - W of the first sample (t = 0: the kinetic energy of initial
    velocities and of supports moving from the start), the energy the run starts with."""
    W = np.asarray(energy["external"])
    if W.size == 0:
        return float("nan")
    total = np.asarray(energy["kinetic"]) + np.asarray(energy["strain"]) + np.asarray(energy["dissipated"])
    e0 = total[0] - W[0]
    ref = W + e0
    if ref[-1] <= 0:
        return float("nan")
    sel = ref >= threshold * ref[-1]
    return float(np.max(np.abs(total[sel] - ref[sel]) / ref[sel]))


def inertia_ratio(energy: Mapping[str, Sequence[float]], threshold: float = 0.01) -> float:
    """max KE / W over the samples after W has reached `threshold` of its final value (quasi-static
    loading: < 1 %)."""
    W = np.asarray(energy["external"])
    if W.size == 0 or W[-1] <= 0:
        return float("nan")
    sel = W >= threshold * W[-1]
    return float(np.max(np.asarray(energy["kinetic"])[sel] / W[sel]))
