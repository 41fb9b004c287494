"""The shipped B4 notched beam (studies/scenes/notched_beam_b4.toml) against the measured peak band of
Gregoire et al. (2013) (the validation metric of studies/validation.py), its quasi-static loading, and the
metric's power."""
import functools

import numpy as np
import pytest

from particle.core.run import simulate
from particle.core.scene import load_scene
from studies.validation import measured, verdict
from conftest import SCENES

B4 = SCENES / "notched_beam_b4.toml"


@functools.lru_cache(maxsize=None)
def _run(*overrides: str):
    res = simulate(load_scene(B4, list(overrides)), progress=False)
    assert res.summary["status"] == "complete", res.summary["reason"]
    return res


def _curve(res) -> tuple[np.ndarray, np.ndarray]:
    return res.columns["cmod"], -res.columns["load"]


def _criterion(cmod: np.ndarray, load: np.ndarray) -> tuple[bool, float, float]:
    """The validation metric of studies/validation.py (`verdict`): the peak inside the measured peak band.
    Returns (accepted, peak [N], model-form error)."""
    peak = float(load.max())
    ok, err = verdict(peak)
    return ok, peak, err


@pytest.mark.validation
@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="model form, not resolution: the shipped scene (fib MC2010 bilinear law, one "
                   "particle per support) peaks at 1225 N at D = 3.125 mm and 1223 N at D = 1.5625 mm (0.13 % apart), "
                   "10 % above the measured peak band 933-1114 N; with linear softening 1307 N (issue 26)")
def test_shipped_scene_peak_inside_the_measured_peak_band():
    ok, peak, err = _criterion(*_curve(_run()))
    print(f"peak {peak:.0f} N, model-form error {100 * err:.1f} %")
    assert ok


@pytest.mark.verification
@pytest.mark.slow
def test_shipped_scene_is_quasi_static_and_balances_energy():
    # the inertia check: kinetic energy / external work < 1 % over the loading
    res = _run()
    assert res.summary["inertia_ratio"] < 0.01
    assert res.summary["energy"]["max_rel_error"] < 1e-3
    cmod, load = _curve(res)
    assert cmod[-1] > 0.2e-3 and load.max() > 0


@pytest.mark.validation
@pytest.mark.slow
def test_the_criterion_accepts_the_measurement_and_rejects_a_wrong_model():
    # mutation checks of the metric itself: the middle of the measured envelope passes; the same curve
    # 50 % higher, or a model with twice the tensile strength (coarse D = 6.25 mm), fails
    env = measured()
    mid = 0.5 * (env["lo"] + env["hi"]).to_numpy()
    assert _criterion(env["cmod"].to_numpy(), mid)[0]
    assert not _criterion(env["cmod"].to_numpy(), 1.5 * mid)[0]
    wrong = _run("bodies.beam.spacing=0.00625", "materials.concrete.tensile_strength=7.8e6")
    assert not _criterion(*_curve(wrong))[0]


@pytest.mark.verification
@pytest.mark.slow
def test_half_the_loading_rate_changes_the_peak_load_by_less_than_one_percent():
    # the shipped scene (D = 3.125 mm) at 5 mm/s against 2.5 mm/s over twice the time. Not at D = 6.25 mm:
    # there the load rings by +/- 85 N about the peak as the four ligament rows break, so its sampled peak
    # depends on the record interval (1240 N every 100 steps, 1310 N every step; 1295 N at 2.5 mm/s)
    full = _run()
    half = _run("supports.load.velocity=[0.0, -0.0025]", "solver.t_end=0.06")
    p_full, p_half = (-full.columns["load"]).max(), (-half.columns["load"]).max()
    print(f"peak {p_full:.1f} N at 5 mm/s, {p_half:.1f} N at 2.5 mm/s")
    assert abs(p_full - p_half) < 0.01 * p_half
