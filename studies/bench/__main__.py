"""Benchmark: bond-kernel throughput of the structured and bond-list kernels against the machine's
memory bandwidth (STREAM triad, same run), bytes per bond with a bytes-moved model, a large scene's
set-up and steps, T1's cost, the FEM step (Python and compiled) and each solver's roofline (`fem`), and
T1 against the FEM reference at equal accuracy, each beside its target; `--sweep`: the full studies
sweep timed end to end from an empty run cache (`sweep`).

    python -m studies.bench [--quick] [--sizes 1e3,1e5] [--big N] [--no-accuracy] [--no-fem] [--out reports/performance]

Writes targets.csv/.md, table.csv/.md, equal_accuracy*.csv/.md, runs.json, throughput.png and README.md.
Every timed figure in CPU time (rates per CPU-second) and in wall time, medians over at least
clock.REPEATS interleaved repeats; the load average before and after the run is written beside them.
Run it on a quiet machine: wall times (and the two-thread speed-up) mean something only there.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from particle.core.output import atomic_write_text
from . import fem as fem_bench
from .clock import REPEATS, load_average, median, run_child
from .kernels import DEFAULT_SERIES, KERNELS, LARGE, MATERIALS, bytes_moved, kernel_rate, stencil_rates, stream_triad
from .large import million_steps, recorded_sweep
from .paths import ROOT, code_version
from .report import _figure, _readme, _write_table, stencil_report, targets_table
from .sweep import sweep_report, timed_sweep
from .t1 import t1_equal_accuracy, t1_run, t1_timing


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m studies.bench", description=__doc__)
    ap.add_argument("--quick", action="store_true", help="sizes up to 1e5 particles, fewer steps")
    ap.add_argument("--sizes", default=None, help="comma-separated particle counts of the kernel rows "
                    "(default 1e3, 1e4, 1e5 and, without --quick, 1e6)")
    ap.add_argument("--repeats", type=int, default=None, help="timed calls per kernel row (default 41; 11 at 1e6; "
                    f"at least {REPEATS})")
    ap.add_argument("--big", type=int, default=None, help="particles of the large-scene run in a fresh process "
                    "(default 1e7, the target's size; 1e6 with --quick; 0 = skip)")
    ap.add_argument("--big-repeats", type=int, default=REPEATS, help="fresh processes of the large-scene run "
                    f"(medians; default {REPEATS})")
    ap.add_argument("--no-accuracy", action="store_true", help="skip T1 at equal accuracy against the FEM")
    ap.add_argument("--no-t1", action="store_true", help="skip the T1 timings")
    ap.add_argument("--no-fem", action="store_true", help="skip the FEM step (Python and compiled) and the rooflines")
    ap.add_argument("--triad-size", type=int, default=20_000_000, help="elements of each STREAM triad array")
    ap.add_argument("--out", default=str(ROOT / "reports" / "performance"))
    ap.add_argument("--reports", default=str(ROOT / "reports"), help="the studies' reports whose recorded run "
                    "times estimate the full sweep")
    ap.add_argument("--stencil", action="store_true", help="only the per-stencil kernel series (1 thread: "
                    "generated, structured, bond list) on --materials x --sizes (default 1e5, 1e6) x --betas, into "
                    "OUT/stencil*")
    ap.add_argument("--betas", default="1,4", help="comma-separated beta values of --stencil")
    ap.add_argument("--sweep", action="store_true", help="only the full sweep timed end to end (`python -m studies "
                    "run all` from an empty run cache; with --quick the quick sweep), into OUT/sweep*")
    ap.add_argument("--jobs", type=int, default=2, help="workers of the --sweep run (default 2, the target's cores)")
    ap.add_argument("--sweep-reports", default=None, help="where the --sweep run's reports go and stay (e.g. "
                    "reports, to regenerate the committed reports with the timed run; default: a temporary folder, "
                    "removed)")
    ap.add_argument("--materials", default="elastic", help="comma-separated block materials of --stencil (elastic, "
                    "elastoplastic, softening: kernels.MATERIALS)")
    ap.add_argument("--report-only", action="store_true", help="rebuild targets.csv/.md and README.md from what the "
                    "last run saved in OUT (its tables, runs.json) and OUT/sweep.csv, measuring nothing")
    ap.add_argument("--million", type=int, default=0, help=argparse.SUPPRESS)   # the fresh-process large run
    ap.add_argument("--t1-run", default=None, help=argparse.SUPPRESS)          # one fresh-process T1 run (JSON args)
    args = ap.parse_args(argv)
    if args.million:
        print(json.dumps(million_steps(args.million)))
        return 0
    if args.t1_run:
        a = json.loads(args.t1_run)
        print(json.dumps(t1_run(*a[:4], tuple(a[4]) if len(a) > 4 else ())))
        return 0
    cli = list(argv if argv is not None else sys.argv[1:])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.report_only:
        write_report(out)
        print(f"wrote {out / 'targets.csv'} and {out / 'README.md'}", file=sys.stderr)
        return 0
    if args.stencil:
        return _stencil(args, out, cli)
    if args.sweep:
        row = timed_sweep(args.jobs, args.quick, reports=args.sweep_reports)
        sweep_report(row, out, _write_table)
        print(f"  sweep: {row['wall_min']:.1f} min wall, {row['cpu_min']:.1f} min CPU, exit code {row['exit_code']}; "
              f"wrote {out}", file=sys.stderr)
        return 0 if row["exit_code"] == 0 else 1
    load_before = load_average()
    code = code_version()
    print(f"load average before the run: {' '.join(load_before)}", file=sys.stderr)
    triad = stream_triad(args.triad_size)
    bw, bw2 = triad[1]["cpu_GBps"], triad[2]["cpu_GBps"]
    print(f"STREAM triad: {bw:.2f} GB/s per CPU-second (1 thread), {bw2:.2f} on 2 threads; wall: "
          f"{triad[1]['wall_GBps']:.2f}, {triad[2]['wall_GBps']:.2f} GB/s", file=sys.stderr)
    sizes = ([int(float(v)) for v in args.sizes.split(",")] if args.sizes else
             [1_000, 10_000, 100_000] + ([] if args.quick else [1_000_000]))
    rows = []
    for material in MATERIALS:
        for n in sizes:
            if material != "elastic" and n > 100_000:
                continue
            for kernel in KERNELS:
                reps = args.repeats or (11 if n >= 1_000_000 else 41)
                one, two = kernel_rate(n, material, reps, kernel)
                rows += [one, two]
                print(f"  {kernel:10s} {material:14s} {one['particles']:>8d} particles: {one['bond_updates_per_s']:.3g} "
                      f"bond updates per CPU-second on 1 thread ({one['bond_updates_per_wall_s']:.3g} per wall "
                      f"second), 2 threads {two['speedup_2_threads']:.2f}x in wall time, "
                      f"{one['bytes_per_bond']:.1f} B/bond", file=sys.stderr)
    df = pd.DataFrame(rows)
    df["bytes_moved_per_bond"] = bytes_moved(df)
    df["bandwidth_fraction"] = (df["bond_updates_per_s"] * df["bytes_moved_per_bond"]
                                / (np.where(df["threads"] > 1, bw2, bw) * 1e9))
    _write_table(df, out / "table")
    _figure(df, out / "throughput.png")
    series = [r for material, beta in DEFAULT_SERIES for n in sizes if n >= LARGE
              for r in _series(n, beta, args.repeats or 7, material)]      # the generated (default) kernels
    if series:
        stencil_report(pd.DataFrame(series), triad, out, f"python -m studies.bench {' '.join(cli)}".strip())
    t1 = None if args.no_t1 else t1_timing()
    if t1 is not None:
        print(f"  T1 800 particles with outputs: {t1['total_s']:.3f} s CPU, {t1['total_wall_s']:.3f} s wall "
              f"({t1['kernel']}), fresh process {t1['process_warm_cache_s']:.2f} s CPU", file=sys.stderr)
    roof = fem_lines = None
    if not args.no_fem:
        _, roof, fem_lines = fem_bench.run(out, triad_GBps=bw)
    big = None
    if args.big is None:
        args.big = 1_000_000 if args.quick else 10_000_000
    if args.big:
        runs = [json.loads(run_child([sys.executable, "-m", "studies.bench", "--million", str(args.big)],
                                     cwd=ROOT)[0].stdout.strip().splitlines()[-1]) for _ in range(args.big_repeats)]
        big = {k: (median([r[k] for r in runs]) if isinstance(v, float) else v) for k, v in runs[0].items()}
        big["repeats"] = len(runs)
        print(f"  {big['particles']} particles, {big['steps']} steps (medians of {len(runs)} processes): set-up "
              f"{big['setup_s']:.1f} s CPU, {big['setup_wall_s']:.1f} s wall (model {big['model_s']:.1f} s, time "
              f"step {big['time_step_s']:.2f} s CPU), run {big['run_s']:.1f} s CPU, peak {big['peak_rss_mb']:.0f} MB",
              file=sys.stderr)
    eq = refs = ratio = None
    if not args.no_accuracy:
        eq, refs, ratio = t1_equal_accuracy(args.quick)
        for name, frame in (("equal_accuracy", eq), ("equal_accuracy_reference", refs),
                            ("equal_accuracy_ratio", ratio)):
            _write_table(frame, out / name)
    sweep = recorded_sweep(Path(args.reports))
    load_after = load_average()
    print(f"load average after the run: {' '.join(load_after)}", file=sys.stderr)
    parts = {"stencil": bool(series), "fem": not args.no_fem, "accuracy": not args.no_accuracy}
    atomic_write_text(out / "runs.json", json.dumps({"code": code, "argv": cli, "load_average_before": load_before,
                                                     "load_average_after": load_after, "triad_GBps": triad,
                                                     "t1_800": t1, "large": big, "recorded_sweep": sweep,
                                                     "parts": parts}, indent=2) + "\n")
    write_report(out)
    print(f"wrote {out}", file=sys.stderr)
    return 0


def _stencil(args, out: Path, cli: list[str]) -> int:
    """The per-stencil series alone (`kernels.stencil_rates`, `report.stencil_report`), with progress."""
    triad = stream_triad(args.triad_size)
    sizes = [int(float(v)) for v in args.sizes.split(",")] if args.sizes else [100_000, 1_000_000]
    rows = []
    for material in args.materials.split(","):
        for n in sizes:
            for beta in (float(v) for v in args.betas.split(",")):
                rows += _series(n, beta, args.repeats or 7, material)
    stencil_report(pd.DataFrame(rows), triad, out, f"python -m studies.bench {' '.join(cli)}".strip())
    print(f"wrote {out}", file=sys.stderr)
    return 0


def _series(n: int, beta: float, repeats: int, material: str) -> list[dict]:
    """`kernels.stencil_rates` of one block, its rates printed."""
    part = stencil_rates(n, beta, repeats, material)
    print(f"  {material}, beta {beta:g}, {part[0]['particles']} particles: " + ", ".join(
        f"{r['kernel']} {r['bond_updates_per_s']:.3g}" for r in part) + " bond updates per CPU-second "
        f"(load {part[0]['load_before']})", file=sys.stderr)
    return part


def write_report(out: Path) -> pd.DataFrame:
    """targets.csv/.md and README.md from what a run saved in `out` (table, stencil, fem_step, roofline,
    equal_accuracy* tables and runs.json, whose `parts` says which of them the run wrote) and a full sweep
    timed by `--sweep` (sweep.csv, unless the run was --quick): the one path from the measurements to the
    report, for the run itself and for `--report-only`. Returns the targets table."""
    runs = json.loads((out / "runs.json").read_text())
    parts = runs.get("parts", {})
    quick = "--quick" in runs["argv"]
    read = lambda name, part=None: (pd.read_csv(out / f"{name}.csv") if parts.get(part, True) and
                                    (out / f"{name}.csv").is_file() else None)
    triad = {int(k): v for k, v in runs["triad_GBps"].items()}
    df = read("table")
    series = read("stencil", "stencil")
    eq, refs, ratio = (read(n, "accuracy") for n in ("equal_accuracy", "equal_accuracy_reference",
                                                      "equal_accuracy_ratio"))
    fem, roof = read("fem_step", "fem"), read("roofline", "fem")
    timed = None if quick else read("sweep")
    timed = None if timed is None or bool(timed.iloc[-1]["quick"]) else timed.iloc[-1].to_dict()
    rates = df if series is None else pd.concat([df, series[series["kernel"] == "generated"].assign(threads=1)])
    targets = targets_table(rates, runs["t1_800"], runs["large"], ratio, runs["recorded_sweep"], roof, timed)
    _write_table(targets, out / "targets")
    _readme(df, targets, eq, refs, ratio, triad, runs["t1_800"], runs["large"],
            (runs["load_average_before"], runs["load_average_after"]), out / "README.md",
            f"python -m studies.bench {' '.join(runs['argv'])}".strip(), runs["code"], runs["recorded_sweep"],
            fem_bench.readme_lines(fem, roof, triad[1]["cpu_GBps"]) if fem is not None else None, timed)
    return targets


if __name__ == "__main__":
    sys.exit(main())
