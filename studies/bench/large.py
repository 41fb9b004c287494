"""The large scene's set-up and steps (run in a fresh process), and the full sweep's estimate from the
run times the studies' tables record."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from particle.core.output import peak_memory_mb
from particle.core.scene import parse_scene
from particle.pm.model import build_model
from particle.pm.timestep import stable_dt
from .clock import clocks, since
from .kernels import block
from .paths import ROOT


def million_steps(n_particles: int = 1_000_000, steps: int = 100) -> dict:
    """Set up an elastic block of n particles and run `steps` full time steps in this (fresh) process. The
    set-up is all a run does before its first step: the model (`model_s`) and its stable time step
    (`time_step_s`: `timestep.omega_max`, the closed form on this regular block). Every figure in CPU
    time (process time) and, as `..._wall_s`, in wall time."""
    from particle.pm.integrate import Stepper
    start = clocks()
    model = build_model(parse_scene(block(n_particles, "elastic")))
    model_wall, model_cpu = since(start)
    mid = clocks()
    dt, _ = stable_dt(model)
    stepper = Stepper(model, dt)
    step_wall, step_cpu = since(mid)
    y = model.particles.x[:, 1]
    stepper.V[:, 1] = 1e-2 * (y - y.mean()) / np.ptp(y)        # a stretching block: every spring works
    go = clocks()
    stepper.steps(steps)
    run_wall, run_cpu = since(go)
    return {"particles": model.particles.n, "bonds": model.bonds.n, "setup_s": model_cpu + step_cpu,
            "model_s": model_cpu, "time_step_s": step_cpu, "run_s": run_cpu,
            "setup_wall_s": model_wall + step_wall, "model_wall_s": model_wall, "time_step_wall_s": step_wall,
            "run_wall_s": run_wall, "steps": steps, "peak_rss_mb": peak_memory_mb(), "kernel": model.kernel,
            "time_step_path": model.choices.get("stable_time_step", "")}


def recorded_sweep(reports: Path = ROOT / "reports") -> dict:
    """The run times the studies' own tables record (`wall time [s]` columns under `reports/`, the
    benchmark's excepted): an estimate of the full `python -m studies run all` sweep, not a timing of
    it. Each table's runs were timed by the study's last run, on the code of that day; a run that two
    studies share is counted in each (the sweep runs it once), the reference meshes without a row are
    not counted. `two_jobs_min` = sum / 2 (2 cores, perfect balance)."""
    tables, runs, total = [], 0, 0.0
    for f in sorted(reports.glob("*/*.csv")):
        if f.parent.name == "performance":
            continue
        d = pd.read_csv(f)
        if "wall time [s]" in d:
            w = d["wall time [s]"]
            tables.append(f"{f.parent.name}/{f.name}")
            runs += int(w.notna().sum())
            total += float(w.sum())
    return {"tables": tables, "runs": runs, "sum_s": total, "two_jobs_min": total / 2 / 60}
