"""Validation against a measurement: the half-notched beam B4 of Gregoire et al. (2013), load against CMOD.

Variants of studies/scenes/notched_beam_b4.toml (material from the paper, never fitted to the curve):
the particle method as printed (softening_modulus 100 N/mm2, independent of D), the crack band from
G_F at beta = 1 and beta = 4, the DEM, the particle method with a fixed physical influence radius
Ar = 12.5 mm (beta = (Ar / D)^2), the crack band with exponential softening (the same G_F, another
curve shape), and the FEM crack band (reference_fem; optional). Each at D = 12.5, 6.25, 3.125 mm
(quick: the two coarsest, the FEM the coarsest; the FEM at the two coarsest only, its finest run would take
~45 min here),
plus a rate check (half the loading rate) of the shipped model at D = 6.25 mm.

Metric and acceptance criterion (fixed before any run): the peak load lies inside the measured peak band
and at least 80 % of the load-CMOD curve up to a CMOD of 0.2 mm lies inside the measured envelope
(uniform CMOD grid). Also tabulated: the CMOD at the peak, the work of fracture up to a CMOD of
0.2 mm against the measured range, the inertia ratio (quasi-static: < 1 %), and the numerical
uncertainty: the change from the middle to the finest D (grid) and from the full to half rate (rate).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .engine import gci
from .engine.cases import ROOT, Case, Results, Skipped, require_scene
from .engine.report import fmt, save, write_readme, write_table

NAME = "validation"
TITLE = "Validation against a measurement: notched beam B4 (Gregoire et al. 2013), load against CMOD"
INDEX = 70                      # position in the reports index
SCENE = "notched_beam_b4.toml"
DATA = ROOT / "studies" / "data" / "gregoire2013_b4_half_notched_load_cmod.csv"   # measured, shipped with the repo
SPACINGS = (0.0125, 0.00625, 0.003125)
FIXED_AR = 0.0125                                 # m: beta = 1, 4, 16 at the three spacings
RATE, T_END, RAMP = 0.005, 0.03, 0.001            # the shipped scene's loading: m/s, s, s
CMOD_MAX, FRACTION_MIN = 0.2e-3, 0.8              # acceptance: >= 80 % of the curve to 0.2 mm inside
VARIANTS = {
    "PM as printed": ("materials.concrete.fracture_energy=0.0", "materials.concrete.softening_modulus=1e8"),
    "PM G_F beta 1": (),
    "PM G_F beta 4": ("solver.beta=4.0",),
    "DEM G_F": ('solver.method="dem"',),
    "PM G_F fixed Ar": (),
    "PM G_F exponential": ('materials.concrete.softening="exponential"',),
    "FEM crack band": ('solver.method="fem"',),
}
SHIPPED = "PM G_F beta 1"


def measured() -> pd.DataFrame:
    """CMOD [m], lower and upper envelope of the measured load [N] (../shared/data beside the repository)."""
    if not DATA.is_file():
        raise Skipped(f"the measured envelope {DATA} is missing")
    d = pd.read_csv(DATA, comment="#")
    return pd.DataFrame({"cmod": 1e-3 * d["cmod_mm"], "lo": d["load_min_N"], "hi": d["load_max_N"]})


def spacings(quick: bool, variant: str) -> tuple[float, ...]:
    """D per variant: the three spacings; the FEM the two coarsest; quick the two coarsest, the FEM the coarsest."""
    if variant == "FEM crack band":
        return SPACINGS[:1] if quick else SPACINGS[:2]
    return SPACINGS[:2] if quick else SPACINGS


def _overrides(variant: str, D: float, rate: float = RATE) -> tuple[str, ...]:
    extra = (f"solver.beta={(FIXED_AR / D) ** 2:.6g}",) if variant == "PM G_F fixed Ar" else ()
    loading = () if rate == RATE else (f"supports.load.velocity=[0.0, {-rate}]", f"solver.t_end={T_END * RATE / rate}")
    return (f"bodies.beam.spacing={D}", "output.history_every=50", *loading, *VARIANTS[variant], *extra)


def _label(variant: str, D: float, rate: float = RATE) -> str:
    tag = variant.replace(" ", "_").replace("/", "")
    return f"{tag}_D{D * 1e3:g}mm" + ("" if rate == RATE else f"_v{rate * 1e3:g}mms")


def cases(quick: bool) -> list[Case]:
    require_scene(SCENE)
    measured()
    out = [Case(_label(v, D), SCENE, _overrides(v, D), {"variant": v, "D": D, "rate": RATE},
                optional=(v == "FEM crack band")) for v in VARIANTS for D in spacings(quick, v)]
    half = RATE / 2
    out.append(Case(_label(SHIPPED, SPACINGS[1], half), SCENE, _overrides(SHIPPED, SPACINGS[1], half),
                    {"variant": SHIPPED, "D": SPACINGS[1], "rate": half}))
    return out


def curve(history: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """(CMOD [m], load [N] = minus the loading support's y reaction) of a run."""
    return history["cmod"].to_numpy(), -history["load"].to_numpy()


def metrics(cmod: np.ndarray, load: np.ndarray, env: pd.DataFrame | None = None) -> dict:
    """Peak load and its CMOD, work of fracture to CMOD_MAX, the fraction of the curve to CMOD_MAX
    inside the envelope (on a uniform CMOD grid, the curve taken along its running-maximum CMOD), the
    loads at CMOD 0.05 and 0.1 mm, and the verdict of the acceptance criterion."""
    env = measured() if env is None else env
    k = int(np.argmax(load))
    grid = np.linspace(0.0, CMOD_MAX, 401)[1:]
    c = np.maximum.accumulate(cmod)
    keep = np.concatenate([[True], np.diff(c) > 0])
    p = np.interp(grid, c[keep], load[keep], right=np.nan)
    lo, hi = np.interp(grid, env["cmod"], env["lo"]), np.interp(grid, env["cmod"], env["hi"])
    inside = np.mean((p >= lo) & (p <= hi))
    reach = c[-1] >= CMOD_MAX
    upto = c <= CMOD_MAX
    work = float(np.trapezoid(load[upto], cmod[upto])) if reach else float("nan")
    band = peak_band(env)
    ok_peak = band[0] <= load[k] <= band[1]
    return {"peak [N]": float(load[k]), "CMOD at peak [mm]": 1e3 * float(cmod[k]), "peak in band": bool(ok_peak),
            "load at 0.05 mm [N]": float(np.interp(0.05e-3, c[keep], load[keep])),
            "load at 0.1 mm [N]": float(np.interp(0.1e-3, c[keep], load[keep])),
            "work to 0.2 mm [mJ]": 1e3 * work, "inside envelope [%]": 100 * float(inside) if reach else float("nan"),
            "accepted": bool(ok_peak and reach and inside >= FRACTION_MIN)}


def peak_band(env: pd.DataFrame) -> tuple[float, float]:
    """The measured peak band: the largest load of the lower and of the upper envelope [N]."""
    return float(env["lo"].max()), float(env["hi"].max())


def measured_summary(env: pd.DataFrame) -> dict:
    upto = env["cmod"] <= CMOD_MAX
    x = env["cmod"][upto]
    return {"peak band [N]": peak_band(env),
            "CMOD at peak [mm]": (1e3 * float(env["cmod"][env["lo"].idxmax()]), 1e3 * float(env["cmod"][env["hi"].idxmax()])),
            "work to 0.2 mm [mJ]": (1e3 * float(np.trapezoid(env["lo"][upto], x)), 1e3 * float(np.trapezoid(env["hi"][upto], x)))}


def report(results: Results, out: Path, quick: bool) -> None:
    env = measured()
    ms = measured_summary(env)
    rows, curves = [], {}
    for r in results.values():
        if r is None:
            continue
        cm, load = curve(r.history)
        m = r.case.meta
        curves[(m["variant"], m["D"], m["rate"])] = (cm, load)
        rows.append({"variant": m["variant"], "D [mm]": 1e3 * m["D"], "rate [mm/s]": 1e3 * m["rate"],
                     "beta": r.scene.solver.beta if m["variant"] != "FEM crack band" else float("nan"),
                     **metrics(cm, load, env),
                     "inertia ratio [%]": 100 * float(r.summary.get("inertia_ratio") or float("nan")),
                     "energy error [%]": 100 * float(r.summary["energy"]["max_rel_error"] or float("nan")),
                     "status": r.summary["status"], "wall time [s]": r.cost_s})
    df = pd.DataFrame(rows)
    write_table(df, out)
    verdict = _verdict(df)
    write_table(verdict, out, "verdict")
    _figure(curves, env, out / "load_cmod.png")
    lo, hi = ms["peak band [N]"]
    w_lo, w_hi = ms["work to 0.2 mm [mJ]"]
    c_lo, c_hi = ms["CMOD at peak [mm]"]
    v = verdict.set_index("variant")
    accepted = [n for n in v.index if v.loc[n, "accepted"] == "yes"]
    main = v.loc[SHIPPED]
    fem_missing = "FEM crack band" not in v.index
    criterion = (
        "**Validation metric and acceptance criterion (stated before the results).** The measured envelope "
        f"(`{DATA.name}`: lower and upper load over the specimens, by CMOD) gives a peak band of {fmt(lo)} to "
        f"{fmt(hi)} N at a CMOD of {fmt(c_lo)} to {fmt(c_hi)} mm and a work of fracture up to a CMOD of 0.2 mm "
        f"of {fmt(w_lo)} to {fmt(w_hi)} mJ. A variant is accepted when, at its finest resolution, (1) its peak "
        f"load lies inside the peak band and (2) at least {100 * FRACTION_MIN:.0f} % of its load-CMOD curve up to "
        "a CMOD of 0.2 mm (400 points, uniform in CMOD) lies inside the envelope. The numerical uncertainty of "
        "a number is the change from the middle to the finest particle size (grid) and, for the shipped model, "
        "the change at half the loading rate (rate); a verdict is firm only when the margin to the band exceeds "
        "that uncertainty. The material values are the paper's (E, f_t, G_F, density; nu and f_c from fib Model "
        "Code 2010, see the scene) and were not adjusted to the curve.")
    finding = (
        f"Accepted: {', '.join(accepted) if accepted else 'no variant'}. Shipped model ({SHIPPED}, "
        f"D = {fmt(main['D [mm]'])} mm): peak {fmt(main['peak [N]'])} N (grid uncertainty "
        f"{fmt(main['grid uncertainty of peak [N]'])} N, rate {fmt(main['rate uncertainty of peak [N]'])} N) "
        f"against the band {fmt(lo)} to {fmt(hi)} N, at a CMOD of {fmt(main['CMOD at peak [mm]'])} mm "
        f"(measured {fmt(c_lo)} to {fmt(c_hi)} mm); {fmt(main['inside envelope [%]'])} % of the curve to 0.2 mm "
        f"inside the envelope; work of fracture {fmt(main['work to 0.2 mm [mJ]'])} mJ (measured {fmt(w_lo)} to "
        f"{fmt(w_hi)} mJ). Peaks at the finest size: "
        + ", ".join(f"{n} {fmt(v.loc[n, 'peak [N]'])} N (D = {fmt(v.loc[n, 'D [mm]'])} mm, "
                    f"+/- {fmt(v.loc[n, 'grid uncertainty of peak [N]'])})" for n in v.index)
        + ". Where the model falls outside the measurement it does so by more than its numerical uncertainty "
        "unless the verdict table says otherwise (column 'firm')."
        + (" The FEM crack band did not run (optional case): it is missing from the tables." if fem_missing else ""))
    notes = [criterion,
             "Every PM/DEM run loads at 5 mm/s with a 1 ms ramp from rest (the shipped scene), no mass scaling; "
             "the column 'inertia ratio' is the largest kinetic energy / external work once the work exceeds 1 % "
             "of its final value. The FEM runs only at the two coarsest sizes (its finest run would take about "
             "45 minutes on this machine); its grid uncertainty is then the change from 12.5 to 6.25 mm. "
             "The observed order of the peak from the three sizes is listed for information only: with "
             "two particle rows in the ligament at D = 12.5 mm the coarsest size is not in the asymptotic "
             "range, so no Richardson extrapolation or GCI is given; the grid uncertainty is the plain change "
             "from 6.25 to 3.125 mm, which understates the error if the convergence is as slow as it looks. "
             "PM G_F beta 1 and DEM G_F coincide on the square lattice at beta = 1 (the same four springs per "
             "particle). 'PM G_F exponential' is an extra variant (the same G_F, exponential softening), "
             "not tuned: it shows how much the curve shape alone moves the result."]
    write_readme(out, NAME, TITLE, finding, quick, tables=("verdict", "table"), figures=["load_cmod.png"],
                 notes=notes, commands=[f"particle run studies/scenes/{SCENE} --out runs/{NAME}/shipped"],
                 headline=finding)


def _verdict(df: pd.DataFrame) -> pd.DataFrame:
    """Per variant at its finest size at the scene's rate: the metrics, grid uncertainty (finest minus the
    next coarser), rate uncertainty (shipped model, D = 6.25 mm), and whether the verdict is firm."""
    base = df[df["rate [mm/s]"] == 1e3 * RATE]
    rate_rows = df[df["rate [mm/s]"] != 1e3 * RATE]
    out = []
    for variant, g in base.groupby("variant", sort=False):
        g = g.sort_values("D [mm]")
        fine, mid = g.iloc[0], g.iloc[1] if len(g) > 1 else None
        grid = abs(fine["peak [N]"] - mid["peak [N]"]) if mid is not None else float("nan")
        order = observed_order(g["peak [N]"].to_numpy()[::-1]) if len(g) == 3 else float("nan")
        rate = float("nan")
        if variant == SHIPPED and len(rate_rows):
            same = base[(base["variant"] == variant) & (base["D [mm]"] == rate_rows.iloc[0]["D [mm]"])]
            rate = abs(float(rate_rows.iloc[0]["peak [N]"]) - float(same.iloc[0]["peak [N]"]))
        band = peak_band(measured())
        margin = min(abs(fine["peak [N]"] - band[0]), abs(fine["peak [N]"] - band[1]))
        unc = np.nansum([grid, rate])
        out.append({"variant": variant, "D [mm]": fine["D [mm]"], "peak [N]": fine["peak [N]"],
                    "grid uncertainty of peak [N]": grid, "rate uncertainty of peak [N]": rate,
                    "observed order (3 sizes)": order,
                    "CMOD at peak [mm]": fine["CMOD at peak [mm]"], "peak in band": fine["peak in band"],
                    "load at 0.05 mm [N]": fine["load at 0.05 mm [N]"],
                    "work to 0.2 mm [mJ]": fine["work to 0.2 mm [mJ]"],
                    "inside envelope [%]": fine["inside envelope [%]"],
                    "accepted": "yes" if fine["accepted"] else "no", "firm": bool(margin > unc)})
    return pd.DataFrame(out)


def observed_order(coarse_to_fine: np.ndarray, ratio: float = 2.0) -> float:
    """p = ln((f1 - f2) / (f2 - f3)) / ln r from three sizes refined by r (nan unless the changes have one
    sign and shrink: monotone convergence). Three sizes cannot show the asymptotic range; reported only."""
    f1, f2, f3 = coarse_to_fine
    a, b = f1 - f2, f2 - f3
    if a * b <= 0 or abs(b) >= abs(a):
        return float("nan")
    return gci.observed_order((ratio * ratio, ratio, 1.0), coarse_to_fine)


def _figure(curves: dict, env: pd.DataFrame, path: Path) -> None:
    import matplotlib.pyplot as plt
    names = list(dict.fromkeys(k[0] for k in curves))
    cols = 4
    rows = int(np.ceil(len(names) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.4 * rows), squeeze=False)
    for ax in axes.ravel()[len(names):]:
        ax.axis("off")
    for ax, name in zip(axes.ravel(), names):
        ax.fill_between(1e3 * env["cmod"], env["lo"], env["hi"], color="0.8", label="measured envelope")
        for (v, D, rate), (cm, load) in sorted(curves.items(), key=lambda kv: (-kv[0][1], -kv[0][2])):
            if v != name:
                continue
            style = dict(ls="--") if rate != RATE else {}
            ax.plot(1e3 * cm, load, lw=1.2, label=f"D = {D * 1e3:g} mm" + (f", {rate * 1e3:g} mm/s" if rate != RATE else ""),
                    **style)
        ax.set(title=name, xlabel="CMOD [mm]", ylabel="load [N]", xlim=(0, 0.25))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    save(fig, path)
