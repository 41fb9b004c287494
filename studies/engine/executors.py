"""Where study cases run: in this process, a local process pool (isolated: one fresh process per case),
a Dask cluster, or nowhere (the cache only). A worker returns plain arrays (`simulate_raw`)."""
from __future__ import annotations

import contextlib
import io
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any, Callable, Iterator, Sequence

import numpy as np

from particle.core.scene import apply_overrides, parse_scene
from .cases import Skipped


def _short_run(raw: dict, t_end: float) -> None:
    """A resolved scene run to t_end [s] without output (its kernels compiled or loaded for the runs after)."""
    from particle.core.run import simulate
    simulate(parse_scene(apply_overrides(raw, [f"solver.t_end={t_end!r}", "output.frames_every=0"])), progress=False)


class _NoWarnings(io.TextIOBase):
    """A stderr that passes every line but the runs' `warning: ...` lines (they are in each summary's
    `warnings`, and the sweep prints each once with the number of runs that gave it)."""

    def __init__(self, inner):
        self.inner, self.buf = inner, ""

    def write(self, text: str) -> int:
        self.buf += text
        *lines, self.buf = self.buf.split("\n")
        for line in lines:
            if not line.startswith("warning: "):
                self.inner.write(line + "\n")
        self.inner.flush()
        return len(text)


def simulate_raw(raw: dict, out_dir: str | None, progress: bool, warmup: bool) -> dict:
    """Worker: run a resolved scene and return {t, columns, units, summary} (plain data).

    `warmup` first runs a few steps of the same scene so that the compiled kernels are loaded before
    the timed run (used by isolated timing in fresh processes).
    """
    from particle.core.run import simulate
    if warmup:
        _short_run(raw, 1e-6)
    with contextlib.redirect_stderr(_NoWarnings(sys.stderr)):    # the sweep prints them once, counted
        res = simulate(parse_scene(raw), out_dir=out_dir, progress=progress)
    t, columns, units, summary = res if isinstance(res, tuple) else (res.t, res.columns, res.units, res.summary)
    return {"t": np.asarray(t), "columns": {k: np.asarray(v) for k, v in columns.items()},
            "units": dict(units), "summary": summary}



Task = tuple[str, Callable, tuple]


class Serial:
    """Run every case in this process, one after the other."""
    label = "serial"

    def map(self, tasks: Sequence[Task]) -> Iterator[tuple[int, Any]]:
        for i, (_, fn, args) in enumerate(tasks):
            try:
                yield i, fn(*args)
            except Exception as exc:   # reported per case by the caller
                yield i, exc


class Pool:
    """A local process pool of `jobs` workers, started on first use and kept for every later study of the
    sweep (the workers' imports and numba cache loads are paid once)."""

    def __init__(self, jobs: int, isolated: bool = False):
        self.jobs, self.isolated = jobs, isolated
        self.at_once = jobs if isolated else 1      # isolated cases timed at once (`run_cases`)
        self.label = (f"isolated (one fresh process per case, {'serial' if jobs == 1 else f'{jobs} at once'})"
                      if isolated else f"process pool, {jobs} jobs")
        self._pool: ProcessPoolExecutor | None = None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def map(self, tasks: Sequence[Task]) -> Iterator[tuple[int, Any]]:
        import multiprocessing as mp
        ctx = mp.get_context("spawn")
        if self.isolated and self.jobs > 1:      # each case in a fresh interpreter, `jobs` at once
            with ProcessPoolExecutor(self.jobs, mp_context=ctx, max_tasks_per_child=1) as ex:
                futs = {ex.submit(fn, *args): i for i, (_, fn, args) in enumerate(tasks)}
                for fut in as_completed(futs):
                    yield futs[fut], fut.exception() or fut.result()
            return
        if self.isolated:        # one case at a time, each in a fresh interpreter: honest time and memory
            for i, (_, fn, args) in enumerate(tasks):
                with ProcessPoolExecutor(1, mp_context=ctx) as ex:
                    fut = ex.submit(fn, *args)
                    yield i, fut.exception() or fut.result()
            return
        if self._pool is None or self._pool._broken:         # a worker died (e.g. killed): start afresh
            self._pool = ProcessPoolExecutor(self.jobs, mp_context=ctx)
        futs = {self._pool.submit(fn, *args): i for i, (_, fn, args) in enumerate(tasks)}
        for fut in as_completed(futs):
            yield futs[fut], fut.exception() or fut.result()


CONNECT_S = 10            # how long a scheduler may take to answer [s]


class Unreachable(RuntimeError):
    """A scheduler that does not answer; the message names it."""


class DaskScheduler:
    """Submit cases to a Dask distributed cluster at `address` (tcp://HOST:PORT)."""

    def __init__(self, address: str):
        try:
            import distributed  # noqa: F401  (lazy: dask is an optional dependency)
        except ImportError:
            raise SystemExit('--scheduler needs Dask: pip install -e ".[cluster]" (or "dask[distributed]")') from None
        from distributed import Client
        try:                                    # reachable before any case is queued
            with Client(address, timeout=CONNECT_S):
                pass
        except Exception as exc:                # distributed raises OSError, TimeoutError, ValueError, ...
            raise Unreachable(f"--scheduler {address}: cannot connect within {CONNECT_S} s "
                              f"({type(exc).__name__}: {exc})".replace("\n", " ")) from None
        self.address, self.label = address, f"dask scheduler {address}"

    def map(self, tasks: Sequence[Task]) -> Iterator[tuple[int, Any]]:
        from distributed import Client
        from distributed import as_completed as dask_completed
        with Client(self.address) as client:
            futs = {client.submit(fn, *args, pure=False, key=f"{name}-{i}-{time.time_ns()}"): i
                    for i, (name, fn, args) in enumerate(tasks)}
            for fut in dask_completed(list(futs)):
                yield futs[fut], fut.exception() or fut.result()


class CacheOnly:
    """Run nothing: cases not in the cache are reported missing (`report` command). `versions`: older code
    versions whose cached runs are accepted too, after the current one (`report --from-version`), for
    runs a later code change is known to leave unchanged; the report names the versions it used."""
    label = "cache only"
    at_once = sys.maxsize       # a rebuilt report takes isolated runs however they were timed (and says so)

    def __init__(self, versions: Sequence[str] = ()):
        self.versions = tuple(versions)

    def map(self, tasks: Sequence[Task]) -> Iterator[tuple[int, Any]]:
        for i in range(len(tasks)):
            yield i, Skipped("not in the cache")


def make_executor(jobs: int = 1, scheduler: str | None = None):
    """Serial for jobs = 1, a process pool for jobs > 1, Dask if a scheduler address is given."""
    if scheduler:
        return DaskScheduler(scheduler)
    return Pool(jobs) if jobs > 1 else Serial()
