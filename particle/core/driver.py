"""The one time loop of every solver: stepping, records, frames, progress, interrupt, abort, checkpoint
and resume, the `running` / `interrupted` / `aborted` / `complete` summaries.

A solver supplies a stepper (the `Stepper` protocol below): its state advances from t_n to t_(n+1)
in `step(record)` (returning the state at t_n when `record`, for the probes and frames) or in
`steps(n)` (no records: the particle method runs them as one compiled call), raising `Unstable` when
its energy check fails; `checkpoint()` / `restore()` give and take back every array and number the
next step depends on, so a resumed run continues bit for bit. The driver records the state of every
`output.history_every`-th step and of the last one (t_n = n dt, n = 0 .. N), writes frames every
`output.frames_every` steps (or, with `output.history_dt` / `output.frames_dt` [s], at the first step
at or after every multiple of that interval, so that solvers of different dt write at the same times
to within their dt) and a checkpoint every `output.checkpoint_every` steps, and turns a signal into
`interrupted`, an `Unstable` into `aborted`.
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Protocol

import numpy as np

from . import checkpoint as ck
from .energy import energy_error, inertia_ratio
from .outdir import begin, retire
from .output import FrameWriter, peak_memory_mb, probe_peaks, write_history, write_summary
from .timing import RunClock
from .scene import Scene
from .signals import interruptible

BLOCK = 500        # longest run of steps between checks for a signal or a progress line


@dataclass(frozen=True)
class Every:
    """Which steps a record or frame falls on: every `steps`-th, or with `seconds` > 0 the first step n
    with n dt >= k seconds, k = 0, 1, ..."""
    steps: int = 1
    seconds: float = 0.0
    dt: float = 1.0

    def hits(self, n: np.ndarray) -> np.ndarray:
        """Whether each step of `n` (an int array) is one of them."""
        n = np.asarray(n, np.int64)
        if self.seconds <= 0:
            return n % self.steps == 0
        r = self.seconds / self.dt                             # the interval in steps (not an integer)
        k = np.floor(n / r + 1e-9)
        return n == np.ceil(k * r - 1e-9 * np.maximum(k * r, 1.0))

    def hit(self, n: int) -> bool:
        return bool(self.hits(np.array([n]))[0])

    def after(self, n: int) -> int:
        """The first such step after n."""
        if self.seconds <= 0:
            return (n // self.steps + 1) * self.steps
        r = self.seconds / self.dt
        k = math.floor(n / r + 1e-9) + 1
        return max(n + 1, math.ceil(k * r - 1e-9 * max(k * r, 1.0)))


@dataclass(frozen=True)
class Either:
    """The steps of either of two schedules (records and frames)."""
    a: Every
    b: Every

    def hit(self, n: int) -> bool:
        return self.a.hit(n) or self.b.hit(n)

    def after(self, n: int) -> int:
        return min(self.a.after(n), self.b.after(n))


class Unstable(RuntimeError):
    """The run went unstable; the message names step, time and what failed."""


class Stepper(Protocol):
    """What a solver gives the driver. `n` is the step whose state is next (t_n = n dt); `step`
    advances it by one (returning the state at t_n if `record`), `steps(k)` by k."""
    n: int
    dt: float

    def step(self, record: bool) -> Any: ...

    def steps(self, n: int) -> None: ...

    def checkpoint(self) -> tuple[dict[str, np.ndarray], dict]: ...

    def restore(self, arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> None: ...


@dataclass
class Result:
    """What a run returns: the recorded times [s], one column per scene probe (SI), their units, the
    summary (as written to summary.json) and the solver's model (None for the FEM)."""
    t: np.ndarray
    columns: dict[str, np.ndarray]
    units: dict[str, str]
    summary: dict
    model: Any = None
    clock: RunClock | None = None          # the run's phases (`timing`): `finish` writes them into the summary


@dataclass
class Outcome:
    """The driver's account of a time loop: status, reason, the records (times, sample rows) and times."""
    status: str
    reason: str | None
    t: np.ndarray
    samples: np.ndarray
    steps_done: int
    wall_time_s: float
    output_time_s: dict = field(default_factory=dict)


def run_steps(stepper: Stepper, n_steps: int, every: int | Every | Either, on_state: Callable[[Any], None],
              stop: Callable[[], bool] = lambda: False, progress_every: float = 5.0, label: str = "",
              checkpoint: Callable[[Stepper], None] | None = None, checkpoint_every: int = 0,
              recorded: Callable[[int], bool] | None = None) -> str:
    """Step through t_n, n = stepper.n .. n_steps; pass the state of every `every`-th step (and the
    last) to `on_state`, unless recorded(n) has advanced the stepper from that step, its records made
    in one compiled call; call `checkpoint` every `checkpoint_every` steps; a progress line every
    `progress_every` s (0: none); `every` may be a schedule (`Every`, `Either`). Return 'complete' or
    'interrupted'."""
    every = Every(every) if isinstance(every, int) else every
    t0 = last = time.perf_counter()
    start = stepper.n
    while stepper.n <= n_steps:
        if stop():
            return "interrupted"
        n = stepper.n
        if every.hit(n) or n == n_steps:
            if recorded is None or not recorded(n):
                on_state(stepper.step(True))
        else:                           # up to the next record, checkpoint or block end: no callbacks between
            nxt = min(every.after(n), n_steps, n + BLOCK,
                      (n // checkpoint_every + 1) * checkpoint_every if checkpoint is not None else n_steps)
            stepper.steps(nxt - n)
        if checkpoint is not None and stepper.n % checkpoint_every == 0 and stepper.n <= n_steps:
            checkpoint(stepper)
        now = time.perf_counter()
        if progress_every and now - last >= progress_every:
            done = (stepper.n - start) / max(n_steps + 1 - start, 1)
            eta = (now - t0) * (1 - done) / max(done, 1e-12)
            print(f"{label}step {stepper.n}/{n_steps} t = {stepper.n * stepper.dt:.5g} s "
                  f"({100 * done:.0f} %, {now - t0:.1f} s elapsed, ~{eta:.0f} s left)", file=sys.stderr, flush=True)
            last = now
    return "complete"


def drive(stepper: Stepper, n_steps: int, scene: Scene, out: Path | None, sample: Callable[[Any], np.ndarray],
          n_samples: int, frame: Callable[[Any], tuple] | None = None, resume: bool = False,
          progress: bool = True, solver: str | None = None) -> Outcome:
    """Run `stepper` to step `n_steps` under the scene's output settings.

    sample(state) -> the row of numbers a record keeps; frame(state) -> the arguments after t of
    `FrameWriter.write`. With `out`: frames, checkpoints (`output.checkpoint_every`, the stepper's
    arrays plus the records so far) and a `running` summary before the first step; `resume` first
    restores the last checkpoint of `out`. `solver`: the name in summaries and progress lines
    (default `solver.method`)."""
    solver = solver or scene.solver.method
    o = scene.output
    cap = n_steps + 1                   # an interval past the last step means step 0 and the last only
    hist = Every(min(o.history_every, cap), o.history_dt, stepper.dt)
    frm = Every(min(o.frames_every, cap), o.frames_dt, stepper.dt)
    frames = FrameWriter(out) if out is not None and frame is not None and (o.frames_every or o.frames_dt) else None
    if frames is None:
        every = hist
    elif o.history_dt or o.frames_dt:
        every = Either(hist, frm)
    else:
        every = Every(math.gcd(hist.steps, frm.steps))
    t_rec: list[float] = []
    rows: list[np.ndarray] = []
    output_time = {"sampling": 0.0, "writing": 0.0}

    def on_state(state: Any) -> None:
        t0 = time.perf_counter()
        n = stepper.n - 1                                      # the step whose state this is
        last = n == n_steps
        t = n * stepper.dt
        if hist.hit(n) or last:
            t_rec.append(t)
            rows.append(sample(state))
        t1 = time.perf_counter()
        if frames is not None and (frm.hit(n) or last):
            frames.write(t, *frame(state))
        output_time["sampling"] += t1 - t0
        output_time["writing"] += time.perf_counter() - t1

    def samples() -> np.ndarray:
        return np.array(rows, float).reshape(len(rows), n_samples)

    def recorded(n: int) -> bool:
        """From record step n (not a frame) to the next frame, checkpoint or block end in one call of
        the stepper's `recorded`, if it has one, the records of history steps made inside it."""
        if frames is not None and (frm.hit(n) or n == n_steps):
            return False
        end = min(n + BLOCK, n_steps + 1)
        if frames is not None:
            end = min(end, frm.after(n), n_steps)
        if ck_every:
            end = min(end, (n // ck_every + 1) * ck_every)
        s = np.arange(n, end)
        rsteps = (s[hist.hits(s) | (s == n_steps)] - n).astype(np.int64)

        def emit(steps: np.ndarray, sampled: np.ndarray) -> None:
            t_rec.extend((steps * stepper.dt).tolist())
            rows.extend(sampled)
        return stepper.recorded(end - n, rsteps, emit)

    fast = recorded if hasattr(stepper, "recorded") else None
    digest = scene.digest()
    if resume:
        def restore(arrays: dict, meta: dict) -> None:
            state = {k[6:]: v for k, v in arrays.items() if k.startswith("state.")}
            if arrays["rec.samples"].shape[1:] != (n_samples,):
                raise ValueError(f"records have {arrays['rec.samples'].shape[1:]} samples, the run needs {n_samples}")
            dt = stepper.dt
            stepper.restore(state, meta["state"])
            n = meta["state"].get("n", stepper.n)         # as saved (a crafted 2.5 or 1e9 is refused, not cast)
            if isinstance(n, bool) or not isinstance(n, int) or not 0 < n <= n_steps or stepper.n != n:
                raise ValueError(f"its step counter n = {n!r} is outside 1 .. {n_steps}")
            if stepper.dt != dt or len(arrays["rec.t"]) != int(np.count_nonzero(hist.hits(np.arange(n)))):
                raise ValueError(f"its time step or its {len(arrays['rec.t'])} records do not fit step {n} of this run")
            t_rec[:] = list(arrays["rec.t"])
            rows[:] = list(arrays["rec.samples"])
            if frames is not None:
                frames.entries[:] = [tuple(f) for f in meta["frames"]]
        ck.load(out, digest, restore)

    def save(st: Stepper) -> None:
        arrays, meta = st.checkpoint()
        ck.save(out, {**{f"state.{k}": v for k, v in arrays.items()}, "rec.t": np.asarray(t_rec, float),
                      "rec.samples": samples()},
                {"state": meta, "frames": frames.entries if frames else []}, digest)

    ck_every = min(scene.output.checkpoint_every, cap) if out is not None else 0
    if out is not None:                 # the set-up has passed: the run's first write (`outdir.begin`)
        begin(out, digest, resume, {"status": "running", "reason": "the run has not finished", "solver": solver,
                                    "scene": scene.title, "scene_digest": digest})
    status, reason = "complete", None
    t_run = time.perf_counter()
    with interruptible() as flag:
        try:
            status = run_steps(stepper, n_steps, every, on_state, lambda: flag["stop"],
                               scene.output.progress_every if progress else 0.0,
                               label=f"[{solver}] ", checkpoint=save if ck_every else None,
                               checkpoint_every=ck_every, recorded=fast)
            if status == "interrupted":
                reason = f"interrupted by a signal at step {stepper.n} of {n_steps}"
        except Unstable as exc:
            status, reason = "aborted", str(exc)
    if frames is not None:              # the series lists every frame of a run that ended (complete or stopped)
        t0 = time.perf_counter()
        frames.flush()
        output_time["writing"] += time.perf_counter() - t0
    wall = time.perf_counter() - t_run
    if progress and status != "complete":
        print(f"[{solver}] {status}: {reason}", file=sys.stderr, flush=True)
    return Outcome(status, reason, np.array(t_rec), samples(), stepper.n, wall, output_time)


def summary(scene: Scene, run: Outcome, dt: float, n_steps: int,
            columns: Mapping[str, np.ndarray], units: Mapping[str, str],
            energy: Mapping[str, Any], moving: bool, solver: str | None = None) -> dict:
    """The summary fields every solver writes: status, steps, the time loop's cost per step, memory,
    probe peaks, the final energies with the balance error (`energy.energy_error` of `energy`, the
    energy series) and, with a moving support, the inertia ratio. The run times (`wall_time_s`,
    `time_s`, `cpu_time_s`: `particle.core.timing`) are added by `finish`."""
    return {
        "status": run.status, "reason": run.reason, "solver": solver or scene.solver.method, "scene": scene.title,
        "scene_digest": scene.digest(), "dt": dt, "steps": n_steps, "steps_done": run.steps_done,
        "t_end": scene.solver.t_end, "us_per_step": 1e6 * run.wall_time_s / max(run.steps_done, 1),
        "output_time_s": {**run.output_time_s, "total": sum(run.output_time_s.values())},
        "peak_memory_mb": peak_memory_mb(),
        "probes": probe_peaks(run.t, columns, units),
        "energy": {**{k: (float(energy[k][-1]) if len(energy[k]) else None)
                      for k in ("kinetic", "strain", "dissipated", "external")},
                   "max_rel_error": energy_error(energy)},
        "inertia_ratio": inertia_ratio(energy) if moving else None,
    }


def finish(out: Path | None, result: Result) -> Result:
    """Write history.csv and summary.json of a finished (or stopped) run to `out`, if given, then remove
    what an earlier run left there and this one did not replace (`outdir.retire`); the time spent on
    history.csv is added to the summary's `output_time_s` (writing, total), and the run's clock, if
    given, ends its `finish` phase and writes the run times (`timing.RunClock.fields`)."""
    times = result.summary.get("output_time_s")
    if out is not None:
        t0 = time.perf_counter()
        write_history(out / "history.csv", result.t, result.columns, result.units)
        spent = time.perf_counter() - t0
        if times is not None:
            times["writing"] += spent
            times["total"] += spent
    if result.clock is not None:
        result.clock.mark("finish")
        result.summary |= result.clock.fields((times or {}).get("total", 0.0))
    if out is not None:
        write_summary(out / "summary.json", result.summary)
        retire(out)
    return result
