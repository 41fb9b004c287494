"""The result cache and the sweep: every uncached case of every study to the executor in one batch, each
result cached as `runs/cache/<key>/` (history.csv, summary.json, case.json) by the calling process."""
from __future__ import annotations

import hashlib
import functools
import io
import json
import re
import shutil
import time
from collections import Counter
from pathlib import Path
from typing import Any, Callable, Sequence

from particle.core.output import atomic_write_text, read_history, write_history, write_summary
from particle.core.scene import Scene, parse_scene
from reference_fem.mesh import ELEMENTS
from .cases import Case, CaseResult, Results, Skipped, cache_key, code_version, runs_root
from .executors import simulate_raw
from .warmup import warn


def _json(path: Path) -> dict | None:
    """A JSON table from a file, None if it is missing or is not one."""
    try:
        d = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return d if isinstance(d, dict) else None


def _damaged(entry: Path, meta: dict) -> str | None:
    """Why a cache entry cannot be used (None if it can): history.csv checked against the row count and
    SHA-256 that case.json records (an entry written before they were recorded: it must parse, with rows)."""
    try:
        data = (entry / "history.csv").read_bytes()
    except OSError as exc:
        return f"history.csv unreadable ({exc.strerror})"
    if "history_sha256" in meta:
        rows = sum(1 for line in data.splitlines() if line and not line.startswith(b"#")) - 1   # less the header
        if rows != meta.get("history_rows"):
            return f"history.csv holds {rows} rows, case.json records {meta.get('history_rows')}"
        if hashlib.sha256(data).hexdigest() != meta["history_sha256"]:
            return "history.csv differs from its checksum in case.json"
        return None
    try:
        rows = len(read_history(io.BytesIO(data)))
    except Exception as exc:                  # pandas raises several kinds on a damaged CSV
        return f"history.csv unreadable ({type(exc).__name__})"
    return None if rows else "history.csv holds no rows"


def _read_cache(entry: Path, case: Case, scene: Scene, key: str, isolated: bool, side_by_side: int = 1
                ) -> CaseResult | None:
    """The cached result, if any and intact (a damaged entry is reported and run again); `isolated`
    accepts only entries run isolated, at most `side_by_side` at once."""
    meta_path = entry / "case.json"
    if not meta_path.is_file():
        return None
    meta, summary = _json(meta_path), _json(entry / "summary.json")
    why = ("case.json is not a JSON table" if meta is None else "summary.json is not a JSON table"
           if summary is None else _damaged(entry, meta))
    if why is not None:
        warn(f"cache entry {entry} is damaged ({why}); running the case again")
        return None
    if isolated and (not meta.get("isolated") or meta.get("side_by_side", 1) > side_by_side):
        return None
    if summary.get("status") == "interrupted":            # never a result: the run is to be redone
        return None
    return CaseResult(case, scene, read_history(entry / "history.csv"), summary, key, meta.get("side_by_side", 1))


def _grouped(warned: Counter) -> list[tuple[str, int, int]]:
    """The runs' warnings grouped by their wording with the numbers left out: (the first text, runs that
    gave one of them, how many texts differ only in their numbers)."""
    groups: dict[str, list] = {}
    for text, n in warned.items():
        g = groups.setdefault(re.sub(r"[-+]?\d[\d.e+-]*", "#", text), [text, 0, 0])
        g[1] += n
        g[2] += 1
    return [tuple(g) for g in groups.values()]


def _timed(entry: Path) -> bool:
    """Whether a cache entry holds an intact isolated (timed) run."""
    meta = _json(entry / "case.json")
    return meta is not None and bool(meta.get("isolated")) and _damaged(entry, meta) is None


def _write_cache(entry: Path, case: Case, out: dict, isolated: bool, executor) -> None:
    entry.mkdir(parents=True, exist_ok=True)
    write_history(entry / "history.csv", out["t"], out["columns"], out["units"])
    write_summary(entry / "summary.json", out["summary"])
    atomic_write_text(entry / "case.json", json.dumps(
        {"name": case.name, "scene": case.scene, "overrides": list(case.overrides), "isolated": isolated,
         "side_by_side": getattr(executor, "at_once", 1) if isolated else 1, "executor": executor.label,
         "history_rows": len(out["t"]),
         "history_sha256": hashlib.sha256((entry / "history.csv").read_bytes()).hexdigest()},
        indent=2) + "\n")


FEM_STEP_COST = 8.0      # an FEM node-step against a particle bond-step (the quad1 J2 step and the PM kernel, roughly)


def work(scene: Scene) -> float:
    """A run's cost proxy for the order of a batch (longest processing time first, the longest case no
    lone tail): points x steps x per-point cost, with points = the bodies' lattice sites (FEM: x (refine
    x order)^2 nodes, each FEM_STEP_COST), steps ~ t_end c / h for the stable step h / c, c = the fastest
    sqrt(E / density) over the materials, h the site spacing (mass scaling divides c by its square root),
    and a PM site's bonds ~ (Ar / D)^2 = radius_factor^2 beta (DEM: 1)."""
    s = scene.solver
    fine = s.fem_refine * ELEMENTS[s.fem_element][1] if s.method == "fem" else 1     # nodes a site, per axis
    sites = sum(b.shape[0] * b.shape[1] for b in scene.bodies.values()) * fine ** 2
    c = max((m.E / m.density) ** 0.5 for m in scene.materials.values())
    per_site = (FEM_STEP_COST if s.method == "fem" else 1.0 if s.method == "dem"
                else max(1.0, s.radius_factor ** 2 * s.beta))
    return sites * per_site * s.t_end * c * fine / (scene.spacing * s.mass_scaling ** 0.5)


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
    version_of = functools.cache(code_version)          # each solver's sources hashed once a sweep
    cache = runs_root() / "cache"
    side = getattr(executor, "at_once", 1)
    results: dict[str, dict] = {}
    waiting: dict[tuple, list[tuple[str, Case, Scene, str, Path | None]]] = {}
    for study, cases in studies:
        results[study] = {}
        for case in cases:
            scene = parse_scene(case.raw())
            key = cache_key(scene, version_of(scene.solver.method))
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
    todo = sorted(waiting.values(), key=lambda w: -work(w[0][2]))      # longest first: no lone tail
    frames = [next((x[4] for x in w if x[4] is not None), None) for w in todo]    # one run writes the frames
    tasks = [(w[0][1].name, simulate_raw, (w[0][2].raw, str(fd) if fd else None, progress, isolated))
             for w, fd in zip(todo, frames)]
    t0 = time.perf_counter()
    warned: Counter[str] = Counter()
    for i, out in executor.map(tasks):
        written = False
        if not isinstance(out, BaseException):
            warned.update(dict.fromkeys(out["summary"].get("warnings") or (), 1))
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
    for text, n, kinds in _grouped(warned):
        more = f"; {kinds} variants of its numbers, the first shown" if kinds > 1 else ""
        log(f"warning ({n} of {len(tasks)} runs{more}): {text}")
