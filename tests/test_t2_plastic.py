"""T2, the elasto-plastic steel beam (paper §3.3): particle method against the FEM J2 reference."""
import functools

import numpy as np
import pytest

from particle.analytic.residual import last_yield_time, residual_displacement
from particle.analytic.series import first_peak
from particle.core.run import simulate
from particle.core.scene import load_scene
from conftest import SCENES

T2 = SCENES / "steel_beam_plastic.toml"
LONG = 0.25        # s: long enough for the yielding to die out (< 1 % more plastic work after ~0.12 s)


@functools.lru_cache(maxsize=None)
def t2(*overrides: str):
    res = simulate(load_scene(T2, ["output.history_every=5", *overrides]), progress=False)
    assert res.summary["status"] == "complete", res.summary["reason"]
    return res


def peak_and_residual(res):
    down = -res.columns["load_point_v"]
    t_yield = last_yield_time(res.t, res.columns["dissipated"], rtol=0.01)
    return first_peak(res.t, down)[0], residual_displacement(res.t, down, t_yield)


@pytest.fixture(scope="module")
def fem_reference():
    # Q2 40x5 plane stress, J2: converged for the peak (80x10 differs by 0.1 %, measured when the test was
    # written) and cheap enough to run to 0.25 s for the residual displacement
    return peak_and_residual(t2('solver.method="fem"', "bodies.beam.spacing=0.04", f"solver.t_end={LONG}"))


@pytest.mark.validation
@pytest.mark.slow
def test_pm_800_beta1_against_fem_j2(fem_reference):
    # peak within 3 % and residual displacement (same definition) within 10 % of the FEM
    pk_ref, res_ref = fem_reference
    pk, res = peak_and_residual(t2(f"solver.t_end={LONG}"))
    print(f"PM 800 beta=1: peak {pk * 1e3:.2f} mm (FEM {pk_ref * 1e3:.2f}, {pk / pk_ref - 1:+.2%}); "
          f"residual {res * 1e3:.2f} mm (FEM {res_ref * 1e3:.2f}, {res / res_ref - 1:+.2%})")
    assert abs(pk / pk_ref - 1) < 0.03
    assert abs(res / res_ref - 1) < 0.10


@pytest.mark.verification
def test_plastic_energy_balance_and_monotone_dissipation():
    # KE + SE + W_p = W_ext within 1 %; plastic work never decreases
    res = t2()
    assert res.summary["energy"]["max_rel_error"] < 0.01
    d = res.columns["dissipated"]
    assert d[-1] > 0 and np.all(np.diff(d) >= 0)


@pytest.mark.verification
def test_beta4_leaves_a_smaller_permanent_set():
    # the diagonal springs of beta = 4 yield later than the axial ones: an apparent hardening that
    # shrinks the permanent set (a prototype gave 2-4 times smaller); at least 1.5 times here
    _, r1 = peak_and_residual(t2(f"solver.t_end={LONG}"))
    _, r4 = peak_and_residual(t2(f"solver.t_end={LONG}", "solver.beta=4"))
    print(f"residual beta=1 {r1 * 1e3:.2f} mm, beta=4 {r4 * 1e3:.2f} mm, ratio {r1 / r4:.2f}")
    assert r1 / r4 > 1.5
