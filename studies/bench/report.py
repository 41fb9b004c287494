"""The benchmark's targets table, its tables (CSV + Markdown), figure and README."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from particle.core.output import atomic_write_text
from .clock import machine_state
from .kernels import LARGE
from .t1 import equal_accuracy_speedup

TARGETS = {      # issue 27's targets: (measure, target, comparison); target None: reported, no target
    "elastic_rate": ("elastic kernel, beta = 1, 1 thread, >= 1e5 particles [bond updates per CPU-second]", 3.5e8, ">="),
    "elastic_rate_beta4": ("elastic kernel, beta = 4, 1 thread, >= 1e5 particles [bond updates per CPU-second]", 4.5e8,
                           ">="),
    "plastic_rate": ("elasto-plastic kernel, 1 thread, >= 1e5 particles [bond updates per CPU-second]", 1.2e8, ">="),
    "concrete_rate": ("softening concrete kernel, 1 thread, >= 1e5 particles [bond updates per CPU-second]", 8e7, ">="),
    "elastic_bytes": ("bytes per bond, elastic (model data) [B]", 16.0, "<="),
    "two_threads": ("two threads against one, elastic, >= 1e5 particles [x, wall time]", 1.3, ">="),
    "t1_warm": ("T1 800 particles, 40 ms, every output file, warm process [s CPU]", 0.15, "<="),
    "t1_fresh": ("T1 in a fresh process, numba cache warm [s CPU]", 1.0, "<="),
    "big_setup": ("large scene set-up, its stable time step included [s CPU]", 30.0, "<="),
    "big_memory": ("large scene peak resident memory [MB]", 6000.0, "<="),
    "equal_accuracy": ("T1 at equal accuracy: FEM / PM CPU time, smallest over the tolerances the PM reaches [x] "
                       "(the old target 'PM >= 5x the FEM' is retired by issue 27: each solver's roofline instead)",
                       None, ">="),
    "roofline_fem": ("FEM compiled step, T1 quad1: CPU time / roofline (bytes moved per step / triad) [x]", 2.0, "<="),
    "roofline_pm": ("PM step, T1 800 particles: CPU time / roofline (bytes moved per step / triad) [x]", 2.0, "<="),
    "sweep_timed": ("full studies run all on 2 cores, timed end to end from an empty run cache (`--sweep`, "
                    "sweep.csv) [min, wall time]", 30.0, "<="),
    "sweep": ("full studies run all on 2 cores [min]: the run times the studies' tables record / 2 (an estimate, "
              "not timed here; `--sweep` times it end to end)", 30.0, "<="),
}

RATE_TARGETS = (("elastic_rate", "elastic", 1.0), ("elastic_rate_beta4", "elastic", 4.0),   # TARGETS key, block
                ("plastic_rate", "elastoplastic", 1.0), ("concrete_rate", "softening", 1.0))  # material, beta


def targets_table(df: pd.DataFrame, t1: dict | None, big: dict | None, ratio: pd.DataFrame | None = None,
                  sweep: dict | None = None, roof: pd.DataFrame | None = None, timed: dict | None = None
                  ) -> pd.DataFrame:
    """Measured against target, per kernel layout where the measure depends on it; `measured` in the
    target's unit (CPU time for times and rates; the timed sweep's wall time), `wall` the same figure in
    wall time (NaN where none); `timed` the row of a full sweep timed by `--sweep` (sweep.csv)."""
    rows = []
    big_rows = df["particles"] >= LARGE
    large = df[big_rows] if big_rows.any() else df[df["particles"] == df["particles"].max()]   # tiny test runs

    def add(key, value, kernel="-", note="", wall=np.nan, judged=True):
        measure, target, op = TARGETS[key]
        if target is None or not judged:
            rows.append({"measure": measure, "kernel": kernel, "measured": value, "wall": wall, "target": "none",
                         "met": "no target", "particles": note})
            return
        ok = (value >= target) if op == ">=" else (value <= target)
        rows.append({"measure": measure, "kernel": kernel, "measured": value, "wall": wall, "target": f"{op} {target:g}",
                     "met": bool(ok) if np.isfinite(value) else False, "particles": note})
    large = large.assign(beta=large["beta"].fillna(1.0) if "beta" in large else 1.0)   # kernel_rate: the default 1
    for kernel, g in large.groupby("kernel", sort=False):
        one = g[g["threads"] == 1]
        n = f"{int(g['particles'].max())}"
        for key, mat, beta in RATE_TARGETS:
            v = one.loc[(one["material"] == mat) & (one["beta"] == beta), ["bond_updates_per_s", "bond_updates_per_wall_s"]]
            if len(v):
                add(key, float(v["bond_updates_per_s"].min()), kernel, n, float(v["bond_updates_per_wall_s"].min()))
        v = one.loc[one["material"] == "elastic", "bytes_per_bond"].dropna()
        if len(v):      # the kernel_rate rows (the per-stencil series give bytes moved instead)
            add("elastic_bytes", float(v.max()), kernel, n)
        v = g.loc[(g["material"] == "elastic") & (g["threads"] == 2), "speedup_2_threads"]
        if len(v):
            add("two_threads", float(v.min()), kernel, n)
    if t1 is not None:
        add("t1_warm", t1["total_s"], t1["kernel"], "800", t1["total_wall_s"])
        add("t1_fresh", t1["process_warm_cache_s"], t1["kernel"], "800", t1["process_warm_cache_wall_s"])
    if big is not None:
        add("big_setup", big["setup_s"], big["kernel"], str(big["particles"]), big["setup_wall_s"])
        add("big_memory", big["peak_rss_mb"], big["kernel"], str(big["particles"]))
    if ratio is not None:
        add("equal_accuracy", equal_accuracy_speedup(ratio), "-", "T1", equal_accuracy_speedup(ratio, "fem_over_pm_wall"))
    if roof is not None:                          # the worst case of each solver (`fem.roofline`)
        for solver, g in roof.groupby("solver", sort=False):
            r = g.loc[g["over_roofline"].idxmax()]
            add(f"roofline_{solver}", float(r["over_roofline"]), "-", f"{r['case']}, {r['size']}")
    if timed is not None:
        ok = "" if timed["exit_code"] == 0 else f", FAILED (exit code {timed['exit_code']})"
        add("sweep_timed", timed["wall_min"] if timed["exit_code"] == 0 else np.nan, "-",
            f"{timed['jobs']} jobs, {timed['cpu_min']:.1f} min CPU, code {timed.get('code', 'unknown')}{ok}",
            timed["wall_min"])
    if sweep is not None and sweep["runs"]:
        add("sweep", sweep["two_jobs_min"], "-", f"{sweep['runs']} runs" + ("" if timed is None else
            ": not judged, the timed sweep is"), judged=timed is None)
    return pd.DataFrame(rows)


STENCIL_TARGETS = {(m, b): TARGETS[k][1] for k, m, b in RATE_TARGETS}     # the generated kernel's, per series


def stencil_report(df: pd.DataFrame, triad: dict, out: Path, command: str) -> pd.DataFrame:
    """The per-stencil kernel series (`kernels.stencil_rates` rows): each row's bandwidth share (bytes moved
    per bond x rate over the 1-thread STREAM triad per CPU-second) and, for the generated kernel, its
    target; writes out/stencil.csv/.md and out/stencil_README.md (its finding first, numbers from the table;
    `--stencil` and the full run's `kernels.DEFAULT_SERIES` alike)."""
    df = df.copy()
    bw = triad[1]["cpu_GBps"]
    df["bandwidth_fraction"] = df["bond_updates_per_s"] * df["bytes_moved_per_bond"] / (bw * 1e9)
    df["target"] = [STENCIL_TARGETS.get((m, b), np.nan) if k == "generated" else np.nan
                    for k, m, b in zip(df["kernel"], df["material"], df["beta"])]
    df["met"] = [("yes" if r >= t else "no") if t == t else "-" for r, t in zip(df["bond_updates_per_s"], df["target"])]
    _write_table(df, out / "stencil")
    keys = ["material", "beta", "particles"]
    gen = df[df["kernel"] == "generated"].set_index(keys)
    ratio = {k: gen["bond_updates_per_s"] / df[df["kernel"] == k].set_index(keys)["bond_updates_per_s"]
             for k in ("structured", "bond_list")}
    rates = "; ".join(f"{m} {g['bond_updates_per_s'].min():.3g} to {g['bond_updates_per_s'].max():.3g}"
                      for m, g in gen.groupby(level="material", sort=False))
    met = int((gen["met"] == "yes").sum())
    loads = sorted(set(df["load_before"]) | set(df["load_after"]))
    text = ["# Generated per-stencil kernels (1 thread)", "",
            f"The generated kernel ran {ratio['structured'].min():.2f} to {ratio['structured'].max():.2f} times the "
            f"structured kernel's rate and {ratio['bond_list'].min():.2f} to {ratio['bond_list'].max():.2f} times the "
            f"bond list's in CPU time ({rates} bond updates per CPU-second) and met {met} of its "
            f"{int(gen['target'].notna().sum())} targets. The machine was {machine_state([x.split() for x in loads])}; "
            f"load averages {', '.join(loads)}. Under load CPU times are inflated by the shared caches and memory, "
            "wall times more so.", "",
            f"`{command}`; STREAM triad {bw:.2f} GB/s per CPU-second on 1 thread "
            f"({triad[1]['wall_GBps']:.2f} GB/s wall). Medians over the interleaved rounds of each row; a law with "
            "state starts every call from its virgin state.", "",
            "| kernel | material | beta | offsets | particles | bonds | bond updates per CPU-s | per wall s | "
            "B moved/bond | bandwidth share | target | met |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in df.to_dict("records"):
        text.append(f"| {r['kernel']} | {r['material']} | {r['beta']:g} | {r['offsets']} | {r['particles']} | "
                    f"{r['bonds']} | {r['bond_updates_per_s']:.3g} | {r['bond_updates_per_wall_s']:.3g} | "
                    f"{r['bytes_moved_per_bond']:.1f} | {r['bandwidth_fraction']:.2f} | "
                    f"{'' if r['target'] != r['target'] else format(r['target'], '.3g')} | {r['met']} |")
    atomic_write_text(out / "stencil_README.md", "\n".join(text) + "\n")
    return df


def _write_table(df: pd.DataFrame, stem: Path) -> None:
    """stem.csv (full precision) and stem.md (4 significant digits), each written atomically."""
    cols = list(df.columns)
    fmt = lambda v: f"{v:.4g}" if isinstance(v, float) else str(v)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in df.itertuples(index=False)]
    atomic_write_text(stem.with_suffix(".csv"), df.to_csv(index=False))
    atomic_write_text(stem.with_suffix(".md"), "\n".join(lines) + "\n")


def _figure(df: pd.DataFrame, path: Path) -> None:
    """One panel per spring law (shared axes): the two kernels in two colours, 1 and 2 threads as solid
    and dashed lines; the legend below the panels, off the data."""
    from studies.engine.report import plt, save_figure  # imported here: the fresh-process runs need no matplotlib
    laws = list(dict.fromkeys(df["material"]))
    fig, axes = plt.subplots(1, len(laws), figsize=(3.6 * len(laws), 3.9), sharex=True, sharey=True, squeeze=False)
    colours = {k: f"C{i}" for i, k in enumerate(dict.fromkeys(df["kernel"]))}
    for ax, law in zip(axes[0], laws):
        for (kernel, threads), g in df[df["material"] == law].groupby(["kernel", "threads"]):
            ax.loglog(g["particles"], g["bond_updates_per_s"], "o-" if threads == 1 else "s--", color=colours[kernel],
                      ms=4, label=f"{kernel}, {threads} thread{'s' if threads > 1 else ''}")
        if law == "elastic":
            ax.axhline(TARGETS["elastic_rate"][1], ls=":", c="gray", lw=0.8, label="target elastic 2.5e8/s")
        ax.set_title(f"{law} springs", fontsize=9)
        ax.set_xlabel("particles")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("bond updates per second [1/s]")
    handles = {l: h for ax in axes[0] for h, l in zip(*ax.get_legend_handles_labels())}
    fig.legend(handles.values(), handles.keys(), loc="lower center", ncol=len(handles), fontsize=8)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    save_figure(fig, path)


def _met(met) -> str:
    """A target's verdict as the README states it: yes / no, or the row's own word (e.g. "no target")."""
    return met if isinstance(met, str) else ("yes" if met else "no")


def opening(targets: pd.DataFrame, state: str) -> str:
    """The README's first paragraph: how many judged targets the run met, which it missed (measured against
    target, from targets.csv) and whether the machine was quiet; at most three sentences."""
    met = [str(m) in ("True", "yes") for m in targets["met"]]
    judged = [str(m) not in ("no target",) for m in targets["met"]]
    name = lambda m: m.split(" [")[0].split(", >=")[0].split(" (")[0]
    missed = [f"{name(r['measure'])} ({r['kernel']}) {float(r['measured']):.3g} against {r['target']}"
              for (_, r), ok, j in zip(targets.iterrows(), met, judged) if j and not ok]
    return (f"This run met {sum(met)} of its {sum(judged)} judged targets; the machine was {state}. "
            + (f"Missed: {'; '.join(missed)}." if missed else "Every judged target is met."))


def _readme(df: pd.DataFrame, targets: pd.DataFrame, eq, refs, ratio, triad: dict, t1: dict | None,
            big: dict | None, load: tuple[list[str], list[str]], path: Path, command: str = "python -m studies.bench",
            code: str = "unknown", sweep: dict | None = None, fem_lines: list[str] | None = None,
            timed: dict | None = None) -> None:
    fmt = lambda v: f"{v:.3g}" if isinstance(v, float) else str(v)
    one, two = triad[1], triad[2]
    text = [
        "# Performance", "", opening(targets, machine_state(list(load))), "",
        f"Run as `{command}` on code {code}. Load average (1, 5, 15 min) before the run: {' '.join(load[0])}; after "
        f"it: {' '.join(load[1])}: the machine was {machine_state(list(load))} (wall times and the two-thread "
        "speed-up mean something only on a quiet machine). "
        "Every time is a median over at least five interleaved repeats, in CPU time (process time; thread "
        "time for the one-thread kernel calls; a child process's user + system time) with the wall time "
        "beside it; rates are per CPU-second. STREAM triad in the same run: "
        f"{one['cpu_GBps']:.2f} GB/s per CPU-second on one thread ({one['wall_GBps']:.2f} per wall second), "
        f"{two['cpu_GBps']:.2f} on two ({two['wall_GBps']:.2f} per wall second).", "",
        "## Measured against target (targets.csv)", "",
        "| measure | kernel | particles | measured | wall time | target | met |", "|---|---|---|---|---|---|---|",
    ]
    text += [f"| {r['measure']} | {r['kernel']} | {r['particles']} | {fmt(r['measured'])} | {fmt(r['wall'])} | "
             f"{r['target']} | {_met(r['met'])} |" for _, r in targets.iterrows()]
    text += ["", "## Bond kernel (table.csv)", "",
             "Structured: the bonds as fixed lattice offsets (`particle/pm/grid.py`, `particle/pm/grid_kernel.py`); "
             "bond list: index arrays per bond (`particle/pm/kernels.py`). `bytes_per_bond` is the model data a step "
             "reads per bond; `bytes_moved_per_bond` adds the spring state (read and written), scratch buffers "
             "(written and read) and the particles' U and F; `bandwidth_fraction` = rate x bytes moved / triad, "
             "both per CPU-second (on two threads per CPU-second of both).", "",
             "| kernel | material | threads | particles | bond updates per CPU-s | per wall s | B/bond model | "
             "B/bond moved | of triad | 2 threads (wall) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for _, r in df.iterrows():
        text.append(f"| {r['kernel']} | {r['material']} | {r['threads']} | {r['particles']} | {r['bond_updates_per_s']:.3g} "
                    f"| {r['bond_updates_per_wall_s']:.3g} | {r['bytes_per_bond']:.1f} | {r['bytes_moved_per_bond']:.1f} "
                    f"| {100 * r['bandwidth_fraction']:.0f} % | {r['speedup_2_threads']:.2f}x |")
    if t1 is not None:
        text += ["", "## T1, 800 particles, 40 ms, every output file", "",
                 f"- Median total in a warm process ({t1['kernel']} kernel, {t1['repeats']} runs): {t1['total_s']:.3f} s "
                 f"CPU, {t1['total_wall_s']:.3f} s wall ({t1['steps']} steps; the summary's set-up "
                 f"{t1['setup_wall_s']:.3f} s and time loop {t1['loop_wall_s']:.3f} s, wall time); writing "
                 f"the history and the VTU frames {100 * t1['writing_share']:.1f} % of the wall time, with the probe "
                 f"records {100 * t1['output_share']:.1f} %.",
                 f"- A fresh process, interpreter start and imports included: {t1['process_warm_cache_s']:.2f} s CPU "
                 f"({t1['process_warm_cache_wall_s']:.2f} s wall) with numba's on-disk cache warm (median of five), "
                 f"{t1['process_cold_cache_s']:.1f} s CPU ({t1['process_cold_cache_wall_s']:.1f} s wall) with an "
                 "empty one (once: the compile)."]
    if big is not None:
        text += ["", f"A {big['particles']}-particle elastic block ({big['bonds']} bonds, {big['kernel']} kernel), "
                 f"medians of {big['repeats']} fresh processes: set-up {big['setup_s']:.1f} s CPU, "
                 f"{big['setup_wall_s']:.1f} s wall (the model {big['model_s']:.1f} s CPU, its stable time "
                 f"step {big['time_step_s']:.2f} s CPU: {big['time_step_path']}), {big['steps']} steps in "
                 f"{big['run_s']:.2f} s CPU ({big['run_wall_s']:.2f} s wall), peak resident memory "
                 f"{big['peak_rss_mb']:.0f} MB."]
    if timed is not None:
        text += ["", f"The full sweep timed end to end by `python -m studies.bench --sweep` (sweep.csv, sweep_README.md, "
                 f"a run of its own before this one): `{timed['command']}` from an empty run cache, "
                 f"{timed['wall_min']:.1f} min wall and {timed['cpu_min']:.1f} min CPU, exit code {timed['exit_code']}, "
                 f"code {timed.get('code', 'unknown')}, load averages {timed['load_before']} before and "
                 f"{timed['load_after']} after."]
    if sweep is not None and sweep["runs"]:
        text += ["", f"The full `python -m studies run all` sweep is not timed by this run (`python -m studies.bench "
                 "--sweep` times it end to end from an empty run cache, into sweep_README.md). The studies' own "
                 f"tables record {sweep['runs']} runs of {sweep['sum_s'] / 3600:.2f} h in all "
                 f"({len(sweep['tables'])} tables, each timed by its study's last run on the code of that day): "
                 f"{sweep['two_jobs_min']:.0f} min on 2 cores at perfect balance. A run that two studies share is "
                 "counted in each, so this may overstate the sweep, by at most 2x if every run were shared; the "
                 "FEM reference meshes without a table row are not counted."]
    if ratio is not None:
        text += ["", "## T1 at equal accuracy (first peak of the load point, to 12 ms)", "",
                 "Every run in a fresh process after a warm-up run, five interleaved rounds of all runs (medians); "
                 "CPU and wall time around the whole simulate call, the set-up counted once for every solver; the "
                 "cheapest run and the ratios in CPU time. Reference: the converged FEM "
                 "(equal_accuracy_reference.csv):", ""]
        for _, r in refs.iterrows():
            text.append(f"- {r['case']}: {r['reference']}, peak {r['peak_mm']:.4f} mm, numerical uncertainty "
                        f"{r['uncertainty_pct']:.3g} % ({r['uncertainty_rule']}, quad2 h = {r['grids_mm']} mm)"
                        + (f"; the Timoshenko series gives {r['series_peak_mm']:.4f} mm, the converged 2D continuum "
                           f"differs from the beam theory by {r['reference_minus_series_pct']:+.3f} % (model form)"
                           if np.isfinite(r["series_peak_mm"]) else ""))
        either = ratio[ratio["pm_variant"] == "either"]
        pm_reached = either[either["judged"] & either["reached_by"].isin(("both", "PM only"))]
        one = either[either["reached_by"].isin(("PM only", "FEM only"))]
        text += ["", "**FEM / PM CPU time at equal accuracy, per judged tolerance the PM reaches: "
                 + "; ".join(f"{r['case']} {r['tolerance_pct']:g} % {r['fem_over_pm']:.2f}x" for _, r in pm_reached.iterrows())
                 + "** (reported, no target: issue 27 retired 'PM >= 5x the FEM')."
                 + (" Reached by one method only: " + "; ".join(f"{r['case']} {r['tolerance_pct']:g} % ({r['reached_by']})"
                                                               for _, r in one.iterrows()) + "." if len(one) else
                    " Every tolerance is reached by both methods or by neither.")]
        text += ["", "Cheapest run of each method within each tolerance, the particle method printed or corrected, any "
                 "D (equal_accuracy_ratio.csv; `judged` only above 3 x the reference's uncertainty):", "",
                 "| case | tolerance [%] | cheapest PM | PM [s CPU] | cheapest FEM | FEM [s CPU] | FEM / PM | "
                 "FEM / PM wall | reached by |",
                 "|---|--:|---|--:|---|--:|--:|--:|---|"]
        text += [f"| {r['case']} | {r['tolerance_pct']:g} | {r['cheapest_pm']} | {fmt(r['pm_s'])} | "
                 f"{r['cheapest_fem']} | {fmt(r['fem_s'])} | {fmt(r['fem_over_pm'])} | {fmt(r['fem_over_pm_wall'])} | "
                 f"{r['reached_by']}{'' if r['judged'] else ' (not judged)'} |" for _, r in either.iterrows()]
        text += ["", "All runs (equal_accuracy.csv; error against the reference, and for the elastic case against "
                 "the series):", ""]
        for _, r in eq.iterrows():
            text.append(f"- {r['case']} {r['method']} {r['variant']} {r['element']} D = {1e3 * r['spacing_m']:g} mm: "
                        f"peak {r['peak_mm']:.4f} mm ({r['error_pct']:+.3f} %"
                        + (f"; {r['series_error_pct']:+.3f} % against the series" if np.isfinite(r["series_error_pct"])
                           else "") + f"), {r['cpu_s']:.2f} s CPU, {r['wall_s']:.2f} s wall, {r['steps']} steps")
    if fem_lines:
        text += [""] + fem_lines
    text += ["", "Tables: targets, table (kernel), equal_accuracy, equal_accuracy_reference, equal_accuracy_ratio, "
             "fem_step, roofline, as .csv and .md; runs.json; figures throughput.png, fem_step.png.",
             "Regenerate: `python -m studies.bench` (`--quick`, `--sizes`, `--big`, `--no-accuracy`, `--no-t1`, "
             "`--no-fem`; the FEM step and rooflines alone: `python -m studies.bench.fem`)."]
    atomic_write_text(path, "\n".join(text) + "\n")
