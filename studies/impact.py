"""Impact by a rigid body (issue 31): T1's beam struck at midspan by a falling mass
(`scenes/steel_beam_striker.toml`), the PM and the DEM against the semi-analytic reference: the
Timoshenko series of the lattice-equivalent beam (its D -> 0 limit: E and shear_factor G/2 in closed
form) coupled to the striker through the same penalty law (`particle.analytic.impact.striker_reference`),
and against the continuum Timoshenko beam (G) for the model-form part. The FEM refuses rigid bodies
(`reference_fem/capabilities.py`): it is not in the table.
"""
from __future__ import annotations

import functools
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from particle.analytic.impact import contact_duration, first_contact_peak, striker_reference
from particle.core.scene import load_scene
from .engine.cases import Case, CaseResult, Results, run_versions
from .engine.report import fmt, save, signed, write_readme, write_table

NAME = "impact"
TITLE = "Impact by a falling mass on T1's beam: PM and DEM against the coupled modal series"
INDEX = 95                      # position in the reports index
SCENE = "steel_beam_striker.toml"
T_END = 8e-3                    # s: the first contact and the first displacement peak
SCENES_DIR = Path(__file__).resolve().parent / "scenes"


def case(method: str, spacing: float, shear_factor: float = 1.0, frames: bool = False) -> Case:
    ov = [f"bodies.beam.spacing={spacing}", f"solver.t_end={T_END}", "output.history_every=1"]
    ov += [f'solver.method="{method}"'] * (method != "pm") + [f"solver.shear_factor={shear_factor:g}"] * (shear_factor != 1)
    name = f"striker_{method}_D{spacing * 1e3:g}" + f"_sf{shear_factor:g}" * (shear_factor != 1)
    return Case(name, SCENE, tuple(ov), {"method": method.upper(), "D [mm]": spacing * 1e3,
                                         "shear_factor": shear_factor}, frames=frames)


def cases(quick: bool) -> list[Case]:
    out = [case("pm", 0.02, frames=True), case("dem", 0.02)]
    return out if quick else out + [case("pm", 0.01), case("pm", 0.02, shear_factor=2.0)]


def measures(t: np.ndarray, force: np.ndarray, w: np.ndarray) -> dict[str, float]:
    """First contact's peak force [MN] and duration [ms], the displacement peak before T_END [mm]."""
    return {"peak force [MN]": 1e-6 * first_contact_peak(force), "contact duration [ms]": 1e3 * contact_duration(t, force),
            "displacement [mm]": 1e3 * float(w.max())}


def run_measures(r: CaseResult) -> tuple[np.ndarray, np.ndarray, dict[str, float]]:
    h = r.history
    t, force = h["t"].to_numpy(), -2.0 * h["contact_force"].to_numpy()          # the full beam: twice the half
    return t, force, measures(t, force, -h["load_point_v"].to_numpy())


def reference(r: CaseResult, shear_factor: float) -> tuple[np.ndarray, np.ndarray, dict[str, float]]:
    """The coupled series at the run's spacing (its K), for the lattice's shear_factor."""
    return _reference(r.scene.spacing, shear_factor)


@functools.lru_cache(maxsize=16)
def _reference(spacing: float, shear_factor: float) -> tuple[np.ndarray, np.ndarray, dict[str, float]]:
    scene = load_scene(SCENES_DIR / SCENE, [f"bodies.beam.spacing={spacing}", f"solver.shear_factor={shear_factor:g}"])
    ref = striker_reference(scene, np.linspace(0.0, T_END, 8001))
    return ref.t, ref.force, measures(ref.t, ref.force, ref.midspan)


def report(results: Results, out: Path, quick: bool) -> None:
    res = [results[c.name] for c in cases(quick)]
    bad = [r.case.name for r in res if not r.complete]
    if bad:
        raise RuntimeError(f"{NAME}: runs not complete: {', '.join(bad)}")
    rows, curves = [], []
    for r in res:
        t, f, m = run_measures(r)
        _, _, lattice = reference(r, r.case.meta["shear_factor"])
        rt, rf, continuum = reference(r, 2.0)           # shear_factor 2: the lattice's G is the continuum's
        rows.append({**r.case.meta, **m,
                     **{f"{k.split(' [')[0]} vs lattice beam [%]": 100 * (v / lattice[k] - 1) for k, v in m.items()},
                     **{f"{k.split(' [')[0]} vs Timoshenko [%]": 100 * (v / continuum[k] - 1) for k, v in m.items()},
                     "energy error [%]": 100 * float(r.summary["energy"]["max_rel_error"]),
                     "steps": int(r.summary["steps"]), "cost [s]": r.cost_s})
        curves.append((r.case.name, t, f))
    df = pd.DataFrame(rows)
    write_table(df, out)
    refs = {"lattice beam (limit), D = 20 mm": reference(res[0], 1.0), "Timoshenko (G)": reference(res[0], 2.0)}
    _figure(curves, refs, out / "fig_contact_force.png")
    pm = df.iloc[0]
    finding = (f"The PM (D = 20 mm) peaks at {fmt(pm['peak force [MN]'])} MN in a first contact of "
               f"{fmt(pm['contact duration [ms]'])} ms and deflects {fmt(pm['displacement [mm]'])} mm: "
               f"{signed(pm['peak force vs lattice beam [%]'])}, {signed(pm['contact duration vs lattice beam [%]'])} and "
               f"{signed(pm['displacement vs lattice beam [%]'])} against the coupled series of the beam the lattice is, "
               f"{signed(pm['peak force vs Timoshenko [%]'])}, {signed(pm['contact duration vs Timoshenko [%]'])} and "
               f"{signed(pm['displacement vs Timoshenko [%]'])} against the continuum Timoshenko beam (the lattice's G/2: "
               f"model form). The DEM gives {fmt(df.iloc[1]['peak force [MN]'])} MN, {fmt(df.iloc[1]['contact duration [ms]'])} ms, "
               f"{fmt(df.iloc[1]['displacement [mm]'])} mm. Energy balance within {fmt(df['energy error [%]'].max())} %.")
    notes = ["Peak force and duration of the first contact (force above 1e-3 of its peak, to its first release); "
             "displacement: the load point's peak before 8 ms. The reference couples the striker (2 x 250 kg at 5 m/s) "
             "to the Timoshenko modes through F = K max(y - w, 0), K = 2 n E b (n particles under the half plate), "
             "by solve_ivp (DOP853, rtol 1e-8; modes to a static gain of 1e-7). A beam has no local compliance "
             "under the plate, which the lattice has: the peak force, set by the high modes at the contact point, "
             "is the quantity most affected; the FEM refuses rigid bodies (not implemented, issue 31).",
             f"Runs made with {run_versions(results)}."]
    cmds = [r.case.command(f"runs/{NAME}/{r.case.name}") for r in res if r.case.frames]
    write_readme(out, NAME, TITLE, finding, quick, figures=["fig_contact_force.png"], commands=cmds, notes=notes,
                 headline=finding.split(" The DEM")[0])


def _figure(curves, refs, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    for name, t, f in curves:
        ax.plot(1e3 * t, 1e-6 * f, label=name)
    for name, (t, f, _) in refs.items():
        ax.plot(1e3 * t, 1e-6 * f, "--", label=name)
    ax.set(xlabel="t [ms]", ylabel="contact force (full beam) [MN]", xlim=(0, 3))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    save(fig, path)
