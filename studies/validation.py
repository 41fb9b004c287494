"""Validation against a measurement: the half-notched beam B4 of Gregoire et al. (2013), load against CMOD.

Validation metric (stated first; the same function, `verdict`, decides the test in
tests/test_notched_beam.py and this report): the peak load of the converged model lies inside the
measured peak band (the largest load of the lower and of the upper envelope, 933-1114 N). The model-form
error is the peak's distance to the band (0 inside), relative to the band's nearer edge. Also tabulated,
not judged: the CMOD at the peak, the loads at CMOD 0.05 and 0.1 mm, the work of fracture to 0.2 mm and
the fraction of the curve to 0.2 mm inside the envelope.

The error split, per softening law (particle.core.softening: linear, exponential, fib Model Code 2010
bilinear, Cornelissen et al. 1986; the paper's E, f_t, G_F, never fitted to the curve):
- discretisation: each solver against its own finest run (PM D = 12.5 ... 0.78125 mm, FEM Q1 crack band
  h = 6.25 ... 1.5625 mm, FEM Q2 h = 6.25 and 3.125 mm: the same node spacings; finer meshes of two laws
  in docs/model.md): |peak(D) - peak(finest)| / peak(finest);
- verification: each solver's finest run against the cohesive-crack reference of the same law and
  supports (`cohesive_reference`: reference_fem/cohesive, Hillerborg's fictitious crack, Q2, h = 2.5 and
  1.25 mm);
- validation: the converged model (the finest run of each solver) against the measurement (the metric).
Extra PM variants of the shipped law: the paper's printed softening modulus, beta = 4, the DEM, a fixed
influence radius Ar = 12.5 mm, and half the loading rate at D = 3.125 mm (at 6.25 mm the load rings by
+/- 85 N about the peak; every run is recorded every 10 steps). quick: every variant at its
coarsest size only (the split then has no discretisation error). Supports and load act on one
particle / node each (particle.pm.selection, reference_fem.boundary). Quick: the FEM with the shipped
law only.
"""
from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pandas as pd

from particle.core.scene import SOFTENING, load_scene
from .engine.cases import ROOT, Case, Results, Skipped, require_scene, runs_root
from .engine.pictures import b4_shots, study_pictures
from .engine.report import fmt, save, signed, write_readme, write_table

NAME = "validation"
TITLE = "Validation against a measurement: notched beam B4 (Gregoire et al. 2013), load against CMOD"
INDEX = 70                      # position in the reports index
SCENE = "notched_beam_b4.toml"
DATA = ROOT / "studies" / "data" / "gregoire2013_b4_half_notched_load_cmod.csv"   # measured, shipped with the repo
SHIPPED_LAW = "bilinear"                          # the scene's law (its header gives the reason)
SOLVERS = {                                        # solver -> (overrides, sizes coarse to fine)
    "PM": ((), (0.0125, 0.00625, 0.003125, 0.0015625, 0.00078125)),
    "FEM Q1": (('solver.method="fem"', 'solver.fem_element="quad1"'), (0.00625, 0.003125, 0.0015625)),
    "FEM Q2": (('solver.method="fem"', 'solver.fem_element="quad2"'), (0.00625, 0.003125)),
}
EXTRA_SPACINGS = (0.0125, 0.00625, 0.003125)
SHIPPED_D = 0.003125                              # m: the shipped scene's spacing (its run writes the frames pictured)
FIXED_AR = 0.0125                                 # m: beta = 1, 4, 16 at the three spacings
RATE, T_END = 0.005, 0.03                         # the shipped scene's loading: m/s, s
CMOD_MAX = 0.2e-3
EXTRAS = {
    "PM as printed": ("materials.concrete.fracture_energy=0.0", "materials.concrete.softening_modulus=1e8",
                      'materials.concrete.softening="linear"'),
    "PM beta 4": ("solver.beta=4.0",),
    "DEM": ('solver.method="dem"',),
    "PM fixed Ar": (),
}


ROLLER_RADIUS = 0.005                             # m: not stated in Gregoire et al. (2013); a usual 10 mm roller
ROLLER_FRICTION = 0.5                             # the left roller's Coulomb coefficient (chosen: it sticks, a pin)
ROLLER_SPACINGS = (0.003125, 0.0015625)           # m: the rollers variant (full sweep only: contact steps in Python)
SUPPORT_X, LOAD_X = (0.025, 0.15), 0.0875          # m: the scene's supports and load (span 125 mm, midspan)
ROLLERS = "PM rollers"


def roller_overrides(D: float) -> tuple[str, ...]:
    """B4 on rigid rollers (issue 31) instead of held particles: two fixed circles of radius ROLLER_RADIUS under
    the bottom face at the supports and one on the top at midspan moving down at the scene's rate and ramp,
    frictionless, each under (over) the one particle the point support holds (the nearest, at the smaller
    x: x - D/2), touching it at t = 0 with a vertical normal. (Centred between two particles instead, each
    circle touched both with normals tilted by asin(D / (2 R + D)), 13.8 deg at D = 3.125 mm, and the beam
    was 24 % stiffer than on point supports from the start, peak 1537 N: read as a horizontal tie.)
    The left roller has Coulomb friction ROLLER_FRICTION, so that it sticks as the point support's pin
    holds; frictionless everywhere, the cracked beam slid sideways off the rollers (2.4 mm by 28 ms at
    D = 3.125 mm) and the loading roller's impacts on the falling beam made the record's largest load.
    The load probe is the loading roller's contact force on the beam."""
    R, r = ROLLER_RADIUS, D / 2
    circle = 'shape = "circle", radius = {R}, position = [{x}, {y}]'
    return ("supports={}",
            *(f"rigid.{n}={{{circle.format(R=R, x=x - r, y=-R)}{f', friction = {mu}' if mu else ''}}}"
              for n, x, mu in zip(("left", "right"), SUPPORT_X, (ROLLER_FRICTION, 0.0))),
            f"rigid.load={{{circle.format(R=R, x=LOAD_X - r, y=0.05 + R)}, motion = \"prescribed\", "
            f"velocity = [0.0, {-RATE}], velocity_ramp = 0.001}}",
            'probes.load={kind = "contact", body = "load", component = "y"}')


COHESIVE_H = (0.0025, 0.00125)        # m: the cohesive reference's two element sizes, coarse and fine


@functools.cache
def cohesive_reference(law: str) -> dict | None:
    """The cohesive-crack reference (`reference_fem.cohesive`, Q2) of the shipped scene with softening law
    `law` on the two sizes COHESIVE_H: the fine peak [N], its CMOD [mm] and the numerical uncertainty of
    the peak [%], 3 x the spread of the two (`studies.engine.gci`'s rule where no asymptotic range is shown)."""
    from reference_fem.cohesive import run
    scene = load_scene(require_scene(SCENE))
    coarse, fine = (run(scene, law, h)[1] for h in COHESIVE_H)
    pk = fine["peak_load_N"]
    return {"peak [N]": pk, "CMOD at peak [mm]": 1e3 * fine["cmod_at_peak_m"],
            "uncertainty [%]": 300 * abs(pk - coarse["peak_load_N"]) / pk}


def measured() -> pd.DataFrame:
    """CMOD [m], lower and upper envelope of the measured load [N] (../shared/data beside the repository)."""
    if not DATA.is_file():
        raise Skipped(f"the measured envelope {DATA} is missing")
    d = pd.read_csv(DATA, comment="#")
    return pd.DataFrame({"cmod": 1e-3 * d["cmod_mm"], "lo": d["load_min_N"], "hi": d["load_max_N"]})


def _overrides(variant: str, D: float, law: str, rate: float = RATE) -> tuple[str, ...]:
    solver = variant.rsplit(" ", 1)[0] if variant not in EXTRAS else "PM"
    extra = (f"solver.beta={(FIXED_AR / D) ** 2:.6g}",) if variant == "PM fixed Ar" else ()
    loading = () if rate == RATE else (f"supports.load.velocity=[0.0, {-rate}]", f"solver.t_end={T_END * RATE / rate}")
    return (f"bodies.beam.spacing={D}", "output.history_every=10", f'materials.concrete.softening="{law}"',
            *loading, *(SOLVERS[solver][0] if variant not in EXTRAS else EXTRAS[variant]), *extra)


def _label(variant: str, D: float, rate: float = RATE) -> str:
    tag = variant.replace(" ", "_").replace("/", "")
    return f"{tag}_D{D * 1e3:g}mm" + ("" if rate == RATE else f"_v{rate * 1e3:g}mms")


def variants(quick: bool) -> list[tuple[str, str, tuple[float, ...]]]:
    """(variant, law, sizes): every solver with every law; the extras with the shipped law; quick: coarsest
    sizes only, and the FEM with the shipped law only."""
    out = [(f"{solver} {law}", law, sizes) for law in SOFTENING for solver, (_, sizes) in SOLVERS.items()
           if not (quick and solver != "PM" and law != SHIPPED_LAW)]
    out += [(v, "linear" if v == "PM as printed" else SHIPPED_LAW, EXTRA_SPACINGS) for v in EXTRAS]
    return [(v, law, sizes[:1] if quick else sizes) for v, law, sizes in out]


def cases(quick: bool) -> list[Case]:
    require_scene(SCENE)
    measured()
    runs = [(v, law, D) for v, law, sizes in variants(quick) for D in sizes]
    v = f"PM {SHIPPED_LAW}"
    if (v, SHIPPED_LAW, SHIPPED_D) not in runs:            # the shipped scene itself, in the quick sweep too
        runs.append((v, SHIPPED_LAW, SHIPPED_D))
    out = [Case(_label(v_, D), SCENE, _overrides(v_, D, law), {"variant": v_, "law": law, "D": D, "rate": RATE},
                optional=v_.startswith("FEM"), frames=(v_, law, D) == (v, SHIPPED_LAW, SHIPPED_D))
           for v_, law, D in runs]
    half, D = RATE / 2, EXTRA_SPACINGS[2]
    out.append(Case(_label(v, D, half), SCENE, _overrides(v, D, SHIPPED_LAW, half),
                    {"variant": v, "law": SHIPPED_LAW, "D": D, "rate": half}))
    if not quick:
        out += [Case(_label(ROLLERS, D), SCENE, (*_overrides(v, D, SHIPPED_LAW), *roller_overrides(D)),
                     {"variant": ROLLERS, "law": SHIPPED_LAW, "D": D, "rate": RATE}) for D in ROLLER_SPACINGS]
    return out


def rollers_table(df: pd.DataFrame) -> pd.DataFrame:
    """The rollers variant beside the point supports (the shipped law) at each of its spacings: peak [N] and
    CMOD at peak [mm], and their differences [%]."""
    base = df[df["rate [mm/s]"] == 1e3 * RATE].set_index(["variant", "D [mm]"])
    rows = []
    for D in (1e3 * d for d in ROLLER_SPACINGS):
        if (ROLLERS, D) not in base.index:
            continue
        r, p = base.loc[(ROLLERS, D)], base.loc[(f"PM {SHIPPED_LAW}", D)]
        rows.append({"D [mm]": D, "point supports peak [N]": p["peak [N]"], "rollers peak [N]": r["peak [N]"],
                     "peak difference [%]": 100 * (r["peak [N]"] / p["peak [N]"] - 1),
                     "point supports CMOD at peak [mm]": p["CMOD at peak [mm]"],
                     "rollers CMOD at peak [mm]": r["CMOD at peak [mm]"],
                     "CMOD difference [%]": 100 * (r["CMOD at peak [mm]"] / p["CMOD at peak [mm]"] - 1),
                     "rollers peak in band": r["peak in band"]})
    return pd.DataFrame(rows)


def curve(history: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """(CMOD [m], load [N] = minus the loading support's y reaction) of a run."""
    return history["cmod"].to_numpy(), -history["load"].to_numpy()


def verdict(peak: float, env: pd.DataFrame | None = None) -> tuple[bool, float]:
    """The validation metric: (peak inside the measured peak band, model-form error = the peak's distance
    to the band relative to its nearer edge, 0 inside)."""
    lo, hi = peak_band(measured() if env is None else env)
    return lo <= peak <= hi, (peak - hi) / hi if peak > hi else (peak - lo) / lo if peak < lo else 0.0


def metrics(cmod: np.ndarray, load: np.ndarray, env: pd.DataFrame | None = None) -> dict:
    """Peak load and its CMOD, the verdict (`verdict`), the peak's sampling spread (the recorded peak against
    the larger peak of every other record, even or odd: the load spikes at single records where a spring or
    element cracks, so the largest recorded load depends on the recording interval by about this much),
    and for information the loads at CMOD 0.05 and 0.1 mm, the work of fracture to CMOD_MAX and the
    fraction of the curve to CMOD_MAX inside the envelope (uniform CMOD grid, the curve taken along its
    running-maximum CMOD)."""
    env = measured() if env is None else env
    k = int(np.argmax(load))
    grid = np.linspace(0.0, CMOD_MAX, 401)[1:]
    c = np.maximum.accumulate(cmod)
    keep = np.concatenate([[True], np.diff(c) > 0])
    p = np.interp(grid, c[keep], load[keep], right=np.nan)
    lo, hi = np.interp(grid, env["cmod"], env["lo"]), np.interp(grid, env["cmod"], env["hi"])
    reach = c[-1] >= CMOD_MAX
    upto = c <= CMOD_MAX
    ok, err = verdict(float(load[k]), env)
    halves = min(load[0::2].max(), load[1::2].max()) if len(load) > 1 else load[k]
    return {"peak [N]": float(load[k]), "CMOD at peak [mm]": 1e3 * float(cmod[k]), "peak in band": ok,
            "peak sampling spread [%]": 100 * float(load[k] - halves) / float(load[k]),
            "peak at the run's end": bool(c[k] >= 0.95 * c[-1]),
            "model-form error [%]": 100 * err,
            "load at 0.05 mm [N]": float(np.interp(0.05e-3, c[keep], load[keep])),
            "load at 0.1 mm [N]": float(np.interp(0.1e-3, c[keep], load[keep])),
            "work to 0.2 mm [mJ]": 1e3 * float(np.trapezoid(load[upto], cmod[upto])) if reach else float("nan"),
            "inside envelope [%]": 100 * float(np.mean((p >= lo) & (p <= hi))) if reach else float("nan")}


def peak_band(env: pd.DataFrame) -> tuple[float, float]:
    """The measured peak band: the largest load of the lower and of the upper envelope [N]."""
    return float(env["lo"].max()), float(env["hi"].max())


def measured_summary(env: pd.DataFrame) -> dict:
    upto = env["cmod"] <= CMOD_MAX
    x = env["cmod"][upto]
    return {"peak band [N]": peak_band(env),
            "CMOD at peak [mm]": (1e3 * float(env["cmod"][env["lo"].idxmax()]), 1e3 * float(env["cmod"][env["hi"].idxmax()])),
            "work to 0.2 mm [mJ]": (1e3 * float(np.trapezoid(env["lo"][upto], x)), 1e3 * float(np.trapezoid(env["hi"][upto], x)))}


def summary(out: Path) -> str:
    """The README's opening, from the committed table `split` and the measurement."""
    sp = pd.read_csv(out / "split.csv")
    lo, hi = measured_summary(measured())["peak band [N]"]
    refs = sp.groupby("law")["cohesive reference peak [N]"].first()
    pm = sp[sp["variant"] == f"PM {SHIPPED_LAW}"].iloc[0]
    above = bool((refs > hi).all())
    finest = pd.read_csv(out / "table.csv")["D [mm]"].min() <= 1e3 * SOLVERS["PM"][1][-1] * (1 + 1e-9)
    quick = "" if finest else " (quick sweep: the other runs are at their coarsest sizes, not converged)"
    return (f"With the paper's E, f_t and G_F, the converged cohesive-crack model peaks at {fmt(refs.min())} to "
            f"{fmt(refs.max())} N for the four sourced softening laws, "
            + ("every one above" if above else "not every one above") + f" the measured {fmt(lo)} to {fmt(hi)} N: "
            "the model form contradicts the paper's claim of agreement on B4, whatever the resolution. "
            f"The particle method with the shipped {SHIPPED_LAW} law peaks at {fmt(pm['peak [N]'])} N at D = "
            f"{fmt(pm['D [mm]'])} mm, {signed(pm['against cohesive reference [%]'])} from the cohesive reference of the "
            f"same law{quick}. "
            + ("No sourced law meets the measurement, and none was fitted to it." if above else
               "Inside the band: " + ", ".join(f"{law} ({fmt(p)} N)" for law, p in refs.items() if lo <= p <= hi)
               + "; no law was fitted to it."))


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
        rows.append({"variant": m["variant"], "law": m["law"], "D [mm]": 1e3 * m["D"], "rate [mm/s]": 1e3 * m["rate"],
                     **metrics(cm, load, env),
                     "inertia ratio [%]": 100 * float(r.summary.get("inertia_ratio") or float("nan")),
                     "energy error [%]": 100 * float(r.summary["energy"]["max_rel_error"] or float("nan")),
                     "status": r.summary["status"], "wall time [s]": r.cost_s})
    df = pd.DataFrame(rows)
    write_table(df, out)
    split = error_split(df)
    write_table(split, out, "split")
    _figure(curves, env, out / "load_cmod.png")
    lo, hi = ms["peak band [N]"]
    c_lo, c_hi = ms["CMOD at peak [mm]"]
    s = split.set_index("variant")
    metric = (
        "**Validation metric (stated first, the same in tests/test_notched_beam.py): the peak load of the "
        f"converged model lies inside the measured peak band, {fmt(lo)} to {fmt(hi)} N** (the largest load of "
        f"the lower and of the upper envelope of `{DATA.name}`; measured CMOD at the peak {fmt(c_lo)} to "
        f"{fmt(c_hi)} mm). The model-form error is the peak's distance to the band relative to its nearer edge. "
        "The material values are the paper's (E, f_t, G_F, density; nu and f_c from fib Model Code 2010, see "
        "the scene) and were not adjusted to the curve; the softening laws are the sources' "
        "(particle.core.softening).")
    law_lines = []
    for law in SOFTENING:
        part = s[s["law"] == law]
        if not len(part):
            continue
        law_lines.append(f"{law}: " + "; ".join(
            f"{n} {fmt(part.loc[n, 'peak [N]'])} N at D = {fmt(part.loc[n, 'D [mm]'])} mm "
            f"(discretisation {fmt(part.loc[n, 'discretisation error [%]'])} %, model-form "
            f"{fmt(part.loc[n, 'model-form error [%]'])} %, {'inside' if part.loc[n, 'peak in band'] else 'outside'})"
            for n in part.index))
    refs = [(law, cohesive_reference(law)) for law in SOFTENING]
    above = all(r["peak [N]"] > hi for _, r in refs)
    model_form = ("The converged model form (the cohesive-crack reference, reference_fem/cohesive, Q2 at h = "
                  f"{fmt(1e3 * COHESIVE_H[1])} mm; uncertainty 3 x the change from {fmt(1e3 * COHESIVE_H[0])} mm) "
                  "peaks at " + ", ".join(f"{fmt(r['peak [N]'])} N +- {fmt(r['uncertainty [%]'])} % ({law})"
                                          for law, r in refs)
                  + f" against the measured {fmt(lo)} to {fmt(hi)} N: "
                  + ("every sourced law with the paper's E, f_t and G_F peaks above the measurement, so the model "
                     "does not reproduce B4 whatever the resolution. " if above else
                     "not every sourced law peaks above the measurement. "))
    quick_note = ("Quick sweep: coarsest sizes only, which are not converged (two particle rows in the PM's "
                  "ligament at D = 12.5 mm, where every law peaks alike before it softens), and the shipped scene "
                  f"itself (PM {SHIPPED_LAW}, D = {fmt(1e3 * SHIPPED_D)} mm, pictured below): no verdict on the "
                  "convergence of the PM or the FEM. " if quick else "")
    finding = (model_form + quick_note + "Peaks of the finest run of each solver, per law, with the change from the next coarser run "
               "(discretisation) and the distance to the measured band (model form): " + " | ".join(law_lines)
               + ". Runs whose load is largest at the end of the record (it rises again after softening, as a locking "
               "crack band does; that largest load is not a peak of the beam): "
               + (", ".join(f"{r['variant']} at D = {fmt(r['D [mm]'])} mm" for _, r in df[df["peak at the run's end"]].iterrows())
                  or "none")
               + f". The shipped law is {SHIPPED_LAW} (the scene's header gives the reason, fixed before "
               "this comparison). The verification column compares each solver's finest run with the cohesive-crack "
               "reference of the same law and supports (reference_fem/cohesive, Q2, h = 1.25 mm; its own peak is the "
               "column 'cohesive reference peak [N]').")
    notes = [metric,
             "Every run loads at 5 mm/s with a 1 ms ramp from rest (the shipped scene), no mass scaling; the "
             "column 'inertia ratio' is the largest kinetic energy / external work once the work exceeds 1 % of "
             "its final value. Supports and load act on one particle / node each: the earlier selection of the "
             "two particles either side of each point clamped the beam's rotation (issue 26) and made most of "
             "the PM's apparent mesh dependence. The FEM crack band softens line by line, each quadrature point "
             "driven by the band-averaged strain of its line across the band, and a notch is a slot of the two "
             "elements either side of its line (reference_fem/damage.py, notches.slot; its refinement on this "
             "beam, Q1 to 0.78125 mm and Q2 to 1.5625 mm: docs/model.md, the FEM crack band). The extra PM "
             "variants (printed softening modulus, beta = 4, DEM, fixed Ar) use the shipped law and the three "
             "coarser spacings. The peak is the largest recorded load (every 10 steps); the load spikes at single "
             "records where springs or elements crack, so the peak carries a sampling uncertainty, the column "
             f"'peak sampling spread' (largest of the finest runs: {split_spread(split)}), beside its "
             "discretisation error."]
    rollers = rollers_table(df)
    if len(rollers):
        write_table(rollers, out, "rollers")
        notes.append(f"Table `rollers`: B4 on rigid rollers (radius {fmt(1e3 * ROLLER_RADIUS)} mm, not stated by "
                     "Gregoire et al. 2013: chosen; penalty contact, particle/pm/contact.py) instead of held particles: two "
                     "fixed under the supports, one moving down at midspan at the scene's rate, each on the particle "
                     "the point support holds; frictionless except the left one, with Coulomb friction "
                     f"{fmt(ROLLER_FRICTION)} (chosen: it sticks, as the pin holds); the load is the loading roller's "
                     "contact force.")
    write_readme(out, NAME, TITLE, finding, quick, tables=("split", "table") + (("rollers",) if len(rollers) else ()),
                 figures=["load_cmod.png", *study_pictures(b4_shots(runs_root() / NAME / _label(f"PM {SHIPPED_LAW}", SHIPPED_D),
                                                                    out), f"runs/{NAME}/{_label(f'PM {SHIPPED_LAW}', SHIPPED_D)}")],
                 notes=notes, commands=[f"particle run studies/scenes/{SCENE} --out runs/{NAME}/shipped"],
                 headline=finding, summary=summary(out))


def split_spread(split: pd.DataFrame) -> str:
    """The two largest peak sampling spreads [%] of the finest runs (the `error_split` table), with their
    variants, as text."""
    top = split.nlargest(2, "peak sampling spread [%]")
    return ", ".join(f"{r['variant']} {fmt(r['peak sampling spread [%]'])} %" for _, r in top.iterrows())


def error_split(df: pd.DataFrame) -> pd.DataFrame:
    """Per variant (solver and law) at the scene's rate: the finest run's peak, its discretisation error
    (change from the next coarser run, relative to the finest; and every run against the finest), the cohesive reference of the same law
    (verification) and the metric against the measurement."""
    base = df[df["rate [mm/s]"] == 1e3 * RATE]
    out = []
    for variant, g in base.groupby("variant", sort=False):
        g = g.sort_values("D [mm]")
        fine = g.iloc[0]
        disc = (100 * abs(g.iloc[1]["peak [N]"] - fine["peak [N]"]) / fine["peak [N]"]) if len(g) > 1 else float("nan")
        ref = cohesive_reference(fine["law"])
        out.append({"variant": variant, "law": fine["law"], "D [mm]": fine["D [mm]"], "peak [N]": fine["peak [N]"],
                    "discretisation error [%]": disc,
                    "peaks coarse to fine [N]": " / ".join(f"{p:.0f}" for p in g["peak [N]"][::-1]),
                    "each against the finest [%]": " / ".join(f"{100 * (p - fine['peak [N]']) / fine['peak [N]']:+.1f}"
                                                              for p in g["peak [N]"][::-1]),
                    "cohesive reference peak [N]": ref["peak [N]"] if ref else float("nan"),
                    "cohesive reference uncertainty [%]": ref["uncertainty [%]"] if ref else float("nan"),
                    "against cohesive reference [%]": (100 * (fine["peak [N]"] - ref["peak [N]"]) / ref["peak [N]"]
                                                       if ref else float("nan")),
                    "peak sampling spread [%]": fine["peak sampling spread [%]"],
                    "CMOD at peak [mm]": fine["CMOD at peak [mm]"], "peak in band": fine["peak in band"],
                    "model-form error [%]": fine["model-form error [%]"],
                    "peak at the run's end": fine["peak at the run's end"]})
    return pd.DataFrame(out)


def _figure(curves: dict, env: pd.DataFrame, path: Path) -> None:
    import matplotlib.pyplot as plt
    names = list(dict.fromkeys(k[0] for k in curves))
    cols = 5
    rows = int(np.ceil(len(names) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.4 * rows), squeeze=False, sharex=True, sharey=True)
    for ax in axes.ravel()[len(names):]:
        fig.delaxes(ax)                          # a panel without a curve is no axes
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
