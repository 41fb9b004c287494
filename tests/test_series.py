"""The series (modal) solution of the simply supported beam (paper eq. 10)."""
import numpy as np
import pytest

from particle.analytic.series import Beam, euler_bernoulli_modes, midspan_response, timoshenko_modes
from conftest import T1_BEAM, T1_PULSE


def static_sum(modes, P=1.0):
    return P * np.sum(modes.gain / modes.omega ** 2)


def test_static_limit_euler_bernoulli_equals_PL3_48EI():
    # the modal sum of 2P/(m L w_n^2) over odd n is P L^3 / 48 EI exactly (sum 1/n^4 = pi^4/96); tail < 1e-7
    m = euler_bernoulli_modes(T1_BEAM, tol=1e-9)
    assert static_sum(m, 1e6) == pytest.approx(T1_BEAM.static_midspan(1e6), rel=1e-6)
    assert T1_BEAM.static_midspan(1e6) == pytest.approx(0.0512, rel=1e-12)     # stated: 51.20 mm
    assert (T1_BEAM.L, T1_BEAM.h, T1_BEAM.b, T1_BEAM.E, T1_BEAM.nu, T1_BEAM.rho) == (3.2, 0.2, 0.1, 2e11, 0.3, 7850.0)
    assert T1_PULSE == ([0.0, 2.5e-3, 5e-3], [0.0, 1e6, 0.0])


def test_static_limit_timoshenko_adds_shear_deflection():
    # Timoshenko statics: P L^3/48EI + P L/(4 kappa G A); the shear series converges like 1/n^2, hence 1e-4
    m = timoshenko_modes(T1_BEAM, tol=1e-9)
    assert static_sum(m, 1e6) == pytest.approx(T1_BEAM.static_midspan(1e6, shear=True), rel=1e-4)


def test_ramp_to_constant_load_oscillates_about_static():
    # a slow ramp (10 first periods) to a constant load: quasi-static, the response stays within 1 % of static
    m = euler_bernoulli_modes(T1_BEAM)
    T1 = 2 * np.pi / m.omega[0]
    t = np.linspace(10 * T1, 12 * T1, 2001)
    u = midspan_response(m, t, [0.0, 10 * T1], [0.0, 1e6])
    assert np.max(np.abs(u / T1_BEAM.static_midspan(1e6) - 1)) < 0.01


def test_modal_sum_converges():
    # successive truncations approach the converged response monotonically in max error
    t = np.linspace(0, 0.04, 4001)
    full = euler_bernoulli_modes(T1_BEAM, tol=1e-10)
    ref = midspan_response(full, t, [0, 2.5e-3, 5e-3], [0, 1e6, 0])
    errs = []
    for k in (1, 2, 4, 8):
        m = type(full)(full.omega[:k], full.gain[:k])
        errs.append(np.max(np.abs(midspan_response(m, t, [0, 2.5e-3, 5e-3], [0, 1e6, 0]) - ref)))
    assert all(b < a for a, b in zip(errs, errs[1:]))
    assert errs[-1] < 1e-3 * np.max(np.abs(ref))


@pytest.mark.parametrize("slender", [16, 64, 256])
def test_timoshenko_tends_to_euler_bernoulli(slender):
    # shear and rotary inertia corrections scale like (h/L)^2: the first-frequency gap must shrink accordingly
    beam = Beam(L=3.2, h=3.2 / slender, b=0.1, E=2e11, nu=0.3, rho=7850.0)
    w_eb = euler_bernoulli_modes(beam).omega[0]
    w_t = timoshenko_modes(beam).omega[0]
    gap = 1 - w_t / w_eb
    assert 0 < gap < 8.0 / slender ** 2


@pytest.mark.validation
def test_t1_series_numbers_match_independent_computation(t1_series):
    # independently computed T1 values, stated with the T1 definition (rho = 7850): EB peak 34.010 mm at 8.09 ms,
    # period 22.370 ms; Timoshenko peak 34.15 mm, period 22.51 ms; agreement to their printed digits
    pk, tp, T = t1_series["euler_bernoulli"]
    assert pk == pytest.approx(0.034010, abs=1e-6)
    assert tp == pytest.approx(8.09e-3, abs=0.01e-3)
    assert T == pytest.approx(22.370e-3, abs=0.001e-3)
    pk, tp, T = t1_series["timoshenko"]
    assert pk == pytest.approx(0.03415, abs=0.01e-3)
    assert T == pytest.approx(22.51e-3, abs=0.015e-3)
