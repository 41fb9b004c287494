"""Command line: `particle run SCENE --out DIR [--set k=v ...] [--solver pm|dem|fem]`, `particle info SCENE`,
`particle capabilities --solver NAME`.

Input problems (a SceneError, an OSError such as an unreadable file or folder) and interruptions end
with one line on stderr (exit 2, or 130 for a signal), never a traceback (a fault of the suite
itself: one line too, exit 3); everything about the scene,
the flags and the output folder is checked before the model is built.
"""
from __future__ import annotations

import argparse
import json
import sys

from .scene.schema import SceneError
from .solvers import REGISTRY
from .solvers import check as check_capabilities

INTERNAL = 3                       # the exit code of a fault of the suite (a bug), as opposed to bad input (2)
INFO_BUILD_PARTICLES = 200_000     # `info` builds the model (and times a burst) only up to this size


def version() -> str:
    """The installed version of the suite (particle-vv)."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as installed
    try:
        return installed("particle-vv")
    except PackageNotFoundError:
        return "unknown (not installed)"


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="particle", description=__doc__)
    ap.add_argument("--version", action="version", version=f"%(prog)s {version()}")
    sub = ap.add_subparsers(dest="command", required=True)
    for name, text in (("run", "run a scene"), ("info", "print model size, dt and the estimated run time")):
        p = sub.add_parser(name, help=text)
        p.add_argument("scene")
        p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="override a scene field, e.g. solver.beta=4 (value parsed as TOML)")
        p.add_argument("--solver", choices=tuple(REGISTRY), help="override solver.method")
        if name == "run":
            p.add_argument("--out", help="output folder")
            p.add_argument("--quiet", action="store_true", help="no progress lines")
            p.add_argument("--threads", type=int, default=1, help="threads for the bond kernels (default 1)")
            p.add_argument("--resume", metavar="DIR",
                           help="continue the run in DIR from its last checkpoint (same scene and --set values)")
            p.add_argument("--allow-large", action="store_true",
                           help="run even if the estimated memory exceeds the available memory or the step "
                                "count exceeds 1e9")
    caps = sub.add_parser("capabilities", help="print a solver's capability table (what it honours or refuses)")
    caps.add_argument("--solver", choices=tuple(REGISTRY), default="pm")
    return ap


def main(argv: list[str] | None = None) -> int:
    """The command line; input problems and signals end with one line on stderr (see the module doc)."""
    from .signals import remembered_interrupts
    try:
        with remembered_interrupts():
            return _main(argv)
    except KeyboardInterrupt:
        print("interrupted (SIGINT or SIGTERM) before the time loop; nothing was computed", file=sys.stderr)
        return 130
    except SceneError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        name = f" '{exc.filename}'" if exc.filename else ""
        print(f"error: file{name}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except MemoryError:
        print("error: out of memory; `particle info SCENE` prints the estimate (use a coarser spacing)",
              file=sys.stderr)
        return 2
    except Exception as exc:            # a fault of the suite, not of the input: one line, its own exit code
        text = f"{type(exc).__name__}: {exc}".replace("\n", " ")
        print(f"error: internal error ({text}); please report it with the command line", file=sys.stderr)
        return INTERNAL


def _main(argv: list[str] | None) -> int:
    args = _parser().parse_args(argv)
    if args.command == "capabilities":
        from .solvers import get
        print(get(args.solver).capabilities.markdown())
        return 0
    from .scene import load_scene
    overrides = list(args.set) + ([f'solver.method="{args.solver}"'] if args.solver else [])
    if args.command == "run":
        _check_run_flags(args)
    scene = load_scene(args.scene, overrides)
    if args.command == "info":
        print(json.dumps(info(scene), indent=2))
        return 0
    from .outdir import check_out
    from .resources import warnings
    from .run import check_threads, simulate
    from .solvers import get
    check_out(args.resume or args.out, args.resume is not None, "--resume" if args.resume else "--out")
    check_threads(args.threads)
    check_capabilities(scene, args.threads, args.resume is not None)
    for w in warnings(scene):
        print(f"warning: {w}", file=sys.stderr)
    solver = get(scene.solver.method)
    if solver.preflight is not None:
        solver.preflight(scene, args.allow_large)
    out = args.resume or args.out
    res = simulate(scene, out, progress=not args.quiet, resume=args.resume is not None, threads=args.threads)
    s = res.summary
    print(f"{s['status']}: {s.get('steps_done', s.get('steps'))} steps, dt = {s['dt']:.4g} s, "
          f"wall {s['wall_time_s']:.2f} s -> {out}")
    if s["status"] != "complete":
        print(f"reason: {s['reason']}", file=sys.stderr)
        return 1
    return 0


def _check_run_flags(args) -> None:
    """--out / --resume / --threads, before the scene is even read (the folder itself: `outdir.check_out`)."""
    if args.threads < 1:
        raise SceneError("--threads", args.threads, "must be >= 1")
    if args.resume is None and args.out is None:
        raise SceneError("--out", None, "is required (or --resume DIR)")
    if args.resume is not None and args.out is not None:
        from pathlib import Path
        if Path(args.out).resolve() != Path(args.resume).resolve():
            raise SceneError("--out", args.out, f"must be omitted or equal --resume ({args.resume}): a resumed "
                             "run continues in its own folder")


def info(scene, build_limit: int = INFO_BUILD_PARTICLES) -> dict:
    """What `particle info` prints: the registered solver's sizes, dt, steps and estimates
    (`solvers.info`; the particle method builds the model only up to `build_limit` particles)."""
    from .solvers import info as solver_info
    return solver_info(scene, build_limit)


if __name__ == "__main__":
    sys.exit(main())
