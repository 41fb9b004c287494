"""`python -m studies list | run all|NAME... | report [NAME...]` (options: --quick, --jobs N, --scheduler tcp://HOST:PORT).

`run` runs what is not cached and writes reports/<study>/; `report` rebuilds the reports from the cache
only. Reports go to $STUDIES_REPORTS (default reports/), runs and the cache to $STUDIES_RUNS (default runs/).
"""
from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys
import time
from concurrent.futures import Future, ThreadPoolExecutor
from functools import cache
from pathlib import Path
from types import ModuleType

from particle.core.cli import version
from .engine.cases import Skipped, reports_root, runs_root
from .engine.executors import CacheOnly, Pool, Unreachable, make_executor
from .engine.report import write_index, write_skipped
from .engine.sweep import run_cases, run_sweep
from .engine.warmup import warm_kernels, warn


def study(name: str) -> ModuleType:
    return importlib.import_module(f"studies.{name}")


@cache
def discover() -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The studies: every module of this package with TITLE, cases() and report(). Returns (run order,
    index order): the index sorts by the module's INDEX (default 100), then name; isolated (honestly
    timed) studies run first, so that the others reuse their runs."""
    names = []
    for info in pkgutil.iter_modules([str(Path(__file__).parent)]):
        if info.name.startswith("_"):
            continue
        mod = study(info.name)
        if all(hasattr(mod, a) for a in ("TITLE", "cases", "report")):
            names.append(info.name)
    index = tuple(sorted(names, key=lambda n: (getattr(study(n), "INDEX", 100), n)))
    run = tuple(sorted(index, key=lambda n: not getattr(study(n), "ISOLATED", False)))
    return run, index


def _cases(name: str, quick: bool) -> list:
    """A study's cases, or none if it is skipped."""
    try:
        return study(name).cases(quick)
    except Skipped:
        return []


def run_studies(names: list[str], quick: bool, executor, cache_only: bool = False, progress: bool = True,
                drawer: ThreadPoolExecutor | None = None) -> dict[str, Future | bool | str]:
    """Run (or, with cache_only, only rebuild: `executor` is then a `CacheOnly`) the studies' reports;
    per study its future with a `drawer`, else True; False if skipped, `MISSING` if cases are missing. An
    isolated study runs alone, one after the other (honest timing); the cases of all the others go
    to the executor in one batch (`run_sweep`), each study's report drawn as soon as its cases are in."""
    outcome: dict[str, Future | bool] = {}
    shared: list[tuple[str, list]] = []
    for name in names:
        mod = study(name)
        try:
            cases = mod.cases(quick)
        except Skipped as exc:
            warn(f"{name}: skipped, {exc}")
            write_skipped(reports_root() / name, name, mod.TITLE, str(exc))
            outcome[name] = False
            continue
        if not getattr(mod, "ISOLATED", False):
            shared.append((name, cases))
            continue
        if cache_only:
            alone = executor
        else:
            jobs = executor.jobs if isinstance(executor, Pool) else 1     # --jobs N: N side by side, one a core
            warn(f"{name}: one fresh process per case, {'serially' if jobs == 1 else f'{jobs} at once'}"
                 ", for honest time and memory")
            alone = Pool(jobs, isolated=True)
        results = run_cases(name, cases, alone, isolated=True, progress=progress)
        outcome[name] = _report(name, cases, results, quick, drawer)
    run_sweep(shared, executor, lambda name, results: outcome.__setitem__(
        name, _report(name, dict(shared)[name], results, quick, drawer)), progress=progress)
    return outcome


MISSING = "missing"          # a study whose report was not written: required cases are not in


def _report(name: str, cases: list, results, quick: bool, drawer: ThreadPoolExecutor | None) -> Future | bool | str:
    """Draw a study's report (in `drawer`, if given: its future), unless required cases are missing
    (then `MISSING`)."""
    missing = [c.name for c in cases if results[c.name] is None and not c.optional]
    if missing:
        warn(f"{name}: report not written, {len(missing)} cases missing ({', '.join(missing[:4])} ...); "
             f"run `python -m studies run {name}{' --quick' if quick else ''}`")
        return MISSING
    if drawer is not None:
        return drawer.submit(_draw, study(name), name, results, reports_root() / name, quick)
    return _draw(study(name), name, results, reports_root() / name, quick)


def _draw(mod: ModuleType, name: str, results, out: Path, quick: bool) -> bool:
    mod.report(results, out, quick)
    print(f"{name}: report written to {out}", flush=True)
    return True


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m studies", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--version", action="version", version=f"%(prog)s {version()}")
    sub = ap.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="list the studies")
    for cmd in ("run", "report"):
        p = sub.add_parser(cmd, help="run studies and write reports" if cmd == "run" else "rebuild reports from the cache")
        p.add_argument("names", nargs="*" if cmd == "report" else "+", help="study names or 'all'")
        p.add_argument("--quick", action="store_true", help="reduced sweep (CI)")
        p.add_argument("--reports", help="reports folder (default: $STUDIES_REPORTS or reports/)")
        p.add_argument("--runs", help="runs and cache folder (default: $STUDIES_RUNS or runs/)")
        if cmd == "report":
            p.add_argument("--from-version", default="", help="comma-separated older code versions whose cached "
                           "runs are accepted too (for runs a later change is known to leave unchanged)")
        if cmd == "run":
            p.add_argument("--jobs", type=int, default=1, help="local process pool of N workers (default: serial)")
            p.add_argument("--scheduler", help="Dask distributed scheduler address, tcp://HOST:PORT")
            p.add_argument("--quiet", action="store_true", help="no solver progress lines")
    return ap


def main(argv: list[str] | None = None) -> int:
    """The command line; a bad flag or folder, an unreachable scheduler end with one line (exit 2), a
    closed output pipe (`list | head`) quietly; exit 1 if a report was not written (its cases missing)."""
    try:
        return _main(argv)
    except (Usage, Unreachable) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:                          # the reader went away: stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


class Usage(ValueError):
    """A flag or folder the command cannot use; the message names it."""


def _folder(value: str | None, flag: str, env: str, current: Path) -> None:
    """Create the folder of `flag` (else `current`: $env or the default) or refuse it by name; set $env to it."""
    path = current if value is None else Path(value)
    try:
        if path.exists() and not path.is_dir():
            raise Usage(f"{flag} {path}: is an existing file, not a folder")
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise Usage(f"{flag} {path}: cannot be created ({exc.strerror})") from None
    os.environ[env] = str(path)


def _main(argv: list[str] | None) -> int:
    args = _parser().parse_args(argv)
    STUDIES, INDEX_ORDER = discover()
    if args.command == "list":
        for name in INDEX_ORDER:
            print(f"{name:16s} {study(name).TITLE}")
        sys.stdout.flush()                           # a closed pipe is met here, inside main's guard
        return 0
    if getattr(args, "jobs", 1) < 1:
        raise Usage(f"--jobs {args.jobs}: must be an integer >= 1")
    _folder(args.reports, "--reports", "STUDIES_REPORTS", reports_root())
    _folder(args.runs, "--runs", "STUDIES_RUNS", runs_root())
    names = list(STUDIES) if not args.names or "all" in args.names else args.names
    unknown = [n for n in names if n not in STUDIES]
    if unknown:
        print(f"error: unknown study {', '.join(unknown)}; choose from {', '.join(INDEX_ORDER)} or all", file=sys.stderr)
        return 2
    names = [n for n in STUDIES if n in names]
    cache_only = args.command == "report"
    executor = (CacheOnly([v for v in args.from_version.split(",") if v]) if cache_only
                else make_executor(args.jobs, args.scheduler))
    t0 = time.perf_counter()
    drawer = ThreadPoolExecutor(1, thread_name_prefix="report")     # one report at a time (pyplot's state)
    drawn: list = []
    try:
        if isinstance(executor, Pool) and executor.jobs > 1:
            warm_kernels([c for name in names for c in _cases(name, args.quick)], executor)
        drawn = list(run_studies(names, args.quick, executor, cache_only, progress=not getattr(args, "quiet", False),
                                 drawer=drawer).values())
    finally:
        drawer.shutdown(wait=True)
        if hasattr(executor, "close"):
            executor.close()
    for f in drawn:
        if isinstance(f, Future):
            f.result()                  # a report that failed raises here, after the others are written
    write_index(reports_root(), INDEX_ORDER)
    print(f"done in {time.perf_counter() - t0:.0f} s; index: {reports_root() / 'README.md'}", flush=True)
    return 1 if MISSING in drawn else 0


if __name__ == "__main__":
    sys.exit(main())
