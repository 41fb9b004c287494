"""python -m reference_fem.cohesive SCENE [--law L] [--h H] [--element quad2] [--cmod-max W] [--steps N]
[--set key=value ...] --out DIR: writes DIR/load_cmod.csv (columns named with their SI unit: cmod_m,
load_N, ...) and DIR/summary.json. A bad input ends with one line on stderr and exit code 2, a step where
Newton does not converge with one line and exit code 1."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from particle.core.output import atomic_write_text, write_summary
from particle.core.scene import SceneError, load_scene

from . import DEFAULT_STEPS, run
from .laws import LAWS
from .model import ELEMENTS


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m reference_fem.cohesive", description=__doc__.split("\n")[0])
    ap.add_argument("scene")
    ap.add_argument("--out", required=True)
    ap.add_argument("--law", help=f"overrides the material's softening: {', '.join(LAWS)}")
    ap.add_argument("--h", type=float, help="element edge [m] (default: the body spacing)")
    ap.add_argument("--element", default="quad2", help=", ".join(ELEMENTS))
    ap.add_argument("--cmod-max", type=float, help="last CMOD [m] (default 10 G_F / f_t)")
    ap.add_argument("--steps", type=int, default=DEFAULT_STEPS)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scene override")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        scene = load_scene(args.scene, args.set)
        curve, summary = run(scene, args.law, args.h, args.element, args.cmod_max, args.steps)
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / "load_cmod.csv", curve.to_csv(index=False))
        write_summary(out / "summary.json", {"scene": str(args.scene), **summary})
    except SceneError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"error: file '{exc.filename}': {exc.strerror or exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(f"{summary['law']}: peak {summary['peak_load_N']:.1f} N at CMOD {summary['cmod_at_peak_m'] * 1e3:.4f} mm "
          f"({summary['run_time_s']:.1f} s) -> {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
