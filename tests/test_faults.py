"""Faults of a run: the energy check with late loads, initial velocities and moving supports (known
answers); the output folder's lock and its stale files; resource estimates and refusals."""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from particle.core.cli import info, main
from particle.core.resources import check
from particle.core.run import simulate
from particle.core.scene import SceneError, load_scene, parse_scene
from particle.pm.model import build_model
from particle.pm.resources import estimate
from particle.pm.timestep import stable_dt
from conftest import ROOT, T1

SHORT = ["--set", "solver.t_end=2e-4", "--set", "output.frames_every=0", "--quiet"]
E, RHO, D, B = 2e11, 7850.0, 0.01, 0.1


def body_scene(nx: int, ny: int, **extra) -> dict:
    raw = {"title": "bar", "materials": {"steel": {"model": "elastic", "E": E, "nu": 0.3, "density": RHO}},
           "bodies": {"bar": {"origin": [0.0, 0.0], "size": [nx * D, ny * D], "spacing": D, "thickness": B,
                              "material": "steel"}},
           "solver": {"t_end": 1e-4}, "output": {"history_every": 1, "frames_every": 0}}
    raw.update(extra)
    return raw


# --- 6. energy check: late loads, initial velocities, moving supports ---------------------------------

@pytest.mark.validation
@pytest.mark.parametrize("history", ["step", "table"])
def test_step_load_after_t0_on_a_spring_mass_follows_the_closed_form(history):
    """Two particles in a row, the left one fixed: the right one is a mass m = rho D^2 b on the axial
    spring k = E D b / D (c = 2d/n0 = 1, w = 1 on the beta = 1 lattice with ghosts). A force F from
    t0 = 2.0037 periods/10 on: x(t) = F/k (1 - cos w (t - t0)). omega dt = 0.01, so the step, resolved
    to one time step, shifts the phase by at most 1 %: tolerance 2 % of F/k. Before, the run was aborted
    as unstable at the first loaded step."""
    k, m = E * D * B / D, RHO * D * D * B
    w = math.sqrt(k / m)
    dt = 0.01 / w
    t0, F = 0.20037 * 2 * math.pi / w, 1e4
    hist = ({"kind": "step", "start_time": t0} if history == "step" else {"kind": "table", "points": [[t0, 1.0]]})
    raw = body_scene(2, 1, supports={"left": {"kind": "fixed", "select": {"point": [0.005, 0.005]}}},
                     loads={"p": {"force": F, "direction": [1.0, 0.0], "select": {"point": [0.015, 0.005]},
                                  "history": hist}},
                     probes={"x": {"kind": "displacement", "at": [0.015, 0.005], "component": "x"}})
    raw["solver"].update(dt=dt, t_end=t0 + 2.5 * 2 * math.pi / w)
    res = simulate(parse_scene(raw), None, progress=False)
    assert res.summary["status"] == "complete", res.summary["reason"]
    exact = np.where(res.t > t0, F / k * (1 - np.cos(w * (res.t - t0))), 0.0)
    assert np.max(np.abs(res.columns["x"] - exact)) < 0.02 * F / k
    assert res.summary["energy"]["max_rel_error"] < 0.01


@pytest.mark.verification
def test_free_body_with_an_initial_velocity_keeps_its_kinetic_energy():
    """A free 10 x 3 body moving rigidly at v: KE = 1/2 M |v|^2 at every step, no strain."""
    v = (3.0, -1.0)
    raw = body_scene(10, 3, initial_velocity={"all": {"select": {"box": [-1.0, -1.0, 1.0, 1.0]}, "value": list(v)}},
                     probes={"ke": {"kind": "energy", "component": "kinetic"},
                             "se": {"kind": "energy", "component": "strain"},
                             "err": {"kind": "energy", "component": "error"}})
    res = simulate(parse_scene(raw), None, progress=False)
    assert res.summary["status"] == "complete"
    M = RHO * 10 * D * 3 * D * B
    E0 = 0.5 * M * (v[0] ** 2 + v[1] ** 2)
    assert np.allclose(res.columns["ke"], E0, rtol=1e-12, atol=0)
    assert np.max(np.abs(res.columns["se"])) < 1e-20 * M
    # the error probe counts the initial energy E0, as the summary does: KE + SE + D - W - E0 = 0, not E0
    assert np.max(np.abs(res.columns["err"])) < 1e-12 * E0


@pytest.mark.verification
def test_bar_pulled_by_a_moving_support_moves_its_end_and_balances_energy():
    """A 20 x 1 bar, the left end held in x, the right end moved at v = 0.5 m/s from t = 0: the end
    follows v t exactly, and KE + SE - W - E0 (E0: the moving end's kinetic energy) is the O(dt^2)
    error of central differences: it falls 4x when dt halves (measured 0.39 % -> 0.093 % at safety
    0.4 -> 0.2). A bookkeeping offset (E0 counted as an error, as before) would not converge."""
    v = 0.5
    errors = []
    for safety in (0.4, 0.2):
        raw = body_scene(20, 1, supports={
            "left": {"kind": "roller", "fix": "x", "select": {"point": [0.005, 0.005]}},
            "right": {"kind": "roller", "fix": "x", "select": {"point": [0.195, 0.005]}, "velocity": [v, 0.0]}},
            probes={"end": {"kind": "displacement", "at": [0.195, 0.005], "component": "x"}})
        raw["solver"].update(t_end=2e-4, safety=safety)
        res = simulate(parse_scene(raw), None, progress=False)
        assert res.summary["status"] == "complete", res.summary["reason"]
        assert np.allclose(res.columns["end"], v * res.t, rtol=1e-9, atol=1e-15)
        errors.append(res.summary["energy"]["max_rel_error"])
    assert 3.5 < errors[0] / errors[1] < 4.5 and errors[1] < 2e-3, errors


def test_documented_late_step_history_runs(tmp_path, capsys):
    assert main(["run", str(T1), "--out", str(tmp_path), "--set", 'loads.impact.history={kind="step", start_time=1e-3}',
                 "--set", "solver.t_end=0.0015", "--set", "output.frames_every=0", "--quiet"]) == 0


# --- 5. the output folder's lock ----------------------------------------------------------------------

HOLD = ("import sys, time\nfrom particle.core.outdir import claim\ncm = claim(sys.argv[1])\ncm.__enter__()\n"
        "print('held', flush=True)\ntime.sleep(120)\n")


def test_a_busy_folder_is_refused_naming_the_holder_and_a_stale_lock_is_taken_over(tmp_path, capsys):
    out = tmp_path / "run"
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(out)], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        t0 = time.perf_counter()
        assert main(["run", str(T1), "--out", str(out), *SHORT]) == 2
        err = capsys.readouterr().err.strip()
        assert "in use by another run" in err and f"pid {holder.pid}" in err and len(err.splitlines()) == 1
        assert time.perf_counter() - t0 < 30
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    assert main(["run", str(T1), "--out", str(out), *SHORT]) == 0          # the killed holder's lock is stale
    err = capsys.readouterr().err
    assert "stale lock" in err and f"pid {holder.pid}" in err
    assert not (out / ".lock").exists()                                    # released and removed at the end


@pytest.mark.slow
def test_two_concurrent_runs_never_share_a_folder(tmp_path):
    """Two real `particle run`s started together on one folder: one runs, the other is refused. The run holds
    the folder about 5 s (0.2 s simulated), far longer than the two processes' start-up may differ on a
    loaded machine (at 0.02 s it held 0.65 s, and a CI dry run once saw both finish one after the other)."""
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "particle.core.cli", "run", str(T1), "--out", str(out), "--set", "solver.t_end=0.2",
           "--set", "output.frames_every=200", "--quiet"]
    procs = [subprocess.Popen(cmd, cwd=ROOT, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
             for _ in range(2)]
    results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    codes = sorted(r for r, _ in results)
    assert codes == [0, 2], results
    assert any("in use by another run" in e for _, e in results)
    pvd = (out / "frames.pvd").read_text()
    assert pvd.count("<DataSet") == len(list((out / "frames").glob("*.vtu")))


# --- 9. stale files and signals during set-up -------------------------------------------------------

@pytest.mark.parametrize("how", ["sigint", "sigterm"])
def test_interrupted_set_up_leaves_the_previous_runs_files(tmp_path, capsys, monkeypatch, how):
    """A signal during set-up ends the run before it has written anything: the earlier run's files stay."""
    out = tmp_path / "run"
    assert main(["run", str(T1), "--out", str(out), "--set", "solver.t_end=2e-4", "--set", "output.frames_every=20",
                 "--set", "output.checkpoint_every=20", "--quiet"]) == 0
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    import particle.pm.solver

    def interrupt(*a, **k):
        if how == "sigint":
            raise KeyboardInterrupt
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)
    monkeypatch.setattr(particle.pm.solver, "build_model", interrupt)
    assert main(["run", str(T1), "--out", str(out), *SHORT]) == 130
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    assert json.loads((out / "summary.json").read_text())["status"] == "complete"


# --- 8. resources ----------------------------------------------------------------------------------

@pytest.mark.verification
@pytest.mark.parametrize("beta, method", [(1.0, "pm"), (4.0, "pm"), (1.0, "dem")])
def test_estimates_bound_the_built_model(beta, method):
    """Bonds: the interior count, an upper bound (the boundary rows lack neighbours: +3.9 % at beta = 4 on
    the 160 x 20 beam); dt from a 16 x 16 patch within 5 % of the model's own."""
    scene = load_scene(T1, ["bodies.beam.spacing=0.01", f"solver.beta={beta}", f'solver.method="{method}"'])
    est = estimate(scene)
    model = build_model(scene)
    dt, _ = stable_dt(model)
    assert est["particles"] == model.particles.n
    assert model.bonds.n <= est["bonds_estimate"] <= 1.05 * model.bonds.n
    assert abs(est["dt_estimate"] / dt - 1) < 0.05


def test_info_at_1_28_million_particles_is_fast_and_states_the_estimates():
    scene = load_scene(T1, ["bodies.beam.spacing=0.0005"])
    t0 = time.perf_counter()
    out = info(scene)
    assert time.perf_counter() - t0 < 10
    assert out["particles"] == 1_280_000 and "note" in out
    assert out["memory_estimate_mb"] > 500 and out["run_time_estimate_s"] > 0 and out["steps_estimate"] > 0


@pytest.fixture
def no_setup(monkeypatch):
    import particle.pm.solver

    def refuse(*a, **k):
        raise AssertionError("the model was built")
    monkeypatch.setattr(particle.pm.solver, "build_model", refuse)


def test_a_scene_beyond_the_memory_is_refused_naming_the_estimate(tmp_path, capsys, no_setup):
    assert main(["run", str(T1), "--out", str(tmp_path), "--set", "bodies.beam.spacing=0.00002", *SHORT]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "bodies.beam.spacing" in err and "MB" in err and "--allow-large" in err


def test_a_step_count_beyond_1e9_is_refused_and_absurd_values_warned(tmp_path, capsys, no_setup):
    assert main(["run", str(T1), "--out", str(tmp_path), "--set", "materials.steel.E=1e300", *SHORT]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines[0].startswith("warning: materials.steel.E") and "steps" in lines[1] and "solver.t_end" in lines[1]
    assert main(["run", str(T1), "--out", str(tmp_path), "--set", "materials.steel.density=1e-30", *SHORT]) == 2
    assert "materials.steel.density" in capsys.readouterr().err


def test_allow_large_lifts_the_refusal():
    est = {"memory_estimate_mb": 1e9, "available_memory_mb": 1.0, "steps_estimate": 10 ** 12, "particles": 1,
           "size_field": "bodies.b.spacing", "size_label": "1 particles", "dt_estimate": 1e-9}
    with pytest.raises(SceneError):
        check(est)
    check(est, allow_large=True)
