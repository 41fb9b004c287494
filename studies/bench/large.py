"""The large scene's set-up and steps (run in a fresh process), and the full sweep's estimate from the
run times the studies' tables record."""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pandas as pd

from particle.core.output import peak_memory_mb
from particle.core.scene import parse_scene
from particle.pm.model import build_model
from particle.pm.timestep import stable_dt
from .kernels import block
from .paths import ROOT


def million_steps(n_particles: int = 1_000_000, steps: int = 100) -> dict:
    """Set up an elastic block of n particles and run `steps` full time steps in this (fresh) process. The
    set-up is all a run does before its first step: the model (`model_s`) and its stable time step
    (`time_step_s`: Lanczos on the force kernel, `timestep.omega_max`)."""
    from particle.pm.integrate import Stepper
    t0 = time.perf_counter()
    model = build_model(parse_scene(block(n_particles, "elastic")))
    t1 = time.perf_counter()
    dt, _ = stable_dt(model)
    stepper = Stepper(model, dt)
    t2 = time.perf_counter()
    y = model.particles.x[:, 1]
    stepper.V[:, 1] = 1e-2 * (y - y.mean()) / np.ptp(y)        # a stretching block: every spring works
    stepper.steps(steps)
    run = time.perf_counter() - t2
    return {"particles": model.particles.n, "bonds": model.bonds.n, "setup_s": t2 - t0, "model_s": t1 - t0,
            "time_step_s": t2 - t1, "steps": steps, "run_s": run, "peak_rss_mb": peak_memory_mb(),
            "kernel": model.kernel}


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
