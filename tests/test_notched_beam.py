"""The shipped B4 notched beam (studies/scenes/notched_beam_b4.toml) against the measured
load-CMOD envelope of Gregoire et al. (2013), its quasi-static loading, and the criterion's power."""
import functools

import numpy as np
import pytest

from particle.core.run import simulate
from particle.core.scene import load_scene
from studies.validation import measured, peak_band
from conftest import SCENES

B4 = SCENES / "notched_beam_b4.toml"


@functools.lru_cache(maxsize=None)
def _run(*overrides: str):
    res = simulate(load_scene(B4, list(overrides)), progress=False)
    assert res.summary["status"] == "complete", res.summary["reason"]
    return res


def _curve(res) -> tuple[np.ndarray, np.ndarray]:
    return res.columns["cmod"], -res.columns["load"]


def _criterion(cmod: np.ndarray, load: np.ndarray) -> tuple[bool, bool, float, float]:
    """The acceptance test: peak inside the measured peak band widened by 5 %, and the load at a CMOD of
    0.05 mm (past the peak) inside the envelope there widened by 15 %. Returns (peak ok, post-peak ok,
    peak, load at 0.05 mm)."""
    env = measured()
    lo, hi = peak_band(env)
    peak = float(load.max())
    c = np.maximum.accumulate(cmod)
    keep = np.concatenate([[True], np.diff(c) > 0])
    p05 = float(np.interp(0.05e-3, c[keep], load[keep]))
    e_lo, e_hi = (float(np.interp(0.05e-3, env["cmod"], env[k])) for k in ("lo", "hi"))
    return 0.95 * lo <= peak <= 1.05 * hi, 0.85 * e_lo <= p05 <= 1.15 * e_hi, peak, p05


@pytest.mark.validation
@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="the honest model falls outside the measurement: at D = 3.125 mm the shipped "
                   "scene peaks at 1501 N (band 933-1114 N, +5 %: 1170 N) and carries 1458 N at CMOD 0.05 mm "
                   "(envelope 637-897 N, +15 %: 1032 N); grid uncertainty of the peak ~560 N (D 6.25 -> 3.125 mm), "
                   "decreasing with D (reports/validation)")
def test_shipped_scene_peak_and_post_peak_load_inside_the_measured_envelope():
    peak_ok, post_ok, peak, p05 = _criterion(*_curve(_run()))
    print(f"peak {peak:.0f} N, load at CMOD 0.05 mm {p05:.0f} N")
    assert peak_ok and post_ok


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
    # mutation checks of the criterion itself: the middle of the measured envelope passes; the same curve
    # 50 % higher, or a model with twice the tensile strength (coarse D = 6.25 mm), fails
    env = measured()
    mid = 0.5 * (env["lo"] + env["hi"]).to_numpy()
    assert _criterion(env["cmod"].to_numpy(), mid)[:2] == (True, True)
    assert _criterion(env["cmod"].to_numpy(), 1.5 * mid)[:2] == (False, False)
    wrong = _run("bodies.beam.spacing=0.00625", "materials.concrete.tensile_strength=7.8e6")
    assert _criterion(*_curve(wrong))[:2] == (False, False)


@pytest.mark.verification
@pytest.mark.slow
def test_half_the_loading_rate_changes_the_peak_load_by_less_than_one_percent():
    # D = 6.25 mm: 5 mm/s (the scene) against 2.5 mm/s over twice the time
    full = _run("bodies.beam.spacing=0.00625")
    half = _run("bodies.beam.spacing=0.00625", "supports.load.velocity=[0.0, -0.0025]", "solver.t_end=0.06")
    p_full, p_half = (-full.columns["load"]).max(), (-half.columns["load"]).max()
    print(f"peak {p_full:.1f} N at 5 mm/s, {p_half:.1f} N at 2.5 mm/s")
    assert abs(p_full - p_half) < 0.01 * p_half
