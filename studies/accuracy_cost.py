"""What accuracy costs: error against the converged reference versus wall time and peak memory.

Particle method (several N and beta), DEM and the FEM reference (several elements and meshes), all
timed in the same sweep, each case in a fresh process after a warm-up (compiled kernels loaded), as
many at once as the sweep's --jobs (one a core), so that time (set-up + time loop) and peak memory
(max RSS of that process) are comparable.
Elastic T1: reference = Timoshenko series, error = max(|peak error|, |period error|).
Elasto-plastic T1 (T2 scene): reference = the finest FEM, error = max(|peak error|, |residual error| / reference peak).
The particle method runs as printed (shear term G/2 on the beta = 1 lattice) and corrected (`solver.shear_factor = 2`).
Cost = set-up + time loop, the set-up counted once (`common.run_cost_s`).
"""
from __future__ import annotations

import os
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from .engine import steel_beam as beam
from .engine.cases import SCENES, Case, CaseResult, Results
from .engine.gci import verdict
from .engine.report import fmt, save, write_readme, write_table

NAME = "accuracy_cost"
TITLE = "Accuracy against cost: error versus wall time and peak memory"
INDEX = 90                      # position in the reports index
ISOLATED = True
MARKERS = {"PM": "o", "PM corrected": "D", "DEM": "s", "FEM": "^"}


def _sweep(quick: bool, scene: str) -> list[Case]:
    elastic = scene == beam.ELASTIC
    if quick:
        pm = [(n, 1) for n in (200, 800)] + [(n, 4) for n in (200, 800)] * elastic
        dem = (200, 800) if elastic else (200,)
        fem = [("quad1", 0.04)]
    else:
        pm = [(n, 1) for n in (200, 800, 3200, 12800)] + [(n, 4) for n in (200, 800, 3200)]
        dem = (200, 800, 3200)
        fem = [("quad1", s) for s in (0.04, 0.02, 0.01)] + [("quad2", s) for s in (0.04, 0.02)] + [("quad2", 0.01)] * elastic
    out = [beam.pm_case(n, b, scene=scene) for n, b in pm]
    out += [beam.pm_case(n, scene=scene, shear_factor=2.0) for n, b in pm if b == 1]
    out += [beam.pm_case(n, method="dem", scene=scene) for n in dem]
    out += [beam.fem_case(s, e, scene=scene) for e, s in fem]
    ref = beam.fem_reference(quick, scene)
    return out if elastic or ref in out else out + [ref]


def cases(quick: bool) -> list[Case]:
    out = _sweep(quick, beam.ELASTIC)
    return out + (_sweep(quick, beam.PLASTIC) if (SCENES / beam.PLASTIC).is_file() else [])


def _method(r: CaseResult) -> str:
    """'PM', 'PM corrected' (shear_factor = 2), 'DEM' or 'FEM'."""
    m = r.case.meta
    return m["method"] + (" corrected" if m.get("variant") == "corrected" else "")


def _label(r: CaseResult) -> str:
    m = r.case.meta
    if m["method"] == "FEM":
        return f"FEM {m['element']} h = {fmt(m['h_mm'])} mm"
    return f"{_method(r)} N = {m['N']}" + (f" beta = {m['beta']}" if m["method"] == "PM" else "")


def _dofs(r: CaseResult) -> int:
    return int(r.summary["counts"]["dofs"])


def pareto(cost: np.ndarray, err: np.ndarray) -> np.ndarray:
    """True where no other point is at most as costly and strictly more accurate (or cheaper and as accurate)."""
    order = np.lexsort((err, cost))
    on = np.zeros(len(cost), bool)
    best = np.inf
    for i in order:
        if err[i] < best:
            on[i], best = True, err[i]
    return on


def _table(res: list[CaseResult], elastic: bool, ref_case: Case) -> pd.DataFrame:
    rows = []
    if elastic:
        ref = beam.series(res[0].scene)["Timoshenko"].m
    else:
        fem = next(r for r in res if r.case == ref_case)
        ref, (u_ref, _, _) = beam.measure(*beam.deflection(fem)), beam.free_vibration(fem)
        res = [r for r in res if r is not fem]
    for r in res:
        m = beam.measure(*beam.deflection(r))
        row = {"method": _method(r), "case": _label(r), "dofs": _dofs(r),
               "peak err [%]": beam.pct(m.peak, ref.peak)}
        if elastic:
            row["period err [%]"] = beam.pct(m.period, ref.period)
        else:
            row["residual err [% of peak]"] = 100 * (beam.free_vibration(r)[0] - u_ref) / ref.peak
        row["error [%]"] = max(abs(row[k]) for k in row if k.endswith("err [%]") or k.startswith("residual err"))
        rows.append(row | {"time [s]": r.cost_s, "peak memory [MB]": float(r.summary["peak_memory_mb"])})
    df = pd.DataFrame(rows)
    df["Pareto (time)"] = pareto(df["time [s]"].to_numpy(), df["error [%]"].to_numpy())
    df["Pareto (memory)"] = pareto(df["peak memory [MB]"].to_numpy(), df["error [%]"].to_numpy())
    return df


def _figure(df: pd.DataFrame, path: Path, title: str) -> None:
    """Error against wall time and against peak memory above the leanest run (the interpreter and its
    libraries are most of a small run's memory); only the Pareto front's runs are labelled, staggered
    so that labels do not overlap (every run is in the table)."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8))
    base = float(df["peak memory [MB]"].min())
    cost_of = {"time [s]": df["time [s]"], "peak memory [MB]": df["peak memory [MB]"] - base}
    xlabels = {"time [s]": "wall time, set-up + run [s]",
               "peak memory [MB]": f"peak memory above the leanest run ({base:.0f} MB) [MB]"}
    for ax, cost, front in zip(axes, ("time [s]", "peak memory [MB]"), ("Pareto (time)", "Pareto (memory)")):
        x = cost_of[cost]
        for method, sub in df.groupby("method", sort=False):
            ax.plot(x[sub.index], sub["error [%]"], MARKERS.get(method, "x"), ms=7, label=method)
        f = df[df[front]].assign(x=x).sort_values("x")
        ax.step(f["x"], f["error [%]"], "k-", where="post", lw=1, label="Pareto front")
        for k, (_, r) in enumerate(f.iterrows()):
            ax.annotate(r["case"], (r["x"], r["error [%]"]), fontsize=6.5, xytext=(8, (12, -14, 26, -28)[k % 4]),
                        textcoords="offset points", arrowprops=dict(arrowstyle="-", lw=0.4, color="0.5"))
        ax.set(title=f"{title}: {'time' if cost == 'time [s]' else 'memory'}", xlabel=xlabels[cost],
               ylabel="error [%]", yscale="log", xscale="log" if cost == "time [s]" else "linear")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8, loc="upper right")
    fig.text(0.5, 0.005, "labelled: the runs on the Pareto front; every run with its numbers in the table", ha="center",
             fontsize=7)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    save(fig, path)


def _model_form(df: pd.DataFrame) -> str:
    """The FEM's peak error against the series on its quad2 meshes, coarse to fine: where it settles is the
    2D continuum's difference from the beam theory (model form), not discretisation error."""
    q2 = df[df["case"].str.startswith("FEM quad2")].sort_values("dofs")
    if len(q2) < 2:
        return ""
    errs = " / ".join(f"{fmt(v)}" for v in q2["peak err [%]"])
    return (f"Against the Timoshenko series the FEM's peak error settles at {fmt(q2['peak err [%]'].iloc[-1])} % "
            f"(quad2, {len(q2)} meshes, coarse to fine: {errs} %): the plane-stress continuum differs from the "
            "beam theory there. That is model form, not discretisation error, and it is in every 2D model's error "
            "against the series, so an elastic error below about that size does not measure convergence; the "
            "benchmark judges against the converged FEM instead.")


def _fem_uncertainty(res: list[CaseResult]) -> str:
    """The numerical uncertainty of the finest quad2 FEM's first peak, from the quad2 meshes (`gci.verdict`:
    the GCI on three grids in the asymptotic range, else 3 x the spread)."""
    q2 = sorted((r for r in res if r.case.meta["method"] == "FEM" and r.case.meta["element"] == "quad2"),
                key=lambda r: -r.case.meta["h_mm"])
    if len(q2) < 2:
        return ""
    h = [r.case.meta["h_mm"] for r in q2]
    v = verdict(h, [beam.measure(*beam.deflection(r)).peak for r in q2])
    return (f"the first peak of FEM quad2 h = {fmt(h[-1])} mm carries a numerical uncertainty of "
            f"{fmt(v['uncertainty [%]'])} % ({v['uncertainty rule']}, quad2 h = {' / '.join(fmt(x) for x in h)} mm).")


def _sentence(df: pd.DataFrame, what: str) -> str:
    front = df[df["Pareto (time)"]].sort_values("time [s]")
    within = df[df["error [%]"] < 1.0].sort_values("time [s]")
    text = (f"{what}: the time Pareto front is " + ", ".join(f"{c} ({fmt(e)} % in {fmt(t)} s)" for c, e, t in
                                                              zip(front["case"], front["error [%]"], front["time [s]"])))
    if len(within):
        w = within.iloc[0]
        text += f"; the cheapest run within 1 % is {w['case']} ({fmt(w['time [s]'])} s, {fmt(w['peak memory [MB]'])} MB)"
    best = {m: sub.sort_values("error [%]").iloc[0] for m, sub in df.groupby("method", sort=False)}
    return text + "; the most accurate run of each method: " + ", ".join(
        f"{b['case']} {fmt(b['error [%]'])} % in {fmt(b['time [s]'])} s" for b in best.values()) + "."


def report(results: Results, out: Path, quick: bool) -> None:
    tables, figures, parts, notes = [], [], [], []
    for scene, tag, what in ((beam.ELASTIC, "", "Elastic T1 (against the Timoshenko series)"),
                             (beam.PLASTIC, "_j2", "Elasto-plastic T1 (against the finest FEM)")):
        ref_case = beam.fem_reference(quick, scene)
        res = [results[c.name] for c in cases(quick) if c.scene == scene and results[c.name] is not None]
        if not res or (scene == beam.PLASTIC and results.get(ref_case.name) is None):
            notes.append(f"{what}: not run (scene or FEM reference missing).")
            continue
        df = _table(res, scene == beam.ELASTIC, ref_case)
        write_table(df, out, "table" + tag)
        _figure(df, out / f"fig_accuracy_cost{tag}.png", what)
        tables.append("table" + tag)
        figures.append(f"fig_accuracy_cost{tag}.png")
        parts.append(_sentence(df, what))
        if scene == beam.PLASTIC:
            notes.append(f"The elasto-plastic reference is FEM {ref_case.meta['element']} h = {fmt(ref_case.meta['h_mm'])} mm.")
        unc = _fem_uncertainty(res)
        notes += [n for n in (_model_form(df) if scene == beam.ELASTIC else "",
                              f"{what.split(' (')[0]}: {unc}" if unc else "") if n]
    base = min(float(results[c.name].summary["peak_memory_mb"]) for c in cases(quick) if results[c.name] is not None)
    at_once = max(r.side_by_side for r in results.values() if r is not None)
    how = ("serially (no parallel jobs)" if at_once == 1 else
           f"up to {at_once} at once (the sweep's --jobs {at_once}, each process on a core of its own when the "
           "cores suffice; contention for memory and caches can inflate the times; `--jobs 1` times one case at "
           "a time)")
    notes += [f"Timing: every case ran in its own fresh process after a warm-up step, {how}; "
              "time = the run's `wall_time_s` (set-up + time loop + finish, alike for every solver). The machine "
              "may be shared, so times are indicative.",
              "PM corrected = `solver.shear_factor = 2` (the lattice's shear modulus equal to the material G); "
              "PM = as printed.",
              f"Peak memory is the max RSS of that process, interpreter and libraries included (smallest: {fmt(base)} MB).",
              "The particle method against the FEM at equal accuracy (the issue's measure: the first peak to 12 ms, each "
              "run in a fresh process, judged against the converged FEM with its GCI) is the benchmark's, "
              "`python -m studies.bench`: reports/performance/README.md.",
              "Load average of the machine when this report was written: {:.1f} (1 min) and {:.1f} (15 min) on {} cores; "
              "above the core count, times are inflated by contention.".format(*os.getloadavg()[::2], os.cpu_count())]
    missing = [c.name for c in cases(quick) if results[c.name] is None]
    if missing:
        notes.append("Not run here (optional, see the log): " + ", ".join(missing) + ".")
    write_readme(out, NAME, TITLE, " ".join(parts), quick, tables=tables, figures=figures, notes=notes, summary=summary(out))


def summary(out: Path) -> str:
    """The README's opening, from the committed tables `table` (elastic T1) and `table_j2` (elasto-plastic)."""
    el, j2 = pd.read_csv(out / "table.csv"), pd.read_csv(out / "table_j2.csv")

    def cheapest(df):
        ok = df[df["error [%]"].abs() < 1.0].sort_values("time [s]")
        return ok.iloc[0] if len(ok) else None

    a, b = cheapest(el), cheapest(j2[j2["method"] != "FEM"])
    best = el.loc[el["error [%]"].abs().idxmin()]
    first = (f"Elastic T1: the cheapest run within 1 % of the Timoshenko series is {a['case']} ({fmt(a['time [s]'])} s, "
             f"{fmt(abs(a['error [%]']))} %), the most accurate {best['case']} ({fmt(abs(best['error [%]']))} % in "
             f"{fmt(best['time [s]'])} s)." if a is not None else "Elastic T1: no run is within 1 % of the series.")
    second = (f"Elasto-plastic T1: the cheapest particle run within 1 % of the finest FEM is {b['case']} "
              f"({fmt(b['time [s]'])} s, {fmt(abs(b['error [%]']))} %)." if b is not None else
              "Elasto-plastic T1: no particle run is within 1 % of the finest FEM.")
    return f"{first} {second} Every run's error, time and memory, and the Pareto fronts, are in the tables below."
