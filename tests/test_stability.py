"""Hard cases stay numerically stable, each with a physical criterion."""
import numpy as np
import pytest

from particle.analytic.series import first_peak
from particle.core.run import simulate
from particle.core.scene import load_scene, parse_scene
from particle.pm.model import build_model
from conftest import SCENES, T1, block_scene

pytestmark = pytest.mark.stability
COLLAPSE = ["loads.impact.force=1.5e6", "loads.impact.select.span=[1.5, 1.6]", "solver.t_end=0.03"]


def energy_error_series(res):
    c = res.columns
    W = c["external"]
    return (c["kinetic"] + c["strain"] + c.get("dissipated", 0.0) - W) / W[-1]


@pytest.mark.slow
@pytest.mark.parametrize("safety", [0.8, 0.95])
def test_long_free_vibration_conserves_energy_without_drift(safety):
    # 100 first-mode periods (2.25 s) after the pulse, 200 particles: leapfrog conserves a shadow
    # energy, so |KE + SE - W| / W stays below 0.5 % and shows no trend (fitted drift < 0.05 %)
    res = simulate(load_scene(T1, ["bodies.beam.spacing=0.04", "solver.t_end=2.25", f"solver.safety={safety}",
                                   "output.history_every=50"]), progress=False)
    assert res.summary["status"] == "complete"
    err = energy_error_series(res)
    free = res.t > 5e-3
    assert np.max(np.abs(err[free])) < 0.005
    slope = np.polyfit(res.t[free], err[free], 1)[0]
    assert abs(slope * (res.t[-1] - 5e-3)) < 5e-4


@pytest.mark.slow
def test_beta4_cosine_weight_at_12800_particles_is_stable():
    # the finest T1 lattice with the widest stencil and a smooth weight: finite, energy kept to 0.5 %
    res = simulate(load_scene(T1, ["bodies.beam.spacing=0.005", "solver.beta=4", 'solver.weight="cosine"',
                                   "output.history_every=100"]), progress=False)
    assert res.summary["status"] == "complete"
    assert res.summary["counts"]["particles"] == 12800
    assert res.summary["energy"]["max_rel_error"] < 0.005
    assert 0.030 < first_peak(res.t, -res.columns["load_point_v"])[0] < 0.040


def test_plastic_collapse_under_three_times_the_load():
    # T2 with 3 P on a 100 mm patch: a plastic hinge forms at midspan; the run must stay finite,
    # conserve energy to 2 % and reach a hinge rotation 2 w / L above 0.1 rad (first yield: ~0.01)
    res = simulate(load_scene(SCENES / "steel_beam_plastic.toml", COLLAPSE), progress=False)
    assert res.summary["status"] == "complete"
    assert res.summary["energy"]["max_rel_error"] < 0.02
    w = -res.columns["load_point_v"]
    assert np.all(np.isfinite(w))
    assert 2 * w.max() / 3.2 > 0.1


def test_an_instability_stops_the_run_cleanly_and_names_where(tmp_path):
    # corotational kinematics, same collapse: at ~16 ms the loaded corner particle is pushed across the
    # symmetry plane, its bond to its own mirror image flips and energy is created. The run must stop
    # at once, say where, keep what it recorded and mark the summary aborted.
    import json
    res = simulate(load_scene(SCENES / "steel_beam_plastic.toml", [*COLLAPSE, 'solver.kinematics="corotational"']),
                   tmp_path, progress=False)
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == "aborted"
    for word in ("step", "t =", "particle", "energy growth"):
        assert word in s["reason"]
    assert (tmp_path / "history.csv").exists() and 0 < len(res.t) and res.t[-1] < 0.03
    assert np.all(np.isfinite(res.columns["load_point_v"]))


def checkerboard(model) -> np.ndarray:
    ij = model.particles.ij
    return np.where((ij[:, 0] + ij[:, 1]) % 2 == 0, 1.0, -1.0)


@pytest.mark.parametrize("beta, zero", [(1.0, True), (4.0, False)])
def test_checkerboard_rotation_is_a_zero_energy_mode_only_for_beta1(beta, zero):
    # theta_i = (-1)^(i+j) phi gives gamma = -(theta_i + theta_j)/2 = 0 on every axial (beta = 1) bond
    m = build_model(load_scene(T1, [f"solver.beta={beta}"]))
    U = np.zeros((m.particles.n, 3))
    U[:, 2] = 1e-4 * checkerboard(m)
    F = np.zeros_like(U)
    m.internal_forces(U, F)
    scale = m.area * 2e11 * 1e-4
    assert (np.max(np.abs(F)) < 1e-12 * scale) == zero


def test_a_force_load_cannot_excite_the_checkerboard_mode():
    # the mode is a null vector of the symmetric stiffness, so it is K-orthogonal to every force
    # response: an off-centre single-particle load with a horizontal component leaves its amplitude at
    # round-off (no remedy is needed for force loads; beta >= 4 removes the mode altogether)
    scene = load_scene(T1, ["loads.impact.select={point=[0.7, 0.2]}", "loads.impact.direction=[0.6, -0.8]",
                            "solver.t_end=0.01"])
    m = build_model(scene)
    from particle.pm.integrate import Stepper, run_steps
    from particle.pm.timestep import stable_dt
    dt, _ = stable_dt(m)
    st = Stepper(m, dt)
    amp = []
    run_steps(st, int(0.01 / dt), 50, lambda s: amp.append((abs(s.U[:, 2] @ checkerboard(m)) / len(m.particles.x),
                                                          np.max(np.abs(s.U[:, 2])))), progress_every=0)
    cb, theta = np.array(amp).T
    assert theta.max() > 1e-3
    assert np.max(cb) < 1e-9 * theta.max()


def test_cantilever_deflected_past_ten_percent_of_its_length_stays_stable():
    # elastic steel cantilever 1 m x 50 mm, clamped end, tip load ramped over 0.2 s to 2x the load
    # whose linear deflection is 7.5 % of L: corotational kinematics, finite, energy kept to 1 %
    scene = block_scene(nx=100, ny=5, D=0.01, solver={"t_end": 0.3, "kinematics": "corotational"})
    EI = 2e11 * 0.1 * 0.05 ** 3 / 12
    P = 2 * 3 * EI * 0.075
    scene["supports"] = {"clamp": {"kind": "fixed", "select": {"edge": "left"}}}
    scene["loads"] = {"tip": {"select": {"edge": "right"}, "force": P, "direction": [0.0, -1.0],
                              "history": {"kind": "table", "points": [[0.0, 0.0], [0.2, 1.0]]}}}
    scene["probes"] = {"tip": {"kind": "displacement", "at": [1.0, 0.025], "component": "y"},
                       **{k: {"kind": "energy", "component": k} for k in ("kinetic", "strain", "external")}}
    scene["output"] = {"history_every": 100}
    res = simulate(parse_scene(scene), progress=False)
    assert res.summary["status"] == "complete"
    tip = -res.columns["tip"]
    assert np.all(np.isfinite(tip)) and tip.max() > 0.1
    assert res.summary["energy"]["max_rel_error"] < 0.01
