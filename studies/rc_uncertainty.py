"""The paper's unstated T4 inputs as uncertainty: Sobol indices, distributions, comparison table.

Eight inputs the paper does not state (or states ambiguously) get a documented range (`INPUTS`) and are
sampled with SALib's Saltelli scheme on a scrambled Sobol sequence (first-order and total indices,
no second order: N (k + 2) runs). Every run of that design is a draw from the joint input distribution
(the A, B and AB_i rows all have the sampled marginals), so the same runs give the output
distributions and each paper value's percentile on them. Runs are cut at T_END = 30 ms (the peak is
at 7-8 ms, A's cracking at 12 ms in the paper; the residual strain is the mean over the last free
period), which halves the cost of the 60 ms scene; the baseline at 60 ms checks that choice.
Numerical uncertainty of the baseline: 600 against 2400 particles, dt against dt / 2.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from . import rc_beam
from .engine.cases import Case, Results, require_scene
from .engine.report import fmt, save, save_figure, write_contradictions, write_readme, write_table

NAME = "rc_uncertainty"
TITLE = "RC beam: the paper's unstated inputs propagated (Sobol indices, distributions, comparison)"
INDEX = 61                      # position in the reports index
SCENE = rc_beam.SCENE
T_END = 0.03
DESIGN_N = 32                       # the Saltelli design drawn: N (k + 2) = 320 rows
SOBOL_N, SAMPLES = 32, 320          # indices from the first SOBOL_N (k + 2) rows; SAMPLES rows run in all
QUICK_N = 2
SEED = 13


@dataclass(frozen=True)
class Input:
    name: str
    unit: str
    lo: float
    hi: float
    baseline: float
    source: str


INPUTS = (
    Input("cohesion c", "N/mm2", 3.0, 6.0, 4.743, "Mohr-Coulomb fit through f'c and f_t (scene default) gives 4.74; "
          "concrete cohesion is usually quoted as 0.1-0.2 f'c = 3-6"),
    Input("friction angle", "deg", 30.0, 56.0, 54.9, "the fit through f'c, f_t gives 54.9; 30-45 deg is the usual "
          "range for concrete friction, 37 deg a common choice"),
    Input("residual cohesion / c", "-", 0.0, 1.0, 1.0, "unstated: from full loss (0) to kept (1, scene default)"),
    Input("bar row (< 0.5: 2nd, 30 mm; else 3rd, 50 mm)", "-", 0.0, 1.0, 0.25,
          "depth not given; 23 mm clear cover (2nd row) to ordinary 40 mm to the bar centre (between 2nd and 3rd)"),
    Input("sigma_y^T of the composite", "N/mm2", 31.0, 33.7, 31.0, "Table 1 prints 31; eq. 12b with the scene's "
          "bar area gives 33.7"),
    Input("softening modulus", "N/mm2", 50.0, 200.0, 100.0, "Table 1 gives 100 without the strain measure; "
          "a factor 2 either way (crack band over 1-4 particle sizes)"),
    Input("load patch width (full beam)", "mm", 20.0, 200.0, 40.0, "the paper draws a point load; drop-weight "
          "strikers and bearing plates are 20-200 mm wide"),
    Input("concrete density", "kg/m3", 2300.0, 2500.0, 2500.0, "not given: plain (2300) to reinforced (2500) concrete"),
)

OUTPUTS = ("peak [mm]", "time of peak [ms]", "B residual strain [micro]", "A peak compression [N/mm2]",
           "A cracks at [ms]", "B yields at [ms]", "hinge from midspan [mm]")


def problem() -> dict:
    return {"num_vars": len(INPUTS), "names": [i.name for i in INPUTS], "bounds": [[i.lo, i.hi] for i in INPUTS]}


def design(quick: bool) -> np.ndarray:
    """The rows run: a prefix of the Saltelli sample (first-order and total indices, N (k + 2) rows). The
    Sobol sequence is drawn in order, so the first n (k + 2) rows of the N = DESIGN_N design are the
    whole design for N = n (tested); the rows beyond SOBOL_N (k + 2) serve the distributions only."""
    from SALib.sample import sobol
    if quick:
        return sobol.sample(problem(), QUICK_N, calc_second_order=False, seed=SEED)
    return sobol.sample(problem(), DESIGN_N, calc_second_order=False, seed=SEED)[:SAMPLES]


def sobol_n(quick: bool) -> int:
    return QUICK_N if quick else SOBOL_N


def overrides(x: np.ndarray) -> tuple[str, ...]:
    """Scene overrides of one sample (SI), with the bar probes on the row that holds the bars."""
    c, phi, res, row, fy, es, width, rho = (float(v) for v in x)
    third = row >= 0.5
    ov = [f"materials.concrete.cohesion={c * 1e6:.6g}", f"materials.concrete.friction_angle={phi:.6g}",
          f"materials.concrete.residual_cohesion={res * c * 1e6:.6g}", f"materials.composite.tensile_yield={fy * 1e6:.6g}",
          f"materials.concrete.softening_modulus={es * 1e6:.6g}", f"materials.concrete.density={rho:.6g}",
          f"loads.impact.select={{edge = \"top\", span = [{1.0 - width * 5e-4:.6g}, 1.0]}}"]
    return (*ov, *(rc_beam.THIRD_ROW if third else ()), *rc_beam.bar_probes(0.05 if third else 0.03),
            f"solver.t_end={T_END}")


def numerical_cases() -> list[Case]:
    """Baseline (the scene as is) at 600 and 2400 particles, at dt / 2, at 60 ms, and elastic."""
    base = (*rc_beam.bar_probes(), f"solver.t_end={T_END}")
    dt = _stable_dt()
    grid = tuple(f"bodies.{n}.spacing=0.01" for n in rc_beam.BODIES)
    spec = {"baseline": base, "baseline 2400": base + grid, "baseline dt/2": base + (f"solver.dt={dt / 2:.6g}",),
            "baseline 60 ms": base[:-1], "elastic": base + ("solver.elastic=true",),
            "elastic 2400": base + grid + ("solver.elastic=true",),
            "elastic dt/2": base + ("solver.elastic=true", f"solver.dt={dt / 2:.6g}")}
    return [Case("num_" + k.replace(" ", "_").replace("/", ""), SCENE, ov, {"variant": k}) for k, ov in spec.items()]


def _stable_dt() -> float:
    """The baseline's stable step (as the run computes it)."""
    from particle.core.scene import parse_scene
    from particle.pm.model import build_model
    from particle.pm.timestep import stable_dt
    scene = parse_scene(Case("x", SCENE).raw())
    return stable_dt(build_model(scene))[0]


def cases(quick: bool) -> list[Case]:
    require_scene(SCENE)
    out = numerical_cases()
    out += [Case(f"s{k:04d}", SCENE, overrides(x), {"variant": f"sample {k}", "x": tuple(float(v) for v in x)})
            for k, x in enumerate(design(quick))]
    return out


# ---------------------------------------------------------------- paper values and verdicts

# (quantity, paper value, reading uncertainty, kind): values read from the paper's Fig. 29-31 and text;
# "min" = the paper states a lower bound only.
PAPER = (
    ("elastic amplitude [mm]", 4.5, 0.25, "value"),
    ("peak [mm]", 6.0, 0.3, "value"),
    ("time of peak [ms]", 7.0, 0.5, "value"),
    ("A peak compression [N/mm2]", 26.0, 1.0, "value"),
    ("A time of peak [ms]", 7.0, 0.5, "value"),
    ("A cracks at [ms]", 12.0, 1.0, "value"),
    ("B yields at [ms]", 3.0, 0.5, "value"),
    ("B residual strain [micro]", 4000.0, 0.0, "min"),
)


def percentile(values: np.ndarray, v: float) -> float:
    """Share [%] of the finite samples below v (the paper value's percentile)."""
    x = values[np.isfinite(values)]
    return float(100 * np.mean(x < v)) if len(x) else float("nan")


def verdict(paper: float, up: float, kind: str, ours: float, unc: float, lo: float, hi: float) -> str:
    """consistent if the paper interval meets our baseline +- numerical uncertainty or our 5-95 % band,
    inconsistent if it meets neither, not comparable if we have no value."""
    if not math.isfinite(ours) and not (math.isfinite(lo) and math.isfinite(hi)):
        return "not comparable"
    if kind == "min":
        top = max(v for v in (ours + unc, hi) if math.isfinite(v))
        return "consistent" if top > paper else "inconsistent"
    meets = lambda a, b: math.isfinite(a) and math.isfinite(b) and a <= paper + up and b >= paper - up
    return "consistent" if meets(ours - unc, ours + unc) or meets(lo, hi) else "inconsistent"


def comparison(num: pd.DataFrame, samples: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for q, p, up, kind in PAPER:
        src = "elastic" if q.startswith("elastic") else "baseline"
        col = "peak [mm]" if q.startswith("elastic") else q
        ours = float(num.loc[src, col])
        unc = max(abs(num.loc[f"{src} 2400", col] - ours), abs(num.loc[f"{src} dt/2", col] - ours))
        vals = samples[col].to_numpy(float) if src == "baseline" else np.array([np.nan])
        finite = vals[np.isfinite(vals)]
        lo, hi = (np.percentile(finite, [5, 95]) if len(finite) else (np.nan, np.nan))
        rows.append({"quantity": q, "paper": p, "paper reading +-": up if kind == "value" else float("nan"),
                     "paper states": "at least" if kind == "min" else "about",
                     "ours (baseline)": ours, "numerical +- (grid, dt)": float(unc),
                     "band 5 %": float(lo), "band median": float(np.median(finite)) if len(finite) else float("nan"),
                     "band 95 %": float(hi), "samples with a value [%]": 100 * len(finite) / len(vals),
                     "paper percentile [%]": percentile(vals, p) if src == "baseline" else float("nan"),
                     "verdict": verdict(p, up, kind, ours, float(unc), float(lo), float(hi))})
    return pd.DataFrame(rows)


def sobol_indices(samples: pd.DataFrame, quick: bool) -> pd.DataFrame:
    """First-order S1 and total ST with 95 % confidence from SALib, per output (runs with a value only
    would break the design, so an output with any missing value is given as NaN)."""
    from SALib.analyze import sobol
    rows = []
    n_rows = sobol_n(quick) * (len(INPUTS) + 2)
    for q in OUTPUTS:
        y = samples[q].to_numpy(float)[:n_rows]
        for i, inp in enumerate(INPUTS):
            rows.append({"output": q, "input": inp.name})
        if not np.all(np.isfinite(y)) or np.ptp(y) == 0:
            for r in rows[-len(INPUTS):]:
                r |= {"S1": np.nan, "S1 conf": np.nan, "ST": np.nan, "ST conf": np.nan}
            continue
        s = sobol.analyze(problem(), y, calc_second_order=False, seed=SEED)
        for r, s1, c1, st, ct in zip(rows[-len(INPUTS):], s["S1"], s["S1_conf"], s["ST"], s["ST_conf"]):
            r |= {"S1": float(s1), "S1 conf": float(c1), "ST": float(st), "ST conf": float(ct)}
    return pd.DataFrame(rows)


def report(results: Results, out: Path, quick: bool) -> None:
    res = [r for r in results.values() if r is not None]
    num = pd.DataFrame([rc_beam.row(r) for r in res if not r.case.name.startswith("s")]).set_index("variant")
    sam = [r for r in res if r.case.name.startswith("s")]
    samples = pd.DataFrame([dict(zip([i.name for i in INPUTS], r.case.meta["x"])) | rc_beam.row(r) for r in sam])
    write_table(num.reset_index(), out, "numerical")
    write_table(samples, out, "samples")
    inputs = pd.DataFrame([{"input": i.name, "unit": i.unit, "low": i.lo, "high": i.hi, "baseline": i.baseline,
                            "basis of the range": i.source} for i in INPUTS])
    write_table(inputs, out, "inputs")
    cmp_ = comparison(num, samples)
    write_table(cmp_, out, "comparison")
    idx = sobol_indices(samples, quick)
    write_table(idx, out, "sobol")
    _distributions(samples, cmp_, out / "fig_distributions.png")
    _sobol_figure(idx, out / "fig_sobol.png")
    dist = samples[list(OUTPUTS)].describe(percentiles=[0.05, 0.5, 0.95]).T.reset_index(names="output")
    write_table(dist, out, "distributions")
    verdicts = "; ".join(f"{r['quantity']}: paper {fmt(r['paper'])}, ours {fmt(r['ours (baseline)'])} +- "
                         f"{fmt(r['numerical +- (grid, dt)'])}, band {fmt(r['band 5 %'])}-{fmt(r['band 95 %'])}, "
                         f"paper at the {fmt(r['paper percentile [%]'])} % point: {r['verdict']}"
                         for _, r in cmp_.iterrows())
    top = {q: idx[idx.output == q].sort_values("ST", ascending=False).iloc[0] for q in OUTPUTS
           if idx[idx.output == q]["ST"].notna().any()}
    drivers = "; ".join(f"{q}: {t['input']} (S1 {fmt(t['S1'])}, ST {fmt(t['ST'])} +- {fmt(t['ST conf'])})"
                        for q, t in top.items())
    n_base = sobol_n(quick)
    b60 = num.loc["baseline 60 ms"]
    finding = (
        f"{len(samples)} sampled runs: the Saltelli design for first-order and total indices with N = {n_base} base "
        f"samples and k = {len(INPUTS)} inputs ({n_base * (len(INPUTS) + 2)} runs), continued along the N = "
        f"{DESIGN_N} design for the distributions (every row is a draw from the input distribution). Comparison with the paper: {verdicts}. "
        f"Largest total Sobol index per output: {drivers}. Cutting the runs at {fmt(1e3 * T_END)} ms changes the "
        f"baseline B residual strain from {fmt(b60['B residual strain [micro]'])} to "
        f"{fmt(num.loc['baseline', 'B residual strain [micro]'])} micro strain and leaves the peak at "
        f"{fmt(num.loc['baseline', 'peak [mm]'])} mm ({fmt(b60['peak [mm]'])} at 60 ms).")
    headline = ("Paper against our parameter band: " + "; ".join(
        f"{r['quantity']} {r['verdict']} (paper {fmt(r['paper'])} at the {fmt(r['paper percentile [%]'])} % point)"
        for _, r in cmp_.iterrows()) + ". Main driver (total Sobol index): " + "; ".join(
        f"{q}: {t['input']} ({fmt(t['ST'])})" for q, t in top.items()) + ".")
    notes = [f"N = {n_base} base samples for the indices: the Saltelli design for k = {len(INPUTS)} needs N (k + 2) runs; "
             f"the first {SAMPLES} rows of the design were run (about 1.2 s per 600-particle run to 30 ms on a quiet "
             "2-core machine with 2 jobs: 6 min in all), and every row serves the distributions too. N = 256 (2560 "
             "runs, about 50 min) would narrow the 95 % bootstrap confidence intervals of the indices (`S1 conf`, "
             "`ST conf`), which show what the small N costs: read the indices as a ranking, not as values.",
             "Verdict: `consistent` if the paper's value (with its reading uncertainty) lies within our baseline +- its "
             "numerical uncertainty (grid 600 vs 2400, dt vs dt/2) or within the 5-95 % band of the parameter "
             "distribution; `inconsistent` otherwise; `not comparable` without a value of ours (e.g. A never cracks)."]
    write_contradictions(out, [
        (f"T4 {r['quantity']}: {r['paper states']} {fmt(r['paper'])}",
         f"ours {fmt(r['ours (baseline)'])} +- {fmt(r['numerical +- (grid, dt)'])} (grid, dt); parameter band 5-95 %: "
         f"{fmt(r['band 5 %'])} to {fmt(r['band 95 %'])} ({fmt(r['samples with a value [%]'])} % of the runs have a value); "
         f"paper value at the {fmt(r['paper percentile [%]'])} % point",
         "not reached by any reading of the unstated inputs sampled (table `comparison`)" if r["verdict"] == "inconsistent"
         else "we have no value to compare (e.g. the event does not occur)")
        for _, r in cmp_.iterrows() if r["verdict"] != "consistent"])
    write_readme(out, NAME, TITLE, finding, quick, tables=["comparison", "inputs", "sobol", "distributions", "numerical"],
                 figures=["fig_distributions.png", "fig_sobol.png"], notes=notes, headline=headline)


def _distributions(samples: pd.DataFrame, cmp_: pd.DataFrame, path: Path) -> None:
    import matplotlib.pyplot as plt
    paper = cmp_.set_index("quantity")
    fig, axes = plt.subplots(2, 4, figsize=(14, 6.4))
    for ax, q in zip(axes.flat, OUTPUTS):
        v = samples[q].to_numpy(float)
        v = v[np.isfinite(v)]
        if len(v):
            ax.hist(v, bins=24, color="0.6")
        if q in paper.index:
            ax.axvline(paper.loc[q, "paper"], color="r", lw=1.5, label="paper")
            ax.axvline(paper.loc[q, "ours (baseline)"], color="k", ls="--", lw=1.2, label="baseline")
            ax.legend(fontsize=7)
        ax.set_title(f"{q} ({len(v)} of {len(samples)} runs)", fontsize=9)
        ax.grid(alpha=0.3)
    axes.flat[-1].axis("off")
    save(fig, path)


INTERPRETABLE_CONF = 0.2     # a Sobol index whose 95 % half-width exceeds this (a fifth of its [0, 1] range) says nothing
XMAX = 1.8                   # the figure's index axis: room for ST slightly above 1 and the labels


def _sobol_figure(idx: pd.DataFrame, path: Path) -> None:
    """First-order and total Sobol indices with their 95 % bootstrap intervals on 0 .. XMAX; an index whose
    interval half-width exceeds INTERPRETABLE_CONF is drawn hatched and pale and labelled 'n.i. +-conf'
    at the right edge (not interpretable at this sample size; its interval may run past the axis)."""
    import matplotlib.pyplot as plt
    outs = [q for q in OUTPUTS if idx[idx.output == q]["ST"].notna().any()]
    fig, axes = plt.subplots(1, max(1, len(outs)), figsize=(2.8 * max(1, len(outs)) + 2.5, 4.6), sharey=True,
                             squeeze=False)
    y = np.arange(len(INPUTS))
    for ax, q in zip(axes[0], outs):
        sub = idx[idx.output == q]
        for col, dy, colour, label in (("S1", -0.2, "C0", "first order S1"), ("ST", 0.2, "C1", "total ST")):
            v, conf = sub[col].to_numpy(float), sub[f"{col} conf"].to_numpy(float)
            bad = ~(conf <= INTERPRETABLE_CONF)
            ax.barh(y[~bad] + dy, np.clip(v[~bad], 0, None), 0.4, xerr=conf[~bad], color=colour, label=label,
                    error_kw=dict(lw=0.8))
            ax.barh(y[bad] + dy, np.clip(v[bad], 0, None), 0.4, xerr=conf[bad], color=colour, alpha=0.3, hatch="//",
                    error_kw=dict(lw=0.6, alpha=0.5))
            for yi, c in zip((y + dy)[bad], conf[bad]):
                ax.text(XMAX * 0.98, yi, f"n.i. +-{c:.2g}", va="center", ha="right", fontsize=5.5, color="0.3")
        ax.axvline(1.0, color="0.5", lw=0.6)
        ax.set_title(q, fontsize=8)
        ax.set_xlim(0, XMAX)
        ax.set_xlabel("Sobol index [-]", fontsize=8)
        ax.grid(alpha=0.3, axis="x")
    axes[0][0].set_yticks(y, [i.name.split(" (")[0] for i in INPUTS], fontsize=8)
    axes[0][0].set_ylabel("input")
    fig.legend(*axes[0][0].get_legend_handles_labels(), loc="lower center", ncol=2, fontsize=8)
    fig.suptitle("Sobol indices with 95 % bootstrap intervals (negative estimates drawn as 0); hatched, n.i.: "
                 f"not interpretable, interval half-width > {INTERPRETABLE_CONF} at this sample size", fontsize=9)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    save_figure(fig, path)
