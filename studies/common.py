"""Running study cases: resolved scenes, the result cache, and the local / isolated / Dask executors.

A `Case` is a scene file plus overrides. Its cache key hashes the resolved scene (`Scene.digest()`)
and the code version (the sources of `particle/` and `reference_fem/`); a cached case is
`runs/cache/<key>/` holding `history.csv`, `summary.json` and `case.json`. Workers only compute and
return arrays; the calling process writes the cache, so a remote Dask worker needs no shared disk.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import sys
import time
import tomllib
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Sequence

import numpy as np
import pandas as pd

from particle.output import atomic_write_text, read_history, write_history, write_summary
from particle.scene import Scene, apply_overrides, parse_scene

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "studies" / "scenes"


class Skipped(Exception):
    """A study (or case) that cannot run here; the message says why."""


def reports_root() -> Path:
    """Where reports go: $STUDIES_REPORTS or <repo>/reports."""
    return Path(os.environ.get("STUDIES_REPORTS", ROOT / "reports"))


def runs_root() -> Path:
    """Cache (runs/cache) and ParaView frames (runs/<study>/<case>): $STUDIES_RUNS or <repo>/runs."""
    return Path(os.environ.get("STUDIES_RUNS", ROOT / "runs"))


def require_scene(name: str) -> Path:
    """Path of studies/scenes/<name>; `Skipped` if the file does not exist (yet)."""
    path = SCENES / name
    if not path.is_file():
        raise Skipped(f"scene {path.relative_to(ROOT)} is missing")
    return path


@dataclass(frozen=True)
class Case:
    """One run of a sweep. `meta` holds the labels a study tabulates (N, beta, ...)."""
    name: str
    scene: str
    overrides: tuple[str, ...] = ()
    meta: dict = field(default_factory=dict, compare=False)
    optional: bool = False        # failure (e.g. FEM not available) skips the case with a message
    frames: bool = False          # representative run: also write frames.pvd under runs/<study>/<name>

    def raw(self) -> dict:
        """The scene dictionary after overrides."""
        return apply_overrides(tomllib.loads((SCENES / self.scene).read_text()), self.overrides)

    def command(self, out: str) -> str:
        """The `particle run` command line that reproduces this case."""
        sets = " ".join(f"--set '{o}'" for o in self.overrides)
        return f"particle run studies/scenes/{self.scene} --out {out} {sets}".rstrip()


@dataclass
class CaseResult:
    case: Case
    scene: Scene
    history: pd.DataFrame
    summary: dict
    key: str
    side_by_side: int = 1       # isolated timing: cases that ran at once, each in its own fresh process

    @property
    def complete(self) -> bool:
        return self.summary.get("status") == "complete"

    @property
    def cost_s(self) -> float:
        """Set-up plus time loop [s], the set-up counted once (`run_cost_s`)."""
        return run_cost_s(self.summary)


def run_cost_s(summary: dict) -> float:
    """Set-up plus time loop [s] of a run's summary. The particle method's `wall_time_s` is the time loop
    alone (particle/run.py) and `setup_time_s` is added; the FEM reference's `wall_time_s` already holds its
    set-up (reference_fem/solve.py), so it is the whole cost."""
    wall = float(summary["wall_time_s"])
    return wall if summary.get("solver") == "fem" else wall + float(summary.get("setup_time_s") or 0.0)


Results = dict[str, CaseResult | None]


def code_version() -> str:
    """Hash of every source file of the solvers (particle/, reference_fem/)."""
    h = hashlib.sha256()
    for pkg in ("particle", "reference_fem"):
        for path in sorted((ROOT / pkg).rglob("*.py")):
            h.update(str(path.relative_to(ROOT)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:12]


def run_versions(results: Mapping[str, "CaseResult | None"]) -> str:
    """The code versions of the runs a report used (from their cache keys), as a sentence fragment."""
    vs = sorted({r.key.rsplit("-", 1)[-1] for r in results.values() if r is not None})
    return f"code version{'s' if len(vs) > 1 else ''} {', '.join(vs)} (hash of particle/ and reference_fem/)"


def cache_key(scene: Scene, version: str) -> str:
    return f"{scene.digest()}-{version}"


def _short_run(raw: dict, t_end: float) -> None:
    """A resolved scene run to t_end [s] without output (its kernels compiled or loaded for the runs after)."""
    from particle.run import simulate
    simulate(parse_scene(apply_overrides(raw, [f"solver.t_end={t_end!r}", "output.frames_every=0"])), progress=False)


def simulate_raw(raw: dict, out_dir: str | None, progress: bool, warmup: bool) -> dict:
    """Worker: run a resolved scene and return {t, columns, units, summary} (plain data).

    `warmup` first runs a few steps of the same scene so that the compiled kernels are loaded before
    the timed run (used by isolated timing in fresh processes).
    """
    from particle.run import simulate
    if warmup:
        _short_run(raw, 1e-6)
    res = simulate(parse_scene(raw), out_dir=out_dir, progress=progress)
    t, columns, units, summary = res if isinstance(res, tuple) else (res.t, res.columns, res.units, res.summary)
    return {"t": np.asarray(t), "columns": {k: np.asarray(v) for k, v in columns.items()},
            "units": dict(units), "summary": summary}


# ---------------------------------------------------------------- executors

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


class DaskScheduler:
    """Submit cases to a Dask distributed cluster at `address` (tcp://HOST:PORT)."""

    def __init__(self, address: str):
        try:
            import distributed  # noqa: F401  (lazy: dask is an optional dependency)
        except ImportError:
            raise SystemExit('--scheduler needs Dask: pip install "dask[distributed]"') from None
        self.address, self.label = address, f"dask scheduler {address}"

    def map(self, tasks: Sequence[Task]) -> Iterator[tuple[int, Any]]:
        from distributed import Client, as_completed as dask_completed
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


# ---------------------------------------------------------------- cache and sweep

def _read_cache(entry: Path, case: Case, scene: Scene, key: str, isolated: bool, side_by_side: int = 1
                ) -> CaseResult | None:
    """The cached result, if any; `isolated` accepts only entries run isolated, at most `side_by_side`
    at once."""
    meta_path = entry / "case.json"
    if not meta_path.is_file():
        return None
    meta = json.loads(meta_path.read_text())
    if isolated and (not meta.get("isolated") or meta.get("side_by_side", 1) > side_by_side):
        return None
    summary = json.loads((entry / "summary.json").read_text())
    if summary.get("status") == "interrupted":            # never a result: the run is to be redone
        return None
    return CaseResult(case, scene, read_history(entry / "history.csv"), summary, key, meta.get("side_by_side", 1))


def _timed(entry: Path) -> bool:
    """Whether a cache entry holds an isolated (timed) run."""
    meta = entry / "case.json"
    return meta.is_file() and bool(json.loads(meta.read_text()).get("isolated"))


def _write_cache(entry: Path, case: Case, out: dict, isolated: bool, executor) -> None:
    entry.mkdir(parents=True, exist_ok=True)
    write_history(entry / "history.csv", out["t"], out["columns"], out["units"])
    write_summary(entry / "summary.json", out["summary"])
    atomic_write_text(entry / "case.json", json.dumps(
        {"name": case.name, "scene": case.scene, "overrides": list(case.overrides), "isolated": isolated,
         "side_by_side": getattr(executor, "at_once", 1) if isolated else 1, "executor": executor.label},
        indent=2) + "\n")


def _frames_ok(frames_dir: Path, key: str) -> bool:
    marker = frames_dir / "case_key.txt"
    return (frames_dir / "frames.pvd").is_file() and marker.is_file() and marker.read_text().strip() == key


def run_cases(study: str, cases: Sequence[Case], executor, isolated: bool = False,
              progress: bool = True, log: Callable[[str], None] | None = None) -> Results:
    """Results of every case by name: from the cache, else run on `executor` and cached.

    `isolated` (honest timing) accepts only cache entries that were themselves run isolated, with at
    most as many cases at once as the executor runs.
    Optional cases that fail, and cases the executor could not run, map to None with a message.
    """
    out: dict[str, Results] = {}
    run_sweep([(study, cases)], executor, lambda name, results: out.setdefault(name, results), isolated, progress,
              log)
    return out[study]


def run_sweep(studies: Sequence[tuple[str, Sequence[Case]]], executor, on_done: Callable[[str, Results], Any],
              isolated: bool = False, progress: bool = True, log: Callable[[str], None] | None = None) -> None:
    """`run_cases` for several studies at once: every uncached case of every study goes to the executor
    in one batch (a run that several studies need runs once), so that no worker waits for a study's
    last case; on_done(study, results) as soon as a study's cases are all in, in the order they finish."""
    log = log or (lambda s: print(s, flush=True))
    version = code_version()
    cache = runs_root() / "cache"
    side = getattr(executor, "at_once", 1)
    results: dict[str, dict] = {}
    waiting: dict[tuple, list[tuple[str, Case, Scene, str, Path | None]]] = {}
    for study, cases in studies:
        results[study] = {}
        for case in cases:
            scene = parse_scene(case.raw())
            key = cache_key(scene, version)
            frames_dir = runs_root() / study / case.name if case.frames else None
            hit = _read_cache(cache / key, case, scene, key, isolated, side)
            for old in getattr(executor, "versions", ()) if hit is None else ():
                old_key = cache_key(scene, old)
                hit = _read_cache(cache / old_key, case, scene, old_key, isolated, side)
                if hit is not None:
                    break
            if hit is not None and (frames_dir is None or _frames_ok(frames_dir, key)):
                results[study][case.name] = hit
                log(f"[{len(results[study])}/{len(cases)}] {study}/{case.name}: cached ({hit.cost_s:.1f} s when run)")
            else:
                waiting.setdefault(key, []).append((study, case, scene, key, frames_dir))
    order = {study: cases for study, cases in studies}
    pending = {study: sum(1 for w in waiting.values() for x in w if x[0] == study) for study in order}

    def finish(study: str) -> None:
        on_done(study, {c.name: results[study].get(c.name) for c in order[study]})

    for study in order:
        if pending[study] == 0:
            finish(study)
    todo = sorted(waiting.values(),               # the FEM's runs (the longest of a sweep) first: no lone tail
                  key=lambda w: w[0][2].raw.get("solver", {}).get("method", "pm") != "fem")
    frames = [next((x[4] for x in w if x[4] is not None), None) for w in todo]    # one run writes the frames
    tasks = [(w[0][1].name, simulate_raw, (w[0][2].raw, str(fd) if fd else None, progress, isolated))
             for w, fd in zip(todo, frames)]
    t0 = time.perf_counter()
    for i, out in executor.map(tasks):
        written = False
        for study, case, scene, key, frames_dir in todo[i]:
            head = f"[{len(results[study]) + 1}/{len(order[study])}] {study}/{case.name}"
            if isinstance(out, BaseException):
                if not (case.optional or isinstance(out, Skipped)):
                    raise RuntimeError(f"{head} failed: {out!r}") from out
                results[study][case.name] = None
                log(f"{head}: skipped ({type(out).__name__}: {out})")
            else:
                if out["summary"].get("status") == "interrupted":
                    raise SystemExit(f"{head}: interrupted, not cached; rerun the study to continue")
                if not written and (isolated or not _timed(cache / key)):
                    _write_cache(cache / key, case, out, isolated, executor)    # an isolated (timed) entry stays
                    written = True
                if frames_dir is not None:
                    if frames_dir != frames[i]:           # another study's folder for the same run: a copy
                        shutil.copytree(frames[i], frames_dir, dirs_exist_ok=True)
                    atomic_write_text(frames_dir / "case_key.txt", key + "\n")
                res = _read_cache(cache / key, case, scene, key, False)
                results[study][case.name] = res
                s = res.summary
                log(f"{head}: {s['status']}, {s.get('steps', '?')} steps, {res.cost_s:.1f} s "
                    f"(elapsed {time.perf_counter() - t0:.0f} s)")
            pending[study] -= 1
            if pending[study] == 0:
                finish(study)


KERNEL_FIELDS = ("solver.method", "solver.kinematics", "solver.elastic", ".model", ".softening",
                 ".hardening_modulus", ".rate")          # overrides that change which kernels a run compiles


def compile_kernels(raws: list[dict]) -> str:
    """Worker: a few steps of each resolved scene, in order, without output, so that their kernels are
    compiled (or loaded) and on numba's disk cache for the runs after; returns "ready" or the errors as
    text (a scene's own exception might not survive the way back to the parent process)."""
    failed = []
    for raw in raws:
        try:
            _short_run(raw, 2e-5)
        except Exception as exc:                # its cases run (and report) the same error
            failed.append(f"{raw.get('title', '?')}: {type(exc).__name__}: {exc}")
    return f"failed ({'; '.join(failed)}); its cases compile it" if failed else "ready"


def _inelastic_laws(kernels: frozenset) -> list[str]:
    """The laws other than elastic that a set of kernels compiles (those of a multi-group loop included)."""
    laws = [law for path, what, *_ in kernels for law in ([k[0] for k in what] if path == "multistep" else [what])]
    return [law for law in laws if law != "elastic"]


def _compile_weight(kernels: frozenset) -> int:
    """A rough rank of a set of kernels by compile time: 1 + the state columns of each inelastic law in it."""
    from particle.laws import LAWS
    return sum(1 + LAWS[law].n_state for law in _inelastic_laws(kernels))


def _sharing(kinds: list, needs: dict) -> list[list]:
    """The kinds in groups that share an inelastic law (one worker compiles a law's bond forces once,
    `kernels.group_forces`, for every kernel of it: the tension plate's concrete kernel and the RC
    beam's multi-group loop), each group lightest first, the heaviest groups first."""
    groups: list[list] = []
    for kind in kinds:
        laws = set(_inelastic_laws(needs[kind]))
        joined = [g for g in groups if laws & {law for k in g for law in _inelastic_laws(needs[k])}]
        merged = [k for g in joined for k in g] + [kind]
        groups = [g for g in groups if g not in joined] + [merged]
    weight = lambda k: _compile_weight(needs[k])
    return sorted((sorted(g, key=weight) for g in groups), key=lambda g: -sum(map(weight, g)))


def warm_kernels(cases: Sequence[Case], executor, log: Callable[[str], None] | None = None) -> None:
    """Compile the particle method's kernels that the uncached cases need, each once and spread over the
    executor's workers (two workers would otherwise compile the same kernels side by side, half a minute
    each for the concrete laws on a fresh machine): one short run per scene whose set of compiled
    kernels (`Model.compiled_kernels`) brings kernels no earlier pick compiles, the runs that share an
    inelastic law in one task (`_sharing`), the heaviest tasks first; FEM cases need none. Candidates:
    the first case per scene file and set of overrides that change the laws or kinematics (`KERNEL_FIELDS`)."""
    from particle.model import build_model
    log = log or (lambda s: print(s, flush=True))
    version, cache = code_version(), runs_root() / "cache"
    picks: dict[tuple, dict] = {}
    for case in cases:
        raw = case.raw()
        if raw.get("solver", {}).get("method", "pm") == "fem":
            continue
        if (cache / cache_key(parse_scene(raw), version) / "case.json").is_file():
            continue
        kind = (case.scene, tuple(o for o in case.overrides if any(f in o.split("=")[0] for f in KERNEL_FIELDS)))
        picks.setdefault(kind, raw)               # the first such case, whole (its overrides may depend on each other)
    needs = {}
    for kind, raw in picks.items():
        try:
            needs[kind] = build_model(parse_scene(raw)).compiled_kernels()
        except Exception:                          # its cases report the error; compiling it tells nothing
            continue
    kinds, covered = [], set()
    for kind in sorted(needs, key=lambda k: -len(needs[k])):
        if needs[kind] - covered:
            kinds.append(kind)
            covered |= needs[kind]
    groups = _sharing(kinds, needs)
    if not groups:
        return
    tasks = [(f"compile-{k}", compile_kernels, ([picks[kind] for kind in g],)) for k, g in enumerate(groups)]
    t0 = time.perf_counter()
    for done, (i, out) in enumerate(executor.map(tasks), 1):
        what = " + ".join(f"{scene} {' '.join(over) or '(as shipped)'}" for scene, over in groups[i])
        note = f"failed ({type(out).__name__}: {out}); its cases compile it" if isinstance(out, BaseException) else out
        log(f"[kernels {done}/{len(tasks)}] {what}: {note} (elapsed {time.perf_counter() - t0:.0f} s)")


def warn(msg: str) -> None:
    print(f"note: {msg}", file=sys.stderr, flush=True)
