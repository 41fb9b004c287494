"""studies.fem_convergence: the spread-load series against the closed-form static deflection."""
from __future__ import annotations

import numpy as np
import pytest

from particle.analytic.series import euler_bernoulli_modes
from studies.fem_convergence import spread_load
from conftest import T1_BEAM

pytestmark = pytest.mark.validation


@pytest.mark.parametrize("a_over_L", [0.0125, 0.4, 1.0])
def test_spread_load_gives_the_static_midspan_deflection_of_a_patch_load(a_over_L):
    # simply supported beam, total load P uniform over a midspan length a:
    # delta = P (L^3 - L a^2 / 2 + a^3 / 8) / (48 EI); the modal static sum is sum gain_n / omega_n^2
    b = T1_BEAM
    a = a_over_L * b.L
    modes = spread_load(euler_bernoulli_modes(b, tol=1e-12), b.L, a, 1)
    static = float(np.sum(modes.gain / modes.omega ** 2))
    closed = (b.L ** 3 - b.L * a ** 2 / 2 + a ** 3 / 8) / (48 * b.EI)
    assert static == pytest.approx(closed, rel=1e-6)
    point = float(np.sum(euler_bernoulli_modes(b, tol=1e-12).gain / euler_bernoulli_modes(b, tol=1e-12).omega ** 2))
    assert (static < point) == (a > 0)
