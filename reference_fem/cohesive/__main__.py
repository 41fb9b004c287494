"""python -m reference_fem.cohesive SCENE [--law L] [--h H] [--element quad2] [--cmod-max W] [--steps N]
[--set key=value ...] --out DIR: writes DIR/load_cmod.csv (columns named with their SI unit: cmod_m,
load_N, ...) and DIR/summary.json. A bad input ends with one line on stderr and exit code 2, a step where
Newton does not converge with one line and exit code 1."""
from __future__ import annotations

import argparse
import json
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


OWN = ("load_cmod.csv", "summary.json")


def check_out(text: str) -> Path:
    """The output folder, refused by name before computing unless it is new, empty, or holds only an
    earlier run of this command (its two files, the summary a cohesive one): nothing else is overwritten."""
    if not text:
        raise SceneError("--out", text, "must name a folder")
    out = Path(text)
    if out.exists() and not out.is_dir():
        raise SceneError("--out", text, "is a file; give a new or empty folder")
    if out.is_dir():
        foreign = sorted(p.name for p in out.iterdir() if p.name not in OWN or p.is_symlink() or not p.is_file())
        summary = out / "summary.json"
        if not foreign and summary.exists():
            try:
                own = "peak_load_N" in json.loads(summary.read_text())
            except (OSError, ValueError):
                own = False
            foreign = [] if own else ["summary.json (not this command's)"]
        if foreign:
            raise SceneError("--out", text, f"holds files this command did not write ({', '.join(foreign)}); "
                             "give a new or empty folder, or one of an earlier cohesive run")
    return out


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        out = check_out(args.out)
        scene = load_scene(args.scene, args.set)
        curve, summary = run(scene, args.law, args.h, args.element, args.cmod_max, args.steps)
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
