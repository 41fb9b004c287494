"""Issue 28: the tracebacks, unclear errors and accepted bad inputs of the second red team, each now one
line naming the cause (exit 2), and the small command-line conventions (flags named as flags, --version,
one name for the run-time estimate)."""
from __future__ import annotations

import io
import json
import subprocess
import sys

import numpy as np
import pytest

from particle.core.cli import main
from particle.core.resources import PATCH, patch_scene
from particle.core.scene import load_scene
from conftest import ROOT, T1

QUICK = ["--set", "solver.t_end=1e-4", "--set", "output.frames_every=0", "--quiet"]
ALL_PINNED = 'supports.all={kind="pinned", select={box=[-1, -1, 3, 3]}}'


def one_line(capsys, *words: str) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err and err.startswith("error:"), err
    for w in words:
        assert w in err, err
    return err


@pytest.mark.parametrize("command", ["info", "run"])
def test_a_scene_with_nothing_to_strain_is_refused_not_an_arpack_traceback(tmp_path, capsys, command):
    """Every particle pinned, no shear stiffness: only the rotations are free and nothing resists them."""
    extra = ["--out", str(tmp_path / "run"), *QUICK] if command == "run" else []
    assert main([command, str(T1), "--set", ALL_PINNED, "--set", "solver.shear_factor=0", *extra]) == 2
    one_line(capsys, "no stable time step")
    assert command == "info" or list((tmp_path / "run").iterdir()) == []     # nothing written


def checkpointed(tmp_path) -> tuple[list, dict]:
    sets = [*QUICK, "--set", "output.checkpoint_every=10"]
    assert main(["run", str(T1), "--out", str(tmp_path), *sets]) == 0
    with np.load(tmp_path / "checkpoint.npz") as z:
        arrays = {k: z[k] for k in z.files}
    return sets, arrays


def rewrite(tmp_path, arrays: dict, meta) -> None:
    np.savez(tmp_path / "checkpoint.npz", **{**arrays, "meta": np.frombuffer(json.dumps(meta).encode(), np.uint8)})


@pytest.mark.parametrize("craft", ["list", "n=1e9", "n=-5", "n=2.5"])
def test_a_crafted_checkpoint_is_refused_by_name(tmp_path, capsys, craft):
    sets, arrays = checkpointed(tmp_path)
    meta = json.loads(bytes(arrays["meta"]).decode())
    if craft == "list":
        meta = [meta]
    else:
        meta["state"]["n"] = {"n=1e9": 10 ** 9, "n=-5": -5, "n=2.5": 2.5}[craft]
    rewrite(tmp_path, arrays, meta)
    capsys.readouterr()
    assert main(["run", str(T1), "--resume", str(tmp_path), *sets]) == 2
    one_line(capsys, "flag --resume")


def test_a_huge_output_interval_records_the_first_and_last_steps(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", str(T1), "--out", str(out), *QUICK, "--set", "output.history_every=100000000000000000000",
                 "--set", "output.checkpoint_every=100000000000000000000"]) == 0
    history = (out / "history.csv").read_text().splitlines()
    assert len(history) == 1 + 2                                # header, step 0 and the last step


@pytest.mark.parametrize("digits", [330, 5000])
def test_an_integer_of_hundreds_of_digits_is_one_line(capsys, digits):
    assert main(["info", str(T1), "--set", "solver.t_end=1" + "0" * digits]) == 2
    one_line(capsys, "solver.t_end" if digits < 4300 else "4300 digits")


def test_a_scene_nested_600_deep_is_one_line(tmp_path, capsys):
    deep = "[" * 600 + "]" * 600
    path = tmp_path / "deep.toml"
    path.write_text(f"a = {deep}\n")
    assert main(["info", str(path)]) == 2
    one_line(capsys, "too deeply")
    assert main(["info", str(T1), "--set", f"x={deep}"]) == 2
    one_line(capsys, "too deeply", "flag --set")


def test_a_probe_name_with_a_newline_is_one_line(capsys):
    assert main(["info", str(T1), "--set", 'probes."a\\nb"={kind="energy", component="kinetic"}']) == 2
    one_line(capsys, "probe name")


def test_a_byte_order_mark_is_named(tmp_path, capsys):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + T1.read_bytes())
    assert main(["info", str(path)]) == 2
    one_line(capsys, "byte-order mark")


def test_a_set_value_with_a_line_break_is_refused(capsys):
    assert main(["info", str(T1), "--set", "solver.t_end=1e-4\nsolver.beta=4"]) == 2
    one_line(capsys, "flag --set", "line break")


def test_an_absurd_mass_scaling_gets_the_plausibility_warning(capsys):
    assert main(["info", str(T1), "--set", "solver.mass_scaling=1e30"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert any("solver.mass_scaling" in w for w in out["warnings"])


def test_flags_are_named_as_flags(tmp_path, capsys):
    (tmp_path / "f").write_text("")
    assert main(["run", str(T1), "--out", str(tmp_path / "f"), *QUICK]) == 2
    one_line(capsys, "flag --out")


def test_info_names_the_run_time_estimate_once(capsys):
    assert main(["info", str(T1), "--set", "bodies.beam.spacing=0.04"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert "run_time_estimate_s" in out and "estimated_run_time_s" not in out


@pytest.mark.slow
@pytest.mark.parametrize("argv", [["-m", "particle.core.cli", "--version"], ["-m", "studies", "--version"]])
def test_version(argv):
    res = subprocess.run([sys.executable, *argv], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and res.stdout.split()[-1][0].isdigit(), res


def test_the_time_step_patch_is_cut_in_thickness_too():
    """The 3D FEM meshes the thickness: a 2 m thick beam at 10 mm spacing gave a 16 x 16 x 200 patch (18.9 GB)."""
    scene = load_scene(T1, ['solver.method="fem"', 'solver.fem_element="hex2"', "bodies.beam.thickness=2",
                            "bodies.beam.spacing=0.01"])
    b = patch_scene(scene).bodies["beam"]
    assert b.thickness <= PATCH * b.spacing + 1e-12


@pytest.mark.verification
@pytest.mark.parametrize("method", ["pm", "fem"])
def test_one_solver_dt_rule(method):
    """A given dt: ceil(t_end/dt) steps of t_end/steps, at most dt, ending at t_end, for every solver
    (the FEM kept dt and recorded past t_end; the PM shortened it)."""
    from particle.core.run import simulate
    t_end, dt = 1e-4, 3e-7
    res = simulate(load_scene(T1, [f'solver.method="{method}"', f"solver.t_end={t_end}", f"solver.dt={dt}",
                                   "output.frames_every=0"]), progress=False)
    s = res.summary
    assert s["steps"] == 334 and s["dt"] == pytest.approx(t_end / 334, rel=1e-12)
    assert res.t[-1] == pytest.approx(t_end, rel=1e-12)


# --- python -m studies -------------------------------------------------------------------------------

def studies_main(*argv: str) -> int:
    from studies.__main__ import main as studies
    return studies(list(argv))


@pytest.mark.parametrize("flag", ["--runs", "--reports"])
def test_studies_folders_that_are_files_are_one_line(tmp_path, capsys, flag):
    (tmp_path / "f").write_text("")
    for where in (tmp_path / "f", tmp_path / "f" / "under"):
        assert studies_main("run", "boundary", "--quick", flag, str(where)) == 2
        one_line(capsys, flag)


@pytest.mark.parametrize("jobs", ["0", "-3"])
def test_studies_jobs_below_one_refused(capsys, jobs):
    assert studies_main("run", "boundary", "--jobs", jobs) == 2
    one_line(capsys, "--jobs")


def test_an_unreachable_scheduler_is_one_line(tmp_path, capsys, monkeypatch):
    pytest.importorskip("distributed")
    import studies.engine.executors as ex
    monkeypatch.setattr(ex, "CONNECT_S", 1)
    assert studies_main("run", "boundary", "--quick", "--runs", str(tmp_path / "r"), "--reports", str(tmp_path / "p"),
                        "--scheduler", "tcp://127.0.0.1:1") == 2
    one_line(capsys, "--scheduler tcp://127.0.0.1:1")


def test_studies_report_with_missing_cases_exits_non_zero(tmp_path, capsys):
    assert studies_main("report", "boundary", "--runs", str(tmp_path / "r"), "--reports", str(tmp_path / "p")) == 1
    assert "report not written" in capsys.readouterr().err


@pytest.mark.slow
def test_studies_list_into_a_closed_pipe_ends_quietly():
    res = subprocess.run(f"{sys.executable} -m studies list | head -1", shell=True, cwd=ROOT, capture_output=True,
                         text=True, timeout=120)
    assert res.stderr == "" and len(res.stdout.splitlines()) == 1, res


# --- the study cache: a damaged entry is run again ---------------------------------------------------

@pytest.mark.parametrize("damage", ["case_not_json", "case_a_list", "history_empty", "history_truncated"])
def test_a_damaged_cache_entry_is_run_again(tmp_path, monkeypatch, capsys, damage):
    from studies.engine.cases import Case
    from studies.engine.executors import Serial
    from studies.engine.sweep import run_cases
    monkeypatch.setenv("STUDIES_RUNS", str(tmp_path))
    case = Case("t1_short", "steel_beam_elastic.toml", ("solver.t_end=1e-4", "output.frames_every=0"))
    first = run_cases("x", [case], Serial(), progress=False, log=lambda s: None)["t1_short"]
    entry = tmp_path / "cache" / first.key
    history = (entry / "history.csv").read_bytes()
    if damage == "case_not_json":
        (entry / "case.json").write_text("{not json")
    elif damage == "case_a_list":
        (entry / "case.json").write_text("[]")
    elif damage == "history_empty":
        (entry / "history.csv").write_bytes(b"")
    else:
        (entry / "history.csv").write_bytes(history[: len(history) * 2 // 3])
    lines = []
    again = run_cases("x", [case], Serial(), progress=False, log=lines.append)["t1_short"]
    assert "cached" not in lines[0] and "damaged" in capsys.readouterr().err
    assert again.summary["status"] == "complete" and len(again.history) == len(first.history)
    assert (entry / "history.csv").read_bytes() == history
    import pandas as pd
    assert pd.read_csv(io.BytesIO(history), comment="#").shape == again.history.shape


def test_a_run_shorter_than_one_stable_step_takes_one_step_on_the_fem(tmp_path, capsys):
    """Found by the long fuzz: mass_scaling = 1e30 makes 2/omega_max exceed t_end; the FEM's step count was
    0 (ZeroDivisionError), the PM's rule gives one step of t_end."""
    out = tmp_path / "run"
    assert main(["run", str(T1), "--solver", "fem", "--out", str(out), "--quiet", "--set", "solver.mass_scaling=1e30",
                 "--set", "solver.t_end=4e-6", "--set", "output.frames_every=0"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "complete" and s["steps"] == 1 and s["dt"] == pytest.approx(4e-6)
