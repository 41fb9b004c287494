"""Output files: history.csv, summary.json, frames.pvd + VTU read back as ParaView would (pyvista)."""
import json
import os
import signal
import threading

import numpy as np
import pandas as pd
import pytest
import pyvista as pv

from particle.core.cli import main
from particle.core.output import read_history, read_units
from particle.core.run import simulate
from particle.core.scene import load_scene
from conftest import T1

QUICK = ["bodies.beam.spacing=0.04", "solver.t_end=0.004", "output.frames_every=200", "output.history_every=5"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("t1")
    args = ["run", str(T1), "--out", str(out), "--quiet"]
    for o in QUICK:
        args += ["--set", o]
    assert main(args) == 0
    return out


def test_history_has_t_and_every_probe_with_units(run_dir):
    df = read_history(run_dir / "history.csv")
    scene = load_scene(T1)
    assert list(df.columns) == ["t", *scene.probes]
    assert df["t"].iloc[-1] == pytest.approx(0.004)
    assert np.all(np.isfinite(df.to_numpy()))
    assert df["load_point_v"].min() < 0          # the beam moves down under the pulse


@pytest.mark.parametrize("solver", ["pm", "dem", "fem"])
def test_plain_pandas_reads_numeric_history_and_the_units_sidecar(solver, tmp_path):
    out = tmp_path / solver
    args = ["run", str(T1), "--out", str(out), "--quiet", "--solver", solver]
    for o in [*QUICK, "output.frames_every=0"]:
        args += ["--set", o]
    assert main(args) == 0
    df = pd.read_csv(out / "history.csv")                 # no options: what a newcomer types
    names = ["t", *load_scene(T1).probes]
    assert list(df.columns) == names
    assert all(pd.api.types.is_float_dtype(df[c]) for c in names) and len(df) > 2
    units = json.loads((out / "history.units.json").read_text())
    assert units == read_units(out / "history.csv") and list(units) == names
    assert units["t"] == "s" and units["load_point_v"] == "m"


def test_read_units_and_read_history_take_an_old_history_with_a_units_line(tmp_path):
    old = tmp_path / "history.csv"
    old.write_text("# units: t=s, a=m, b.c-d=N\nt,a,b.c-d\n0,1,2\n0.5,3,4\n")
    assert read_units(old) == {"t": "s", "a": "m", "b.c-d": "N"}
    assert list(read_history(old).columns) == ["t", "a", "b.c-d"] and read_history(old)["a"].tolist() == [1, 3]


def test_summary_is_complete_and_names_the_model_choices(run_dir):
    s = json.loads((run_dir / "summary.json").read_text())
    assert s["status"] == "complete" and s["reason"] is None
    assert s["counts"]["particles"] == 200
    assert s["steps_done"] == s["steps"] + 1          # states t_0 .. t_N, all advanced through
    assert s["choices"]["moment_arm"].startswith("r0/2")
    assert s["probes"]["load_point_v"]["unit"] == "m"
    assert s["energy"]["max_rel_error"] < 0.005


def test_frames_read_back_with_pyvista(run_dir):
    series = pv.get_reader(str(run_dir / "frames.pvd"))
    assert len(series.time_values) >= 2
    series.set_active_time_value(series.time_values[-1])
    mesh = series.read()[0]
    for name in ("displacement", "velocity", "rotation", "stress_xx"):
        assert name in mesh.point_data
    assert "normal_stress" in mesh.cell_data and "shear_stress" in mesh.cell_data
    files = sorted((run_dir / "frames").glob("*.vtu"))
    assert len(files) == len(series.time_values)
    for f in files:
        m = pv.read(f)
        assert m.n_points == 200 and np.all(np.isfinite(m.point_data["displacement"]))
    assert not list(run_dir.rglob("*.tmp*"))     # nothing half-written is left behind


def test_info_prints_sizes_and_estimate(capsys):
    assert main(["info", str(T1)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["particles"] == 800 and info["steps"] > 1000 and info["run_time_estimate_s"] > 0


def test_interrupted_run_flushes_history_and_summary(tmp_path):
    scene = load_scene(T1, ["solver.t_end=10.0"])
    timer = threading.Timer(2.0, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    res = simulate(scene, tmp_path, progress=False)
    timer.cancel()
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == "interrupted" and "interrupted" in s["reason"]
    df = read_history(tmp_path / "history.csv")
    assert 0 < df["t"].iloc[-1] < 10.0 and len(df) == len(res.t)
    # the series lists every frame the run wrote, each complete, and nothing else is left in frames/
    files = sorted(p.name for p in (tmp_path / "frames").iterdir())
    series = pv.get_reader(str(tmp_path / "frames.pvd"))
    assert len(files) == len(series.time_values) > 1 and all(f.startswith("frame_") for f in files)
    series.set_active_time_value(series.time_values[-1])
    assert series.read()[0].n_points == 800


def test_peak_memory_is_the_process_own_not_its_parents():
    # ru_maxrss survives exec, so a case spawned by a large parent (the test run, a study driver) would
    # report the parent's peak; the summary's peak memory must be the spawned process's own
    import subprocess
    import sys
    ballast = np.ones(400 * 2 ** 20 // 8)          # the parent touches 400 MB
    code = "from particle.core.output import peak_memory_mb; print(peak_memory_mb())"
    child = float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)
    assert ballast.sum() > 0 and child < 300.0
