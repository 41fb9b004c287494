"""Command line: `particle run SCENE --out DIR [--set k=v ...] [--solver pm|dem|fem]`, `particle info SCENE`.

Input problems (a SceneError, an OSError such as an unreadable file or folder) and interruptions end
with one line on stderr (exit 2, or 130 for a signal), never a traceback; everything about the scene,
the flags and the output folder is checked before the model is built.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time

from .schema import SceneError

INFO_BUILD_PARTICLES = 200_000     # `info` builds the model (and times a burst) only up to this size


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="particle", description=__doc__)
    sub = ap.add_subparsers(dest="command", required=True)
    for name, text in (("run", "run a scene"), ("info", "print model size, dt and the estimated run time")):
        p = sub.add_parser(name, help=text)
        p.add_argument("scene")
        p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="override a scene field, e.g. solver.beta=4 (value parsed as TOML)")
        p.add_argument("--solver", choices=("pm", "dem", "fem"), help="override solver.method")
        if name == "run":
            p.add_argument("--out", help="output folder")
            p.add_argument("--quiet", action="store_true", help="no progress lines")
            p.add_argument("--threads", type=int, default=1, help="threads for the bond kernels (default 1)")
            p.add_argument("--resume", metavar="DIR",
                           help="continue the run in DIR from its last checkpoint (same scene and --set values)")
            p.add_argument("--allow-large", action="store_true",
                           help="run even if the estimated memory exceeds the available memory or the step "
                                "count exceeds 1e9")
    return ap


def main(argv: list[str] | None = None) -> int:
    """The command line; input problems and signals end with one line on stderr (see the module doc)."""
    try:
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


def _main(argv: list[str] | None) -> int:
    args = _parser().parse_args(argv)
    from .scene import load_scene
    overrides = list(args.set) + ([f'solver.method="{args.solver}"'] if args.solver else [])
    if args.command == "run":
        _check_run_flags(args)
    scene = load_scene(args.scene, overrides)
    if args.command == "info":
        print(json.dumps(info(scene), indent=2))
        return 0
    from .outdir import check_out
    from .resources import check, estimate, warnings
    from .run import check_threads, simulate
    check_out(args.resume or args.out, args.resume is not None, "--resume" if args.resume else "--out")
    check_threads(args.threads)
    for w in warnings(scene):
        print(f"warning: {w}", file=sys.stderr)
    if scene.solver.method == "fem":
        from reference_fem.resources import estimate as fem_estimate
        check(fem_estimate(scene), args.allow_large)
    else:
        check(estimate(scene), args.allow_large)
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
    """Sizes, dt and an estimate of the run time from a short timed burst of steps; first the estimates
    of `resources.estimate` (memory, dt, steps, run time) made without building the model, which is
    all that is done above `build_limit` particles."""
    from .resources import estimate, warnings
    if scene.solver.method == "fem":
        from reference_fem.resources import estimate as fem_estimate
        from reference_fem.solve import info as fem_info
        est = {"scene": scene.title, "method": "fem", **fem_estimate(scene), "warnings": warnings(scene)}
        if est["dofs"] > 20 * build_limit:
            return {**est, "note": f"the mesh is not built above {20 * build_limit} dofs; the values are estimates"}
        return est | fem_info(scene)
    est = {"scene": scene.title, "method": scene.solver.method, **estimate(scene), "warnings": warnings(scene)}
    if est["particles"] > build_limit:
        return {**est, "note": f"the model is not built above {build_limit} particles (its set-up alone takes "
                               f"seconds to minutes); the values are estimates"}
    from .integrate import Stepper
    from .model import build_model
    from .timestep import stable_dt
    t0 = time.perf_counter()
    model = build_model(scene)
    dt, dt_crit = stable_dt(model)
    setup = time.perf_counter() - t0
    steps = math.ceil(scene.solver.t_end / dt - 1e-9)
    st = Stepper(model, dt)
    st.step(False)
    t1 = time.perf_counter()
    burst = 0
    while burst < 10000 and time.perf_counter() - t1 < 0.5:
        st.step(False)
        burst += 1
    per_step = (time.perf_counter() - t1) / max(burst, 1)
    moduli, moduli_warnings = lattice_moduli_report(scene)
    return {**est, "particles": model.particles.n,
            "bonds": int(model.bonds.n), "dofs": model.n_dofs, "dt": dt, "dt_crit": dt_crit, "steps": steps,
            "setup_time_s": round(setup, 3), "us_per_step": round(1e6 * per_step, 2),
            "estimated_run_time_s": round(steps * per_step, 2), "effective_moduli": moduli,
            "warnings": est["warnings"] + moduli_warnings, "choices": model.choices}


def lattice_moduli_report(scene) -> tuple[dict, list[str]]:
    """The lattice's effective moduli per material and the warnings on them, each also printed to stderr."""
    from .effective import effective_moduli, moduli_warnings
    moduli = effective_moduli(scene)
    warnings = moduli_warnings(scene, moduli)
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr)
    return moduli, warnings


if __name__ == "__main__":
    sys.exit(main())
