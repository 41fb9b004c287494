"""Command-line and run-folder fuzz (hypothesis, issue 28): the schema fuzz's scenes (`test_schema_fuzz`:
valid scenes of every solver and their mutations) run through `particle run` with generated command
lines (--set overrides valid and invalid, --solver, --threads) into generated folders (new, an earlier
run's, someone else's data, a `.lock` or `frames` link). For each: exit 0, 1 (aborted, with a reason)
or 2 (one line); no traceback; the summary `complete`, `aborted` or `failed` with a reason, or absent;
no file outside the run's own touched; a refused rerun leaves the earlier run's files as they were.

Profiles: CI (in the suite) 40 examples; `PARTICLE_FUZZ=long` 10 000 (or `PARTICLE_FUZZ_EXAMPLES=N`).
Every example is classed; the test fails listing the failure classes and a first example of each."""
from __future__ import annotations

import json
import os
import tempfile
from collections import Counter
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_bad_input import write_toml
from test_schema_fuzz import _simplest, mutations, scenes

from particle.core.cli import main

LONG = os.environ.get("PARTICLE_FUZZ") == "long"
EXAMPLES = int(os.environ.get("PARTICLE_FUZZ_EXAMPLES", 10_000 if LONG else 40))
OWN = {"summary.json", "history.csv", "history.units.json", "frames.pvd", "checkpoint.npz", ".particle-run.json", ".lock"}

SETS = (                            # --set overrides: valid, invalid, and the red team's
    "solver.t_end=4e-6", "solver.t_end=1" + "0" * 330, "solver.dt=1.0", "solver.dt=1e-7", "solver.safety=0.5",
    "output.history_every=100000000000000000000", "output.frames_every=1", "output.checkpoint_every=2",
    "solver.mass_scaling=1e30", "solver.mass_scaling=2", "solver.shear_factor=0", 'solver.kinematics="corotational"',
    "x=" + "[" * 600 + "]" * 600, "solver.t_end=4e-6\nsolver.beta=4", "bodies.b.spacing=0.0", "bodies.b.spacing=-1",
    'probes.o={kind="opening", between=[[0.001, 0.001], [0.002, 0.001]], component="x"}',
    'probes.r={kind="reaction", support="s", component="y"}',
    'supports.mv={kind="roller", fix="y", select={edge="left"}, velocity=[0.0, -0.1]}',
    'supports.all={kind="pinned", select={box=[-1, -1, 3, 3]}}',
    'notches.n={from=[0.0, 0.0], to=[0.0, 0.01]}', 'solver.method="fem"', 'solver.fem_element="quad1"',
    "probes.bad=1", "loads.p.force=nan", "solver.beta=1e300", "=1", "solver.t_end",
)
FOLDERS = ("new", "rerun", "foreign", "lock_link", "frames_link")


def snapshot(root: Path, skip: Path | None = None) -> dict:
    """Every file under `root` (links as their target text), except the run folder's own files."""
    out = {}
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root)
        if skip is not None and p.parent == skip and p.name in OWN:
            continue
        if skip is not None and p.parent == skip / "frames" and p.name.startswith("frame_") and p.suffix == ".vtu":
            continue
        if p.is_symlink():
            out[str(rel)] = "-> " + os.readlink(p)
        elif p.is_file():
            out[str(rel)] = p.read_bytes()
    return out


def prepare(root: Path, folder: str, capsys) -> Path:
    """The run folder in the state `folder`, beside a neighbour's files."""
    (root / "neighbour").mkdir()
    (root / "neighbour" / "data.csv").write_text("someone's\n")
    out = root / "out"
    if folder == "rerun":
        assert main(["run", str(write_toml(root / "base.toml", _simplest("pm"))), "--out", str(out), "--quiet",
                     "--set", "output.frames_every=2"]) == 0
    elif folder == "foreign":
        (out / "frames").mkdir(parents=True)
        for name in ("history.csv", "frames/notes.txt", "notes.txt"):
            (out / name).write_text("mine\n")
    elif folder == "lock_link":
        out.mkdir()
        os.symlink(root / "neighbour" / "data.csv", out / ".lock")
    elif folder == "frames_link":
        out.mkdir()
        os.symlink(root / "neighbour", out / "frames")
    capsys.readouterr()
    return out


def classify(rc: int, err: list[str], out: Path, folder: str, before_out: dict, after_out: dict,
             before_outside: dict, after_outside: dict) -> str:
    """'ok' or the class of failure of one run."""
    if any("Traceback" in line for line in err):
        return "traceback"
    if rc not in (0, 1, 2):
        return f"exit {rc}"
    if before_outside != after_outside:
        return "touched a file outside the run's own"
    summary = json.loads((out / "summary.json").read_text()) if (out / "summary.json").is_file() else None
    if rc == 2:
        if len(err) != 1 or not err[0].startswith("error:"):
            return "refusal not one line"
        if before_out != after_out:
            return "a refused run changed the folder"
        return "ok"
    if folder in ("foreign", "lock_link", "frames_link"):
        return "ran in a folder it must refuse"
    if summary is None:
        return "no summary after a run"
    status = summary.get("status")
    if rc == 0 and status != "complete":
        return f"exit 0 with summary {status}"
    if rc == 1 and (status not in ("aborted", "interrupted") or not summary.get("reason")):
        return f"exit 1 with summary {status} and no reason"
    if not (out / ".particle-run.json").is_file():
        return "a run folder without its marker"
    marker = json.loads((out / ".particle-run.json").read_text())
    if marker.get("scene_digest") != summary.get("scene_digest"):
        return "summary and marker of different scenes"
    if (out / "frames.pvd").is_file():
        listed = (out / "frames.pvd").read_text().count("<DataSet")
        if listed != len(list((out / "frames").glob("frame_*.vtu"))):
            return "frames.pvd and frames/ disagree (an earlier run's frames left)"
    return "ok"


@st.composite
def commands(draw) -> tuple[dict, list[str], str]:
    method = draw(st.sampled_from(("pm", "dem", "fem")))
    raw = draw(scenes(method))
    if draw(st.booleans()):
        raw, _ = draw(mutations(raw))
    argv = [x for s in draw(st.lists(st.sampled_from(SETS), max_size=3)) for x in ("--set", s)]
    if draw(st.booleans()):
        argv += ["--solver", draw(st.sampled_from(("pm", "dem", "fem")))]
    if draw(st.booleans()):
        argv += ["--threads", draw(st.sampled_from(("1", "2", "0")))]
    return raw, argv, draw(st.sampled_from(FOLDERS))


PROFILE = settings(max_examples=EXAMPLES, deadline=None, derandomize=not LONG, database=None,
                   suppress_health_check=list(HealthCheck))


@pytest.mark.slow
def test_generated_command_lines_keep_the_run_folder_rules(capsys):
    outcomes: Counter = Counter()
    exits: Counter = Counter()
    first: dict[str, tuple] = {}

    @PROFILE
    @given(case=commands())
    def one(case):
        raw, argv, folder = case
        with tempfile.TemporaryDirectory() as tmp:
            root = Path(tmp)
            out = prepare(root, folder, capsys)
            scene = write_toml(root / "scene.toml", raw)
            before_out, before_outside = snapshot(out) if out.exists() else {}, snapshot(root, out)
            try:
                rc, raised = main(["run", str(scene), "--out", str(out), "--quiet", *argv]), None
            except Exception as exc:            # escaped the command line: a traceback for the user
                rc, raised = None, f"traceback ({type(exc).__name__})"
            err = [line for line in capsys.readouterr().err.splitlines() if not line.startswith(("warning:", "note:"))]
            after_out = snapshot(out) if out.exists() else {}
            what = raised or classify(rc, err, out, folder, before_out, after_out, before_outside, snapshot(root, out))
        outcomes[what] += 1
        exits[f"exit {rc}, folder {folder}"] += 1
        first.setdefault(what, (folder, argv, err[-1:] if err else [], raw))

    one()
    log = os.environ.get("PARTICLE_FUZZ_LOG")
    if log:
        Path(log).write_text(json.dumps({"counts": outcomes, "exits": dict(sorted(exits.items())), "first": first}, indent=1, default=str) + "\n")
    assert set(outcomes) == {"ok"}, {k: (v, first[k]) for k, v in outcomes.items() if k != "ok"}
    assert sum(outcomes.values()) >= min(EXAMPLES, 20)
