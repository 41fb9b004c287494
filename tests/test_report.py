"""Report helpers (studies/report.py)."""
from __future__ import annotations

import numpy as np
import pytest

from studies.report import thin


@pytest.mark.verification
def test_thinning_a_long_curve_keeps_its_ends_and_every_bucket_extreme_in_order():
    t = np.linspace(0.0, 0.04, 60_001)
    y = np.sin(2 * np.pi * 45.0 * t) + 1e-3 * np.random.default_rng(0).standard_normal(t.size)
    y[12_345] = 5.0                                     # a one-sample spike
    tt, yy = thin(t, y, buckets=500)
    assert len(tt) <= 2 * 500 + 2 and np.all(np.diff(tt) > 0)
    assert (tt[0], tt[-1]) == (t[0], t[-1])
    assert yy.max() == y.max() == 5.0 and yy.min() == y.min()
    assert set(zip(tt, yy)) <= set(zip(t, y))            # samples of the curve, none made up
    tt, yy = thin(t[:60_000], y[:60_000], buckets=500)   # buckets of equal size, no shorter last one
    assert len(tt) <= 2 * 500 + 2 and yy.max() == 5.0
    short = t[:900], y[:900]
    assert thin(*short, buckets=500)[0] is short[0]       # short curves as they are
