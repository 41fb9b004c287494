"""Grid convergence of T1 (paper Fig. 14), the error split three ways, as printed and corrected.

200 -> 800 -> 3200 (-> 12800) particles, beta = 1, treatment on; the printed shear term (G_eff = G/2)
and the corrected one (`solver.shear_factor = 2`, G_eff = G). For every run, with B(D) the
lattice-equivalent beam at the run's spacing (particle.analytic.lattice_beam: span L - D, lumped I and rotary
inertia, G_eff in closed form), B(0) its D -> 0 limit and C the continuum Timoshenko beam:

    total            PM(D) / C - 1
    discretisation   PM(D) / B(D) - 1     (the lattice dynamics against its own beam; must -> 0)
    geometry shift   B(D) / B(0) - 1      (span L - D, lumping factor (n^2 - 1)/n^2: O(D), closed form)
    model form       B(0) / C - 1         (the moduli the lattice delivers: closed form, constant)

total = (1 + discretisation)(1 + geometry)(1 + model form) - 1. Observed order and GCI (studies.engine.gci)
of the ratios PM(D)/B(D) and PM(D)/B(0) (both -> 1), only in the asymptotic range: monotone, order in
[0.5, 6], differences above the measure's resolution (2e-5 relative: about six times the change of the
period measure of the series between 5 us and 1 us sampling, 3e-6), and four grids whose two triples
give orders agreeing within 25 %; elsewhere (also on three grids only) no GCI, with the reason.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import scipy.sparse as sp
from scipy.sparse.linalg import eigsh

from particle.analytic import lattice_beam
from particle.analytic.series import timoshenko_modes
from particle.core.scene import Scene, parse_scene
from particle.pm.model import build_model
from .engine import gci as gci_mod
from .engine import steel_beam as beam
from .engine.cases import Case, CaseResult, Results
from .engine.report import fmt, history_figure, reference_curves, save, write_readme, write_table

NAME = "convergence"
TITLE = "Grid convergence, the error split three ways, observed order and GCI (paper Fig. 14)"
INDEX = 20                      # position in the reports index
SHEAR_FACTORS = (1.0, 2.0)
RESOLUTION = 2e-5         # relative resolution of the peak and period measures (sampling, parabola refinement)
ORDER_AGREEMENT = 0.25    # the orders of two successive triples must agree within this (relative)
QUANTITIES = {"peak": "peak [mm]", "period": "period [ms]"}


def sizes(quick: bool) -> tuple[int, ...]:
    return (200, 800, 3200) if quick else (200, 800, 3200, 12800)


def cases(quick: bool) -> list[Case]:
    return [beam.pm_case(n, frames=(n == 800 and sf == 1.0), shear_factor=sf) for sf in SHEAR_FACTORS for n in sizes(quick)]


def _label(r: CaseResult) -> str:
    return f"N = {r.case.meta['N']}"


def error_row(res: CaseResult) -> dict:
    """Peak and period of a run and its errors against the continuum and the lattice-equivalent beams [%]."""
    m = beam.measure(*beam.deflection(res))
    cont = beam.series(res.scene)["Timoshenko"].m
    lb = beam.lattice_measures(res.scene)
    bd, b0 = lb["lattice beam"], lb["lattice beam limit"]
    out = {"variant": res.case.meta["variant"], "N": res.case.meta["N"], "h [mm]": 1e3 * res.scene.spacing,
           "peak [mm]": 1e3 * m.peak, "period [ms]": 1e3 * m.period}
    for q, attr in (("peak", "peak"), ("period", "period")):
        v = getattr(m, attr)
        out |= {f"{q} lattice beam [{'mm' if q == 'peak' else 'ms'}]": 1e3 * getattr(bd, attr),
                f"{q} total [%]": beam.pct(v, getattr(cont, attr)),
                f"{q} discretisation [%]": beam.pct(v, getattr(bd, attr)),
                f"{q} geometry shift [%]": beam.pct(getattr(bd, attr), getattr(b0, attr)),
                f"{q} model form [%]": beam.pct(getattr(b0, attr), getattr(cont, attr))}
    out |= {"steps": int(res.summary["steps"]), "wall time [s]": res.cost_s}
    return out


def order_table(df: pd.DataFrame) -> pd.DataFrame:
    """GCI rows per variant, quantity, error kind and grid triple, with the consistency of the orders."""
    rows = []
    kinds = {"PM / lattice beam B(D)": ["discretisation"], "PM / lattice beam limit B(0)": ["discretisation", "geometry shift"]}
    for var, sub in df.groupby("variant", sort=False):
        h = list(sub["h [mm]"])
        for q in QUANTITIES:
            for kind, parts in kinds.items():
                ratio = np.prod([1.0 + sub[f"{q} {p} [%]"].to_numpy() / 100.0 for p in parts], axis=0)
                triples = []
                for k in range(3, len(sub) + 1):
                    g = gci_mod.gci(h[k - 3:k], list(ratio[k - 3:k]), RESOLUTION)
                    g["grids"] = " / ".join(f"N = {n}" for n in sub["N"].iloc[k - 3:k])
                    triples.append(g)
                p = [t["observed order p"] for t in triples]
                agree = len(p) >= 2 and all(np.isfinite(p)) and abs(p[-1] - p[-2]) <= ORDER_AGREEMENT * max(abs(p[-1]), abs(p[-2]))
                for t in triples:
                    why = t["why not asymptotic"]
                    if t["asymptotic"] and not agree:
                        why = ("three grids only: the consistency of the order is not tested" if len(p) < 2 else
                               f"the orders of successive triples differ ({', '.join(fmt(v) for v in p)})")
                        t |= {"asymptotic": False, "Richardson f_ext": float("nan"), "GCI fine [%]": float("nan")}
                    rows.append({"variant": var, "quantity": q, "error": kind, "grids": t["grids"],
                                 "ratio f3": t["f3 (coarse)"], "ratio f2": t["f2"], "ratio f1": t["f1 (fine)"],
                                 "R = e21/e32": t["R = e21/e32"], "observed order p": t["observed order p"],
                                 "asymptotic": t["asymptotic"], "why not asymptotic": why,
                                 "Richardson limit - 1 [%]": 100 * (t["Richardson f_ext"] - 1.0),
                                 "GCI fine [%]": t["GCI fine [%]"], "grid spread [%]": t["grid spread [%]"]})
    return pd.DataFrame(rows)


def eigen_period(scene: Scene, near: float) -> float:
    """The lattice's own eigenperiod nearest `near` [s]: K column by column from the model's bond kernel
    (unit displacements), the lumped masses, shift-invert Lanczos about (2 pi / near)^2."""
    m = build_model(scene)
    n = m.n_dofs
    free = np.setdiff1d(np.arange(n), m.fixed)
    K, U, F = np.empty((len(free), len(free))), np.zeros((m.particles.n, 3)), np.zeros((m.particles.n, 3))
    for c, k in enumerate(free):            # dense columns (at most EIGEN_MAX_PARTICLES): one sparse matrix
        U.ravel()[k] = 1.0
        F.fill(0.0)
        m.internal_forces(U, F, store=False)
        U.ravel()[k] = 0.0
        K[:, c] = -F.ravel()[free]
    K = sp.csc_matrix(0.5 * (K + K.T))
    M = sp.diags(m.particles.inertia.ravel()[free])
    w2 = eigsh(K, 3, M, sigma=(2 * np.pi / near) ** 2, which="LM", return_eigenvectors=False)
    T = 2 * np.pi / np.sqrt(w2[w2 > 0])
    return float(T[np.argmin(np.abs(T - near))])


EIGEN_MAX_PARTICLES = 800      # the column-by-column assembly costs one kernel call per dof: the two coarsest grids


def fundamental_table(runs: list[CaseResult], df: pd.DataFrame) -> pd.DataFrame:
    """First eigenperiod of the lattice against mode 1 of its lattice-equivalent beam, next to the difference
    of the measured periods (spacing of maxima, which also sees the higher modes); grids up to
    EIGEN_MAX_PARTICLES."""
    rows = []
    for r, (_, row) in zip(runs, df.iterrows()):
        if row["N"] > EIGEN_MAX_PARTICLES:
            continue
        b, _ = lattice_beam.equivalent_beam(r.scene)
        T_beam = 2 * np.pi / timoshenko_modes(b).omega[0]
        T_lat = eigen_period(r.scene, T_beam)
        rows.append({"variant": row["variant"], "N": row["N"], "lattice eigenperiod [ms]": 1e3 * T_lat,
                     "lattice beam mode 1 [ms]": 1e3 * T_beam, "eigenperiod discretisation [%]": beam.pct(T_lat, T_beam),
                     "measured period discretisation [%]": row["period discretisation [%]"]})
    return pd.DataFrame(rows)


GEOMETRY_SPACINGS = (0.04, 0.02, 0.01, 0.005, 0.0025, 0.00125)     # closed form only: no particle run


def geometry_table() -> pd.DataFrame:
    """The geometry shift B(D)/B(0) - 1 of the lattice-equivalent beam down to D = 1.25 mm (closed form), and the
    observed order of each triple (studies.engine.gci; the formal order of the span shift L - D is 1)."""
    rows = []
    for sf in SHEAR_FACTORS:
        vals = []
        for D in GEOMETRY_SPACINGS:
            sc = parse_scene(Case("", beam.ELASTIC, (f"bodies.beam.spacing={D}", f"solver.shear_factor={sf:g}")).raw())
            ref = beam.lattice_references(sc)
            bd, b0 = ref["lattice beam"].m, ref["lattice beam limit"].m
            vals.append((1e3 * D, bd.peak / b0.peak, bd.period / b0.period))
        for k, (h, pk, T) in enumerate(vals):
            row = {"variant": beam.variant(sf), "D [mm]": h, "peak geometry shift [%]": 100 * (pk - 1),
                   "period geometry shift [%]": 100 * (T - 1)}
            for q, col in (("peak", 1), ("period", 2)):
                row[f"{q} order (D, 2D, 4D)"] = (gci_mod.observed_order([v[0] for v in vals[k - 2:k + 1]],
                                                                        [v[col] for v in vals[k - 2:k + 1]])
                                                 if k >= 2 else float("nan"))
            rows.append(row)
    return pd.DataFrame(rows)


def report(results: Results, out: Path, quick: bool) -> None:
    runs = [results[c.name] for c in cases(quick)]
    df = pd.DataFrame([error_row(r) for r in runs])
    write_table(df, out)
    g = order_table(df)
    write_table(g, out, "gci")
    fund = fundamental_table(runs, df)
    write_table(fund, out, "fundamental")
    geo = geometry_table()
    write_table(geo, out, "geometry")

    printed = [r for r in runs if r.case.meta["variant"] == "as printed"]
    refs = beam.series(printed[0].scene)
    lb = beam.lattice_references(printed[0].scene)
    panels = [("as printed, N = 200, beta = 1 (Fig. 14)",
               [dict(t=t, y=y, label="PM N = 200") for t, y in [beam.deflection(printed[0])]]
               + reference_curves(refs.values())
               + [dict(t=lb["lattice beam"].t, y=lb["lattice beam"].y, label="lattice beam (N = 200)", color="C2", ls="--")]),
              ("every resolution and variant",
               [dict(t=t, y=y, label=f"{r.case.meta['variant']}, {_label(r)}", lw=1) for r in runs for t, y in [beam.deflection(r)]]
               + reference_curves([refs["Timoshenko"]]))]
    history_figure(panels, out / "fig14_history.png", ylabel="load-point displacement (down) [mm]")
    _error_plot(df, out / "fig_convergence.png")
    finding, notes = _finding(df, g, fund)
    last = geo.groupby("variant", sort=False).tail(1)
    notes.insert(1, "Table `geometry`: the geometry shift alone, in closed form down to D = 1.25 mm, with the observed "
                 "order of each triple of spacings: " + "; ".join(
                     f"{r['variant']}: {signed(r['peak geometry shift [%]'])} (peak) and {signed(r['period geometry shift [%]'])} "
                     f"(period) at D = {fmt(r['D [mm]'])} mm, orders {fmt(r['peak order (D, 2D, 4D)'])} and "
                     f"{fmt(r['period order (D, 2D, 4D)'])} on the three finest" for _, r in last.iterrows())
                 + ". The span shift L - D is first order, the lumping factor (n^2 - 1)/n^2 second order, and the load and "
                 "probe points sit D/2 off midspan; their sum has no steady observed order on the particle method's grids "
                 "(D >= 5 mm), which is why the error of PM against the limit beam gets no GCI.")
    write_readme(out, NAME, TITLE, finding, quick, tables=("table", "gci", "fundamental", "geometry"), figures=["fig14_history.png", "fig_convergence.png"],
                 notes=notes, commands=[c.command(f"runs/{NAME}/{c.name}") for c in cases(quick) if c.frames], summary=summary(out))


def _finding(df: pd.DataFrame, g: pd.DataFrame, fund: pd.DataFrame) -> tuple[str, list[str]]:
    parts = []
    for var, sub in df.groupby("variant", sort=False):
        f = sub.iloc[-1]
        disc = {q: ", ".join(signed(v) for v in sub[f"{q} discretisation [%]"]) for q in QUANTITIES}
        geo = {q: ", ".join(signed(v) for v in sub[f"{q} geometry shift [%]"]) for q in QUANTITIES}
        parts.append(
            f"**{var}**: the model-form error (lattice beam limit against the continuum Timoshenko beam, closed form) is "
            f"{signed(f['peak model form [%]'])} (peak) and {signed(f['period model form [%]'])} (period). Against its own "
            f"lattice-equivalent beam the particle method is off by {disc['peak']} (peak) and {disc['period']} (period) at "
            f"N = {', '.join(str(n) for n in sub['N'])}; the geometry shift of that beam (span L - D, lumped I) is "
            f"{geo['peak']} (peak) and {geo['period']} (period). The finest run ({_n(f)}) is off the continuum by "
            f"{signed(f['peak total [%]'])} (peak) and {signed(f['period total [%]'])} (period) in total."
            + " " + _gci_sentence(g[g["variant"] == var])
            + " The lattice's first eigenperiod is off mode 1 of its lattice-equivalent beam by "
            + ", ".join(signed(v) for v in fund[fund["variant"] == var]["eigenperiod discretisation [%]"])
            + f" at N = {', '.join(str(n) for n in fund[fund['variant'] == var]['N'])} (table `fundamental`), where the "
            "measured periods are off by "
            + ", ".join(signed(v) for v in fund[fund["variant"] == var]["measured period discretisation [%]"]) + ".")
    notes = [
        "Geometry: supports and loads stay where the scene's selections put them (the end support on the "
        "centres of the end column, at D/2; the load on the top particles of the patch). The shift this makes (span L - D) "
        "is reported, not removed: it is the `geometry shift` column, a closed-form part of the discretisation error that "
        "vanishes as D -> 0. `discretisation` compares the particle method with the beam its lattice is at the same D.",
        "The continuum reference is the Timoshenko series of the scene's beam (kappa = 5/6, material G). The lattice-"
        "equivalent beam takes E_eff = E and G_eff = shear_factor G/2 from the closed form of the beta = 1 lattice, not from "
        "the code under test; `particle.pm.effective` reproduces that closed form by homogenisation (tests/test_effective.py).",
        "The period measure is the spacing of the maxima after the 5 ms pulse (one or two intervals in 40 ms), so it also "
        "sees the higher modes, which the lattice and a Timoshenko beam do not share; a constant period offset against the "
        "lattice beam that does not shrink with D is of that origin, not a discretisation error: the table `fundamental` "
        "compares the lattice's first eigenperiod (shift-invert Lanczos on the stiffness assembled from the model's own "
        "bond kernel) with mode 1 of the lattice-equivalent beam.",
        "The FEM reference and its convergence are in the FEM study; this study compares the particle method with closed forms.",
    ]
    return " ".join(parts), notes


def signed(v: float) -> str:
    """A signed percentage with three decimals (the errors here are hundredths of a percent)."""
    return f"{v:+.3f} %"


def _n(row) -> str:
    return f"N = {int(row['N'])}"


def _gci_sentence(g: pd.DataFrame) -> str:
    out = []
    for (q, kind), sub in g.groupby(["quantity", "error"], sort=False):
        t = sub.iloc[-1]
        if t["asymptotic"]:
            out.append(f"{q}, {kind}: observed order {fmt(t['observed order p'])} on {t['grids']}, GCI_fine = "
                       f"{fmt(t['GCI fine [%]'])} %")
        else:
            out.append(f"{q}, {kind}: no GCI on {t['grids']} ({t['why not asymptotic']})")
    return "Order and GCI: " + "; ".join(out) + "."


def _error_plot(df: pd.DataFrame, path: Path) -> None:
    fig, axes = plt.subplots(2, 2, figsize=(10, 7.5), sharex=True)
    styles = {"total": "o-", "discretisation": "s--", "geometry shift": "^:", "model form": "k-"}
    for row, (var, sub) in zip(axes, df.groupby("variant", sort=False)):
        for ax, q in zip(row, QUANTITIES):
            for kind, st in styles.items():
                ax.plot(sub["h [mm]"], sub[f"{q} {kind} [%]"], st, label=kind, lw=1.2)
            ax.axhline(0.0, color="0.6", lw=0.8)
            ax.set_xscale("log")
            ax.set_xticks(list(sub["h [mm]"]), [fmt(v) for v in sub["h [mm]"]])
            ax.minorticks_off()
            ax.set(title=f"{var}: {q} error", xlabel="particle spacing D [mm]", ylabel="error [%]")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
    save(fig, path)


def summary(out: Path) -> str:
    """The README's opening, from the committed tables `table` and `gci`."""
    df = pd.read_csv(out / "table.csv")
    fine = {v: g.loc[g["N"].idxmax()] for v, g in df.groupby("variant")}
    p = fine["as printed"]
    disc = df[df["variant"] == "as printed"]["peak discretisation [%]"].abs().max()
    gci = pd.read_csv(out / "gci.csv")
    k = int(gci["asymptotic"].astype(bool).sum())
    text = (f"As printed, the finest run (N = {int(p['N'])}) is off the continuum Timoshenko beam by "
            f"{p['peak total [%]']:+.3f} % (peak) and {p['period total [%]']:+.3f} % (period); the lattice's model "
            f"form alone is {p['peak model form [%]']:+.3f} % / {p['period model form [%]']:+.3f} % (closed form) and "
            f"the discretisation error against its own lattice-equivalent beam at most {fmt(disc)} % (peak).")
    if "corrected" in fine:
        c = fine["corrected"]
        text += (f" With the corrected shear term the model form vanishes ({c['peak model form [%]']:+.3f} %) and the "
                 f"finest run is off by {c['peak total [%]']:+.3f} % / {c['period total [%]']:+.3f} %.")
    return text + (f" {k} of {len(gci)} grid triples are in the asymptotic range (table `gci`): "
                   + ("no observed order or GCI is claimed." if k == 0 else "their GCI is given there."))
