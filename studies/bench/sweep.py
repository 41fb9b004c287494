"""The full sweep timed end to end (issue 27 item 7): `python -m studies run all --jobs 2` in one child
process from an empty run cache, i.e. a temporary STUDIES_RUNS and STUDIES_REPORTS that this benchmark
creates and removes afterwards (every file in them was written by that child); numba's cache of compiled
kernels is left as it is. Wall time, CPU time (the child's and its waited-for workers' user + system
time) and the load average before and after; the studies' progress goes to stderr as it runs.

`python -m studies.bench --sweep [--quick] [--jobs N]` writes OUT/sweep.csv/.md and OUT/sweep_README.md.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

from particle.core.output import atomic_write_text
from .clock import children_cpu, load_average, machine_state
from .paths import ROOT

TARGET_MIN = 30.0            # issue 27 item 7: the full sweep on 2 cores from an empty run cache


def sweep_command(jobs: int, quick: bool) -> list[str]:
    return [sys.executable, "-m", "studies", "run", "all", "--jobs", str(jobs), *(["--quick"] if quick else [])]


def timed_sweep(jobs: int = 2, quick: bool = False, cmd: list[str] | None = None) -> dict:
    """One end-to-end run of `cmd` (default `sweep_command`) in a fresh temporary runs and reports folder;
    the row of sweep.csv. `studies_done` counts the reports whose headline.json says "done"."""
    cmd = cmd or sweep_command(jobs, quick)
    tmp = Path(tempfile.mkdtemp(prefix="particle-vv-sweep-"))
    try:
        env = {**os.environ, "STUDIES_RUNS": str(tmp / "runs"), "STUDIES_REPORTS": str(tmp / "reports")}
        before = load_average()
        c0, t0 = children_cpu(), time.perf_counter()
        code = subprocess.run(cmd, cwd=ROOT, env=env).returncode
        wall, cpu = time.perf_counter() - t0, children_cpu() - c0
        after = load_average()
        done = sum('"done"' in f.read_text() for f in (tmp / "reports").glob("*/headline.json"))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return {"command": " ".join(["python", *cmd[1:]]), "jobs": jobs,
            "quick": quick, "exit_code": code, "studies_done": done, "wall_min": wall / 60, "cpu_min": cpu / 60,
            "load_before": " ".join(before), "load_after": " ".join(after), "target_min": TARGET_MIN,
            "met": "not judged (quick)" if quick else ("yes" if code == 0 and wall / 60 <= TARGET_MIN else "no")}


def sweep_report(row: dict, out: Path, write_table) -> None:
    """OUT/sweep.csv/.md (`write_table`, the benchmark's table writer) and OUT/sweep_README.md, its finding
    first, every number from the row."""
    write_table(pd.DataFrame([row]), out / "sweep")
    what = "the quick sweep (not the target's full sweep)" if row["quick"] else "the full sweep"
    ok = ("every study finished" if row["exit_code"] == 0 else
          f"it FAILED (exit code {row['exit_code']}): the time is not a sweep's")
    state = machine_state([row["load_before"].split(), row["load_after"].split()])
    text = ["# The full sweep, timed end to end", "",
            f"`{row['command']}` from an empty run cache took {row['wall_min']:.1f} min wall and "
            f"{row['cpu_min']:.1f} min CPU for {what} on {row['jobs']} jobs ({row['studies_done']} reports done; "
            f"{ok}); target (the full sweep) <= {row['target_min']:g} min: "
            f"{ {'yes': 'met', 'no': 'not met'}.get(row['met'], row['met'])}. "
            f"The machine was {state}; load averages {row['load_before']} before, {row['load_after']} after.", "",
            "Table `sweep.csv`; regenerate: `python -m studies.bench --sweep` (`--quick`, `--jobs N`)."]
    atomic_write_text(out / "sweep_README.md", "\n".join(text) + "\n")
