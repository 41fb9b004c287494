"""T1, the elastic steel beam (paper §3.1-3.2), against the series solution."""
import functools

import numpy as np
import pytest

from particle.core.run import simulate
from particle.core.scene import load_scene, parse_scene
from particle.pm.integrate import Stepper, run_steps
from particle.pm.model import build_model
from particle.pm.timestep import stable_dt
from studies.engine.steel_beam import lattice_measures
from conftest import T1, block_scene, peak_and_period

SPACING = {200: 0.04, 800: 0.02, 3200: 0.01, 12800: 0.005}
LATTICE_BEAM_TOL = 0.001      # PM against the beam its lattice is: peak and period
CONTINUUM_TOL = 0.003         # the corrected variant (shear_factor = 2) against the continuum Timoshenko beam


@functools.lru_cache(maxsize=None)
def t1(n: int = 800, *overrides: str):
    scene = load_scene(T1, [f"bodies.beam.spacing={SPACING[n]}", "output.history_every=1", *overrides])
    res = simulate(scene, progress=False)
    assert res.summary["status"] == "complete"
    return res


def measured(res):
    return peak_and_period(res.t, -res.columns["load_point_v"])


def run_t1(n: int, *overrides: str):
    """A T1 run, not cached (the mutation tests build their models under a perturbation)."""
    res = simulate(load_scene(T1, [f"bodies.beam.spacing={SPACING[n]}", "output.history_every=1", *overrides]),
                   progress=False)
    assert res.summary["status"] == "complete"
    return res


def lattice_beam_errors(res) -> tuple[float, float]:
    """Relative peak and period errors of a T1 run against its lattice-equivalent beam (particle.analytic.lattice_beam:
    span, lumped I and rotary inertia from the scene's particles, G_eff = shear_factor G/2 in closed form)."""
    pk, _, T = measured(res)
    ref = lattice_measures(res.model.scene)["lattice beam"]
    return pk / ref.peak - 1, T / ref.period - 1


def continuum_errors(res, series) -> tuple[float, float]:
    pk, _, T = measured(res)
    pk_ref, _, T_ref = series["timoshenko"]
    return pk / pk_ref - 1, T / T_ref - 1


def lattice_beam_check(res) -> bool:
    """The validation check of a printed T1 run: within LATTICE_BEAM_TOL of its lattice-equivalent beam."""
    return all(abs(e) <= LATTICE_BEAM_TOL for e in lattice_beam_errors(res))


@pytest.mark.validation
@pytest.mark.parametrize("n", [200, 800])
def test_t1_against_its_lattice_equivalent_beam(n):
    dp, dT = lattice_beam_errors(t1(n))
    print(f"N={n}: against the lattice-equivalent beam: peak {dp:+.4%}, period {dT:+.4%}")
    assert lattice_beam_check(t1(n))


@pytest.mark.validation
@pytest.mark.slow
def test_corrected_variant_against_the_continuum(t1_series):
    # shear_factor = 2 gives the lattice the material G; its limit is the continuum Timoshenko beam. At
    # D = 5 mm the geometry shift (span L - D) and the lattice's own error are small enough for 0.3 %
    dp, dT = continuum_errors(t1(12800, "solver.shear_factor=2"), t1_series)
    print(f"corrected, N=12800: against the continuum Timoshenko beam: peak {dp:+.4%}, period {dT:+.4%}")
    assert abs(dp) <= CONTINUUM_TOL and abs(dT) <= CONTINUUM_TOL


@pytest.mark.validation
@pytest.mark.parametrize("n, tol", [(800, 0.015), (200, 0.03)])
def test_t1_peak_and_period_against_timoshenko(n, tol, t1_series):
    # targets: 1.5 % (800) and 3 % (200); the lattice error is O(D) from the support sitting
    # at the end particle's centre (span 3.2 m - D), well inside these bounds at both resolutions
    pk, tp, T = measured(t1(n))
    pk_ref, tp_ref, T_ref = t1_series["timoshenko"]
    print(f"N={n}: peak {pk * 1e3:.3f} mm ({pk / pk_ref - 1:+.2%}), period {T * 1e3:.3f} ms ({T / T_ref - 1:+.2%})")
    assert abs(pk / pk_ref - 1) < tol
    assert abs(T / T_ref - 1) < tol


@pytest.mark.validation
def test_boundary_treatment_brings_the_result_closer_to_the_series(t1_series):
    # paper Fig. 13: without the treatment the peak is far too small and the period too short
    pk_ref, _, T_ref = t1_series["timoshenko"]
    on, off = measured(t1(200)), measured(t1(200, 'solver.boundary="none"'))
    ratio = off[0] / on[0]
    print(f"peak without / with treatment = {ratio:.3f}; periods {off[2] * 1e3:.2f} / {on[2] * 1e3:.2f} ms")
    assert abs(on[0] / pk_ref - 1) < abs(off[0] / pk_ref - 1)
    assert abs(on[2] / T_ref - 1) < abs(off[2] / T_ref - 1)
    assert off[0] < on[0] and off[2] < on[2]


@pytest.mark.validation
@pytest.mark.slow
def test_beta4_is_softer_and_the_excess_shrinks_with_refinement():
    # paper Fig. 15-16: larger beta -> larger amplitude, longer period; the effect shrinks with more particles
    excess = []
    for n in (200, 800, 3200):
        b1, b4 = measured(t1(n)), measured(t1(n, "solver.beta=4"))
        excess.append(b4[0] / b1[0] - 1)
        assert b4[2] > b1[2]
    print("beta=4 peak excess over beta=1:", [f"{e:+.2%}" for e in excess])
    assert all(e > 0 for e in excess)
    assert excess[0] > excess[1] > excess[2]


@pytest.mark.verification
@pytest.mark.parametrize("overrides", [(), ("solver.beta=4",), ('solver.kinematics="corotational"',)])
def test_elastic_energy_balance(overrides):
    # central differences conserve a shadow energy: |KE + SE - W| / W stays O((w dt)^2) small, < 0.5 %
    res = t1(800, *overrides)
    assert res.summary["energy"]["max_rel_error"] < 0.005


@pytest.mark.validation
def test_wave_front_speed_in_a_particle_row():
    # a row of particles under an end step load carries a bar wave at c = sqrt(E / rho); the front
    # (half of the plateau velocity sigma / (rho c)) must sit at c t within two spacings
    D, n = 0.01, 400
    scene = block_scene(nx=n, ny=1, D=D, solver={"t_end": 0.5 * n * D / np.sqrt(2e11 / 7850)})
    sigma = 1e6
    scene["loads"] = {"push": {"select": {"edge": "left"}, "force": sigma * D * 0.1, "direction": [1.0, 0.0],
                               "history": {"kind": "constant"}}}
    model = build_model(parse_scene(scene))
    c = np.sqrt(2e11 / 7850)
    dt, _ = stable_dt(model)
    steps = int(0.5 * n * D / c / dt)
    last = {}
    run_steps(Stepper(model, dt), steps, steps, lambda s: last.update(s=s), progress_every=0)
    vx = last["s"].V[:, 0]
    plateau = sigma / (7850 * c)
    front = model.particles.x[np.flatnonzero(vx > 0.5 * plateau).max(), 0]
    assert abs(front - c * last["s"].t) < 2 * D
