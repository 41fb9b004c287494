"""The study cache never keeps, nor serves, an interrupted run."""
from __future__ import annotations

import json

import numpy as np
import pytest

from studies.engine.cases import Case
from studies.engine.executors import Serial
from studies.engine.sweep import run_cases

CASE = Case("t1_short", "steel_beam_elastic.toml", ("solver.t_end=1e-4", "output.frames_every=0"))


class Interrupted:
    """An executor whose runs all end interrupted (as after SIGTERM)."""
    label = "fake"

    def map(self, tasks):
        for i, _ in enumerate(tasks):
            yield i, {"t": np.zeros(1), "columns": {}, "units": {}, "summary": {"status": "interrupted"}}


@pytest.mark.verification
def test_an_interrupted_run_is_not_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("STUDIES_RUNS", str(tmp_path))
    with pytest.raises(SystemExit, match="interrupted, not cached"):
        run_cases("x", [CASE], Interrupted(), progress=False, log=lambda s: None)
    assert not list(tmp_path.rglob("case.json"))


@pytest.mark.verification
def test_an_interrupted_cache_entry_is_run_again(tmp_path, monkeypatch):
    monkeypatch.setenv("STUDIES_RUNS", str(tmp_path))
    first = run_cases("x", [CASE], Serial(), progress=False, log=lambda s: None)["t1_short"]
    summary = tmp_path / "cache" / first.key / "summary.json"
    s = json.loads(summary.read_text())
    summary.write_text(json.dumps({**s, "status": "interrupted"}))
    lines = []
    again = run_cases("x", [CASE], Serial(), progress=False, log=lines.append)["t1_short"]
    assert again.summary["status"] == "complete" and "cached" not in lines[0]


@pytest.mark.verification
def test_a_report_accepts_the_runs_of_a_named_older_code_version_only(tmp_path, monkeypatch):
    import shutil

    from studies.engine.cases import run_versions
    from studies.engine.executors import CacheOnly
    monkeypatch.setenv("STUDIES_RUNS", str(tmp_path))
    first = run_cases("x", [CASE], Serial(), progress=False, log=lambda s: None)["t1_short"]
    digest, version = first.key.rsplit("-", 1)
    shutil.move(tmp_path / "cache" / first.key, tmp_path / "cache" / f"{digest}-0ld0ld0ld0ld")   # as if run earlier
    assert run_cases("x", [CASE], CacheOnly(), progress=False, log=lambda s: None)["t1_short"] is None
    got = run_cases("x", [CASE], CacheOnly(["0ld0ld0ld0ld"]), progress=False, log=lambda s: None)["t1_short"]
    assert got is not None and got.key == f"{digest}-0ld0ld0ld0ld"
    assert run_versions({"a": got}) == ("code version 0ld0ld0ld0ld (hash of the run's solver sources: particle/, and "
                                              "reference_fem/ for the FEM)")


class Isolated(Serial):
    """The serial executor, as if it ran isolated cases `at_once` at a time."""
    def __init__(self, at_once: int):
        self.at_once, self.label = at_once, f"isolated, {at_once} at once"


@pytest.mark.verification
def test_honest_timing_takes_no_run_timed_beside_more_cases_than_it_allows(tmp_path, monkeypatch):
    # the quick sweep times its isolated cases two at a time; the full sweep must not reuse those times
    monkeypatch.setenv("STUDIES_RUNS", str(tmp_path))
    side = run_cases("x", [CASE], Isolated(2), isolated=True, progress=False, log=lambda s: None)["t1_short"]
    meta = json.loads((tmp_path / "cache" / side.key / "case.json").read_text())
    assert meta["side_by_side"] == 2 and side.side_by_side == 2
    lines = []
    again = run_cases("x", [CASE], Isolated(2), isolated=True, progress=False, log=lines.append)["t1_short"]
    assert "cached" in lines[0] and again.side_by_side == 2
    lines = []
    alone = run_cases("x", [CASE], Isolated(1), isolated=True, progress=False, log=lines.append)["t1_short"]
    assert "cached" not in lines[0] and alone.side_by_side == 1


class Recorder:
    """An executor that records the tasks it is given and runs none."""
    label = "recorder"

    def __init__(self):
        self.tasks = []

    def map(self, tasks):
        self.tasks += tasks
        for i, _ in enumerate(tasks):
            yield i, "ready"


@pytest.mark.verification
def test_the_kernel_warm_up_compiles_each_set_of_kernels_once_the_largest_first(tmp_path, monkeypatch):
    # the DEM runs the PM's kernels, so it adds no short run (in the quick sweep: 19 candidate scenes, 5
    # distinct sets of kernels); the set that compiles most goes first
    from studies.engine.warmup import warm_kernels
    monkeypatch.setenv("STUDIES_RUNS", str(tmp_path))
    cases = [Case("a", "steel_beam_elastic.toml", ()), Case("b", "steel_beam_elastic.toml", ('solver.method="dem"',)),
             Case("c", "rc_beam.toml", ())]
    rec = Recorder()
    warm_kernels(cases, rec, log=lambda s: None)
    titles = [[r["title"] for r in t[2][0]] for t in rec.tasks]
    assert titles == [[cases[2].raw()["title"]], [cases[0].raw()["title"]]]


@pytest.mark.verification
def test_the_kernel_warm_up_compiles_a_shared_law_in_one_task_its_lightest_kernels_first(tmp_path, monkeypatch):
    # the tension plate's concrete kernel and the RC beam's multi-group loop (concrete and composite)
    # share the concrete law's bond forces: one worker compiles both, the plate first, so that the loop
    # reuses its forces; compiled in two workers, the concrete law was compiled twice side by side
    from studies.engine.warmup import warm_kernels
    monkeypatch.setenv("STUDIES_RUNS", str(tmp_path))
    cases = [Case("e", "steel_beam_elastic.toml", ()), Case("r", "rc_beam.toml", ()),
             Case("t", "tension_plate.toml", ())]
    rec = Recorder()
    warm_kernels(cases, rec, log=lambda s: None)
    titles = [[r["title"] for r in t[2][0]] for t in rec.tasks]
    assert titles == [[cases[2].raw()["title"], cases[1].raw()["title"]], [cases[0].raw()["title"]]]


@pytest.mark.verification
def test_a_rerun_for_frames_keeps_the_isolated_entry_of_the_same_run(tmp_path, monkeypatch):
    # a study asking for frames reruns a case that an isolated study timed; its untimed run must not
    # replace the timed entry (the isolated study would then find its case missing)
    from dataclasses import replace
    monkeypatch.setenv("STUDIES_RUNS", str(tmp_path))
    case = Case("t1_short", "steel_beam_elastic.toml", ("solver.t_end=1e-4",))
    timed = run_cases("x", [case], Isolated(1), isolated=True, progress=False, log=lambda s: None)["t1_short"]
    lines = []
    run_cases("y", [replace(case, frames=True)], Serial(), progress=False, log=lines.append)
    assert "cached" not in lines[0] and (tmp_path / "y" / "t1_short" / "frames.pvd").is_file()
    again = run_cases("x", [case], Isolated(1), isolated=True, progress=False, log=lines.append)["t1_short"]
    assert "cached" in lines[-1] and again.summary == timed.summary


class Counting(Serial):
    """The serial executor, counting the runs it is given."""
    def __init__(self):
        self.runs = 0

    def map(self, tasks):
        self.runs += len(tasks)
        yield from super().map(tasks)


@pytest.mark.verification
def test_a_run_that_several_studies_need_runs_once_and_each_gets_its_frames(tmp_path, monkeypatch):
    from dataclasses import replace

    from studies.engine.sweep import run_sweep
    monkeypatch.setenv("STUDIES_RUNS", str(tmp_path))
    case = Case("t1_short", "steel_beam_elastic.toml", ("solver.t_end=1e-4",))
    got, ex = {}, Counting()
    run_sweep([("x", [case]), ("y", [replace(case, frames=True)]), ("z", [replace(case, frames=True)])], ex,
              got.__setitem__, progress=False, log=lambda s: None)
    assert ex.runs == 1 and sorted(got) == ["x", "y", "z"]
    assert len({got[s]["t1_short"].key for s in got}) == 1
    for s in ("y", "z"):
        assert (tmp_path / s / "t1_short" / "frames.pvd").is_file()


@pytest.mark.verification
def test_a_sweep_prints_each_run_warning_once_with_its_count(tmp_path, monkeypatch, capfd):
    monkeypatch.setenv("STUDIES_RUNS", str(tmp_path))
    cases = [Case(f"t1_{k}", "steel_beam_elastic.toml", (f"solver.t_end={t}", "output.frames_every=0"))
             for k, t in enumerate((1e-4, 2e-4))]
    lines = []
    got = run_cases("x", cases, Serial(), progress=True, log=lines.append)
    err = capfd.readouterr().err
    warned = [line for line in lines if line.startswith("warning")]
    texts = got["t1_0"].summary["warnings"]
    assert texts and texts == got["t1_1"].summary["warnings"]          # the lattice's nu = 0 and G / 2, each run
    assert warned == [f"warning (2 of 2 runs): {t}" for t in texts]
    assert "warning: " not in err                                         # not once per run


def test_warnings_that_differ_only_in_their_numbers_are_one_line():
    from collections import Counter

    from studies.engine.sweep import _grouped
    warned = Counter({"m: the lattice delivers nu = 0 where the scene sets 0.3 (beta = 1)": 5,
                      "m: the lattice delivers nu = 0.1118 where the scene sets 0.3 (beta = 4)": 2,
                      "m: the lattice delivers G = 3.8e+10 where the scene sets 7.7e+10 (beta = 1)": 5})
    assert _grouped(warned) == [("m: the lattice delivers nu = 0 where the scene sets 0.3 (beta = 1)", 7, 2),
                                ("m: the lattice delivers G = 3.8e+10 where the scene sets 7.7e+10 (beta = 1)", 5, 1)]


@pytest.mark.verification
def test_the_code_version_of_a_run_hashes_its_own_solver_sources_only(tmp_path, monkeypatch):
    from studies.engine import cases
    for pkg in ("particle", "reference_fem"):
        (tmp_path / pkg).mkdir()
        (tmp_path / pkg / "m.py").write_text("x = 1\n")
    monkeypatch.setattr(cases, "ROOT", tmp_path)
    before = {m: cases.code_version(m) for m in ("pm", "dem", "fem")}
    assert before["pm"] == before["dem"] != before["fem"]
    (tmp_path / "reference_fem" / "m.py").write_text("x = 2\n")
    fem_changed = {m: cases.code_version(m) for m in ("pm", "dem", "fem")}
    assert fem_changed["pm"] == before["pm"] and fem_changed["fem"] != before["fem"]
    (tmp_path / "particle" / "m.py").write_text("x = 2\n")
    assert cases.code_version("pm") != before["pm"] and cases.code_version("fem") != fem_changed["fem"]


class Refusing:
    """An executor that records the scenes it is given, in order, and runs none (each case skipped)."""
    label = "refusing"

    def __init__(self):
        self.raws = []

    def map(self, tasks):
        from studies.engine.cases import Skipped
        self.raws += [t[2][0] for t in tasks]
        for i, _ in enumerate(tasks):
            yield i, Skipped("not run")


@pytest.mark.verification
def test_a_sweep_hands_its_longest_runs_out_first(tmp_path, monkeypatch):
    # longest processing time first (sweep.work): a fine FEM, then a wide-stencil PM, then the coarse runs,
    # whatever the studies' order, so that no long run starts last and leaves a core idle at the end
    from studies.engine.sweep import run_sweep
    monkeypatch.setenv("STUDIES_RUNS", str(tmp_path))
    base = ("solver.t_end=1e-4",)
    cases = {"coarse": Case("coarse", "steel_beam_elastic.toml", base, optional=True),
             "beta4": Case("beta4", "steel_beam_elastic.toml", (*base, "solver.beta=4.0"), optional=True),
             "fem": Case("fem", "steel_beam_elastic.toml", (*base, 'solver.method="fem"', "solver.fem_refine=2"),
                         optional=True),
             "dem": Case("dem", "steel_beam_elastic.toml", (*base, 'solver.method="dem"'), optional=True)}
    rec = Refusing()
    run_sweep([("a", [cases["coarse"], cases["beta4"]]), ("b", [cases["dem"], cases["fem"]])], rec,
              lambda name, results: None, progress=False, log=lambda s: None)
    methods = [(r["solver"].get("method", "pm"), r["solver"].get("beta", 1.0)) for r in rec.raws]
    assert methods == [("fem", 1.0), ("pm", 4.0), ("pm", 1.0), ("dem", 1.0)]
