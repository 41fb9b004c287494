"""The compiled fast paths against their plain counterparts: runs of steps compiled whole against the
Python step loop, the stress-free kernel variant, and the benchmark's kernel timing on a small block."""
import numpy as np
import pytest

from particle.core.run import simulate
from particle.core.scene import load_scene, parse_scene
from particle.pm import integrate
from particle.pm.model import build_model
from conftest import SCENES, block_scene


@pytest.mark.parametrize("scene_file, t_end, every", [("steel_beam_elastic.toml", 0.004, 10),    # a load history
                                                      ("steel_beam_elastic.toml", 0.004, 1),     # records every step
                                                      ("steel_beam_plastic.toml", 0.004, 1),     # spring state
                                                      ("tension_plate.toml", 0.002, 7),          # moving supports
                                                      ("rc_beam.toml", 0.002, 3)])               # two bond groups
def test_compiled_runs_of_steps_equal_the_python_step_loop_bit_for_bit(scene_file, t_end, every, monkeypatch, tmp_path):
    # Stepper.steps and the records inside compiled calls (Stepper.recorded) do Stepper.step's
    # operations in the same order, so every recorded number is equal; frames and checkpoints cut the
    # compiled calls into pieces on the way
    scene = load_scene(SCENES / scene_file, [f"solver.t_end={t_end}", f"output.history_every={every}",
                                             "output.frames_dt=0", "output.frames_every=97",
                                             "output.checkpoint_every=301"])
    fast = simulate(scene, tmp_path / "fast", progress=False)
    monkeypatch.setattr(integrate.Stepper, "_compilable", lambda self: False)       # every step in Python
    plain = simulate(scene, tmp_path / "plain", progress=False)
    assert fast.summary["steps_done"] == plain.summary["steps_done"]
    assert len(plain.t) > 10 and np.array_equal(fast.t, plain.t)
    for name in plain.columns:
        assert np.array_equal(fast.columns[name], plain.columns[name]), name
    assert (tmp_path / "fast" / "frames.pvd").read_text() == (tmp_path / "plain" / "frames.pvd").read_text()


def test_kernel_without_stress_store_gives_the_same_forces_and_leaves_stresses():
    m = build_model(parse_scene(block_scene(nx=20, ny=12, solver={"beta": 4.0})))
    U = np.random.default_rng(5).standard_normal((m.particles.n, 3)) * 1e-5
    F1, F2 = np.zeros_like(U), np.zeros_like(U)
    e1 = m.internal_forces(U, F1)
    g = m.groups[0]
    before = g.sn.copy()
    e2 = m.internal_forces(2.0 * U, F2, store=False)
    assert np.array_equal(F2, 2.0 * F1) and e2[0] == pytest.approx(4.0 * e1[0], rel=1e-12)
    assert np.array_equal(g.sn, before)


def test_unstable_run_is_caught_inside_a_compiled_run_of_steps():
    # dt far above the limit: the energy check inside the compiled steps stops the run and names the step
    scene = load_scene(SCENES / "steel_beam_elastic.toml", ["solver.t_end=0.002", "output.history_every=1000"])
    m = build_model(scene)
    st = integrate.Stepper(m, 1e-4)
    with pytest.raises(integrate.Unstable, match=r"unstable at step \d+"):
        st.steps(500)
    assert 10 <= st.n < 500


def test_benchmark_kernel_rate_on_a_small_block():
    from studies.bench.kernels import kernel_rate
    one, two = kernel_rate(1000, "elastoplastic", 3)
    for r in (one, two):
        assert r["bonds"] > r["particles"] > 900 and np.isfinite(r["bond_updates_per_s"]) and r["us_per_step"] > 0
    assert one["bytes_per_bond"] == two["bytes_per_bond"] < 300


def test_benchmark_stencil_series_on_a_small_block(tmp_path):
    # the three kernels on one model, one thread; the report's table, targets and opening finding
    import pandas as pd

    from studies.bench.kernels import stencil_rates
    from studies.bench.report import stencil_report
    rows = stencil_rates(900, 4.0, 5)
    assert [r["kernel"] for r in rows] == ["generated", "structured", "bond_list"]
    assert all(r["repeats"] == 5 and r["bond_updates_per_s"] > 0 and r["offsets"] == 8 for r in rows)
    assert rows[0]["bytes_moved_per_bond"] < rows[1]["bytes_moved_per_bond"] < rows[2]["bytes_moved_per_bond"]
    triad = {1: {"cpu_GBps": 10.0, "wall_GBps": 5.0}}
    df = stencil_report(pd.DataFrame(rows), triad, tmp_path, "python -m studies.bench --stencil")
    assert df["target"].tolist()[0] == 4.5e8 and df["met"].tolist()[1:] == ["-", "-"]
    readme = (tmp_path / "stencil_README.md").read_text().splitlines()
    assert readme[2].startswith("The generated kernel ran") and (tmp_path / "stencil.csv").exists()


def test_plain_lanczos_bounds_the_arpack_omega_max_from_above_closely():
    # the large-model path of the stable time step: never below ARPACK's converged value, at most 1e-3 above
    from particle.pm import timestep
    m = build_model(parse_scene(block_scene(nx=60, ny=40, solver={"beta": 4.0},
                                            symmetry={"s": {"axis": "x", "at": 0.6}})))
    exact = np.sqrt(timestep.eigen_estimate(m, tol=1e-12))
    saved = timestep.LANCZOS_DOFS
    try:
        timestep.LANCZOS_DOFS = 0
        upper = np.sqrt(timestep.eigen_estimate(m))
    finally:
        timestep.LANCZOS_DOFS = saved
    assert exact <= upper <= exact * (1 + 1e-3)


def test_an_elastic_scene_compiles_no_inelastic_law(tmp_path):
    # "simulate only the effects a scene calls for": the kernel is specialised on its law at compile time
    # (the law inlined into it); the laws of the kernels compiled in a fresh process with an empty numba
    # cache are the laws the scene uses
    import os
    import subprocess
    import sys
    code = ("import gc; from numba.core.dispatcher import Dispatcher; from particle.core.run import simulate; "
            "from particle.core.scene import load_scene; from particle.pm.laws import LAWS; "
            f"simulate(load_scene({str(SCENES / 'steel_beam_elastic.toml')!r}, ['solver.t_end=1e-4']), progress=False); "
            "ks = [d for d in gc.get_objects() if isinstance(d, Dispatcher) and d.py_func.__name__ == 'run' "
            "and d.signatures]; "
            "print(len(ks), sorted({c.cell_contents for d in ks for c in (d.py_func.__closure__ or ()) "
            "if isinstance(c.cell_contents, str) and c.cell_contents in LAWS}))")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env=env).stdout.strip()
    assert out.split(" ", 1)[1] == "['elastic']" and int(out.split(" ", 1)[0]) >= 1, out


def test_benchmark_sweep_timing_runs_in_a_fresh_folder_and_reports_a_failure(tmp_path, monkeypatch):
    # the end-to-end sweep's row and README, on stand-in commands (the real sweep takes an hour)
    import sys
    import tempfile

    from studies.bench.report import _write_table
    from studies.bench.sweep import sweep_report, timed_sweep
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    write = ("import os, pathlib; p = pathlib.Path(os.environ['STUDIES_REPORTS']) / 'a'; p.mkdir(parents=True); "
             "(p / 'headline.json').write_text('{\"status\": \"done\"}'); "
             "assert not any(pathlib.Path(os.environ['STUDIES_RUNS']).parent.glob('runs/*'))")
    row = timed_sweep(cmd=[sys.executable, "-c", write])
    assert row["exit_code"] == 0 and row["studies_done"] == 1 and row["met"] == "yes" and row["wall_min"] > 0
    assert not any(scratch.iterdir())                   # its temporary folder is gone, nothing else touched
    kept = timed_sweep(cmd=[sys.executable, "-c", write], reports=tmp_path / "kept")
    assert kept["studies_done"] == 1 and (tmp_path / "kept" / "a" / "headline.json").is_file()
    assert not any(scratch.iterdir())                   # the runs are temporary even when the reports stay
    failed = timed_sweep(cmd=[sys.executable, "-c", "raise SystemExit(3)"])
    assert failed["exit_code"] == 3 and failed["met"] == "no" and failed["studies_done"] == 0
    sweep_report(failed, tmp_path, _write_table)
    assert "FAILED (exit code 3)" in (tmp_path / "sweep_README.md").read_text()
    assert (tmp_path / "sweep.csv").is_file() and (tmp_path / "sweep.md").is_file()


@pytest.mark.verification
@pytest.mark.parametrize("times, values", [((0.0, 2.5e-3, 5e-3), (0.0, 1.0, 0.0)),     # triangle
                                           ((0.0,), (1.0,)),                            # constant
                                           ((1e-3, 1e-3), (0.0, 1.0)),                  # step at 1 ms
                                           ((2e-4, 1e-3, 1e-3, 3e-3), (0.5, -1.0, 2.0, 0.25))])   # table with a jump
def test_the_load_factors_of_a_compiled_run_equal_the_scalar_history_bit_for_bit(times, values):
    """`History.at` (the factors of every step of a compiled call, in one pass) gives what `History.__call__`
    (the Python step's factor) gives at every step time, at the breakpoints, a double either side of them
    and before t = 0."""
    from particle.core.scene.types import History
    h = History(times, values)
    near = np.array(times)
    t = np.concatenate([np.arange(2000) * 3.0000001e-6, near, np.nextafter(near, -1.0), np.nextafter(near, 1.0),
                        [-1e-4, 1.0]])
    assert np.array_equal(h.at(t), np.array([h(float(x)) for x in t]))


def test_benchmark_stencil_series_of_a_law_with_state_on_a_small_block(tmp_path):
    # the generated half-stencil kernel beside the structured two-pass form and the bond list, one thread,
    # every call from the virgin state; its target in the report (issue 27 item 3: elasto-plastic >= 1.2e8)
    import pandas as pd

    from studies.bench.kernels import stencil_rates
    from studies.bench.report import stencil_report
    rows = stencil_rates(900, 1.0, 5, "elastoplastic")
    assert [r["kernel"] for r in rows] == ["generated", "structured", "bond_list"]
    assert all(r["material"] == "elastoplastic" and r["repeats"] == 5 and r["bond_updates_per_s"] > 0 for r in rows)
    assert rows[0]["bytes_moved_per_bond"] < rows[2]["bytes_moved_per_bond"]
    df = stencil_report(pd.DataFrame(rows), {1: {"cpu_GBps": 10.0, "wall_GBps": 5.0}}, tmp_path, "bench")
    assert df["target"].tolist()[0] == 1.2e8 and df["met"].tolist()[1:] == ["-", "-"]
