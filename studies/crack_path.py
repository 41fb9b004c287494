"""Crack paths on the lattice (issue 26, item 6): an off-centre notched beam (`scenes/notched_beam_offset.toml`,
B4's beam, material and fib MC2010 bilinear law, the notch 25 mm off midspan), where the continuum's crack kinks
toward the load. A regular lattice biases a crack toward its own lines (Schlangen & Garboczi 1996); this study
measures by how much.

- The continuum's kink: K_I, K_II of the elastic notched beam (`reference_fem.lefm`: plane-stress 6-node
  triangles, the notch a slit, displacement correlation at the tip; checked against Srawley's K_I of the
  centred notch in tests/test_crack_path.py), the kink angle of the maximum tangential stress criterion.
- The paths: the PM at beta = 1 and 4 (D = 3.125 and 1.5625 mm; quick: 6.25 mm) and the FEM crack band
  (Q1, h = 6.25 and 3.125 mm; quick: 6.25 mm), from the damaged bonds (PM: largest tensile strain past
  f_t / E) or elements (FEM: damage > 0) of the last frame. The path: per row of the lattice (FEM: of
  elements) above the tip, the mean x of the damaged set weighted by its dissipated energy density
  (`plastic_work`; FEM: damage); the angle of the line through the tip fitted to those points, from the
  notch's line, positive toward the load, over the first NEAR_TIP of the ligament and overall (to
  OVERALL of the ligament, below the compression zone under the load).
- The load it costs: peak load and CMOD at peak of every run, against the cohesive-crack reference on the
  straight (vertical) ligament above the notch, the path of a lattice that does not kink (reference_fem.cohesive,
  Q2 at two sizes). The cohesive reference takes only a vertical interface (its two structured meshes meet
  on x = x_n), so the continuum's kinked path is not run in it.
"""
from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import matplotlib.pyplot as plt
import meshio
import numpy as np
import pandas as pd

from particle.core.scene import load_scene
from .engine.cases import Case, CaseResult, Results, require_scene, run_versions, runs_root
from .engine.report import fmt, save, signed, write_readme, write_table

NAME = "crack_path"
TITLE = "Crack paths on the lattice: an off-centre notched beam, the PM at beta = 1 and 4 against the continuum's kink"
INDEX = 72                      # position in the reports index
SCENE = "notched_beam_offset.toml"
PM_D = {True: (0.00625,), False: (0.003125, 0.0015625)}          # quick, full
FEM_H = {True: (0.00625,), False: (0.00625, 0.003125)}
BETAS = (1.0, 4.0)
LEFM_H = (0.005, 0.0025)        # m: the K extraction's two global sizes (tip elements h / 2^12)
K_ACCURACY = 0.01               # K_I, K_II each within 1 % (K_I against Srawley's formula, tests/test_crack_path.py)
COHESIVE_H = {True: (0.005, 0.0025), False: (0.0025, 0.00125)}
NEAR_TIP = 0.4                  # the first part of the ligament (10 mm of 25 mm) for the angle near the tip
OVERALL = 0.8                   # the path's angle overall: to 0.8 of the ligament (20 mm)
OPEN = 10.0                     # the open crack: bonds strained past OPEN f_t / E (the measure's sensitivity)


def _case(method: str, size: float, beta: float = 1.0) -> Case:
    ov = [f"bodies.beam.spacing={size}"]
    if method == "pm":
        ov += [f"solver.beta={beta}"] * (beta != 1.0)
        name, meta = f"pm_b{beta:g}_D{size * 1e3:g}", {"solver": f"PM beta {beta:g}", "beta": beta}
    else:
        ov += ['solver.method="fem"', 'solver.fem_element="quad1"']
        name, meta = f"fem_q1_h{size * 1e3:g}", {"solver": "FEM Q1", "beta": math.nan}
    return Case(name, SCENE, tuple(ov), {**meta, "D or h [mm]": size * 1e3}, frames=True)


def cases(quick: bool) -> list[Case]:
    require_scene(SCENE)
    return [_case("pm", d, b) for b in BETAS for d in PM_D[quick]] + [_case("fem", h) for h in FEM_H[quick]]


@functools.cache
def continuum() -> dict:
    """K_I, K_II per newton at the two sizes LEFM_H, the MTS kink angle toward the load [deg] and its uncertainty:
    3 x the change between the sizes plus the change of the angle when K_II / K_I is off by 2 K_ACCURACY."""
    from reference_fem.lefm import mts_kink_angle, tip_factors
    coarse, fine = (tip_factors(load_scene(require_scene(SCENE)), h) for h in LEFM_H)
    grid = 3.0 * abs(fine.toward_load_deg - coarse.toward_load_deg)
    off = max(abs(math.degrees(mts_kink_angle(fine.k_i, fine.k_ii * f) - fine.theta))
              for f in (1 - 2 * K_ACCURACY, 1 + 2 * K_ACCURACY))
    return {"K_I per N [Pa m^0.5]": fine.k_i, "K_II per N [Pa m^0.5]": fine.k_ii, "K_II / K_I": fine.ratio,
            "kink angle [deg]": fine.toward_load_deg, "grid uncertainty [deg]": grid, "extraction uncertainty [deg]": off,
            "uncertainty [deg]": grid + off, "tip element [m]": fine.h_tip}


@functools.cache
def straight_ligament(quick: bool) -> tuple[dict, pd.DataFrame]:
    """The cohesive-crack reference on the vertical ligament above the notch (the scene's law): peak [N], CMOD
    at peak [mm] at the finer size, the uncertainty of the peak [%] (3 x the change from the coarser); its curve."""
    from reference_fem.cohesive import run
    scene = load_scene(require_scene(SCENE))
    (_, coarse), (curve, fine) = (run(scene, None, h) for h in COHESIVE_H[quick])
    pk = fine["peak_load_N"]
    return {"peak [N]": pk, "CMOD at peak [mm]": 1e3 * fine["cmod_at_peak_m"], "h [mm]": 1e3 * COHESIVE_H[quick][1],
            "uncertainty [%]": 300 * abs(pk - coarse["peak_load_N"]) / pk}, curve


def last_frame(folder: Path) -> Path:
    """The last frame listed in folder/frames.pvd."""
    files = [d.get("file") for d in ET.parse(folder / "frames.pvd").getroot().iter("DataSet")]
    return folder / files[-1]


def damaged_set(vtu: Path, f_t: float, E: float, open_only: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centres (n, 2) [m], weights, segments (n, 2, 2) [m] or the cells' centres) of the damaged bonds of a PM
    frame (largest tensile strain > f_t / E, weight the dissipated energy density) or the damaged cells of an
    FEM frame (damage > 0, weight the damage); `open_only`: the open crack alone, bonds past OPEN f_t / E or
    cells of damage > 0.9, each of weight 1."""
    m = meshio.read(vtu)
    pts = m.points[:, :2]
    if "max_tensile_strain" in m.cell_data:
        block = next(i for i, c in enumerate(m.cells) if c.type == "line")
        seg = pts[m.cells[block].data]
        k, w = m.cell_data["max_tensile_strain"][block], m.cell_data["plastic_work"][block]
        hit = k > (OPEN if open_only else 1.0) * f_t / E
        w = np.ones(hit.sum()) if open_only else np.maximum(w[hit], 0.0)
        return seg[hit].mean(axis=1), w, seg[hit]
    cent, wts = [], []
    for i, c in enumerate(m.cells):
        d = m.cell_data["damage"][i]
        hit = np.nan_to_num(d) > (0.9 if open_only else 0.0)
        cent.append(pts[c.data[hit]].mean(axis=1))
        wts.append(np.ones(hit.sum()) if open_only else d[hit])
    cent = np.concatenate(cent)
    return cent, np.concatenate(wts), cent


def path_points(centres: np.ndarray, weights: np.ndarray, tip: tuple[float, float], row: float) -> np.ndarray:
    """(y, x) per row of height `row` above the tip: the weighted mean x of the damaged set in that row
    (rows without damage, or without weight, left out)."""
    c, w = np.asarray(centres), np.asarray(weights, float)
    above = c[:, 1] > tip[1]
    c, w = c[above], w[above]
    rows = np.floor((c[:, 1] - tip[1]) / row + 1e-9).astype(int)
    out = []
    for r in np.unique(rows):
        sel = rows == r
        if w[sel].sum() > 0.0:
            out.append((tip[1] + (r + 0.5) * row, float(np.average(c[sel, 0], weights=w[sel]))))
    return np.array(out).reshape(-1, 2)


def path_angle(points: np.ndarray, tip: tuple[float, float], reach: float, toward: float) -> float:
    """Angle [deg] from the vertical of the line through the tip fitted (least squares in x) to the path's (y, x)
    with 0 < y - tip_y <= reach; positive toward the side sign(toward) (the load's side: +1 for +x). NaN without
    a point."""
    dy, dx = points[:, 0] - tip[1], points[:, 1] - tip[0]
    use = (dy > 0.0) & (dy <= reach)
    if not use.any():
        return math.nan
    slope = float(np.sum(dx[use] * dy[use]) / np.sum(dy[use] ** 2))
    return round(math.degrees(math.atan(slope)) * math.copysign(1.0, toward), 6) + 0.0    # to 1e-6 deg, no -0


def _geometry(scene) -> tuple[tuple[float, float], float, float]:
    """(notch tip, ligament [m], the load's side relative to the notch)."""
    notch = next(iter(scene.notches.values()))
    tip = (notch.end[0], max(notch.start[1], notch.end[1]))
    body = next(iter(scene.bodies.values()))
    load = next(s for s in scene.supports.values() if s.velocity != (0.0, 0.0))
    return tip, body.origin[1] + body.size[1] - tip[1], load.select.span[0] - tip[0]


def measure(r: CaseResult) -> dict:
    """Path angles, peak load and CMOD at peak of one run, and its damaged set for the figures."""
    scene = r.scene
    tip, lig, side = _geometry(scene)
    res = lambda reach: math.degrees(math.atan(0.5 * scene.spacing / reach))
    mat = next(iter(scene.materials.values()))
    frame = last_frame(runs_root() / NAME / r.case.name)
    cen, w, seg = damaged_set(frame, mat.params["tensile_strength"], mat.E)
    pts = path_points(cen, w, tip, scene.spacing)
    opened = path_points(*damaged_set(frame, mat.params["tensile_strength"], mat.E, True)[:2], tip, scene.spacing)
    h = r.history
    k = int(np.argmax(-h["load"].to_numpy()))
    return {"near tip [deg]": path_angle(pts, tip, NEAR_TIP * lig, side),
            "overall [deg]": path_angle(pts, tip, OVERALL * lig, side),
            "open crack overall [deg]": path_angle(opened, tip, OVERALL * lig, side),
            "near tip resolution [deg]": res(NEAR_TIP * lig), "overall resolution [deg]": res(OVERALL * lig),
            "peak [N]": float(-h["load"].iloc[k]), "CMOD at peak [mm]": 1e3 * float(h["cmod"].iloc[k]),
            "damaged": int(len(cen)), "_points": pts, "_segments": seg, "_weights": w, "_curve": (h["cmod"].to_numpy(), -h["load"].to_numpy())}


def summary(out: Path) -> str:
    """The README's opening, from the committed tables `table` and `continuum`."""
    t, k = pd.read_csv(out / "table.csv"), pd.read_csv(out / "continuum.csv").iloc[0]
    pm = t[t.solver.str.startswith("PM")]
    fine = pm[pm["D or h [mm]"] == pm["D or h [mm]"].min()]
    runs = " and ".join(f"{fmt(r['path angle overall [deg]'])} deg at beta = {r['beta']:g}" for _, r in fine.iterrows())
    loads = " and ".join(signed(v) for v in fine["peak vs straight cohesive [%]"])
    coarse = pm[pm["D or h [mm]"] == pm["D or h [mm]"].max()]
    shrinks = len(coarse) == len(fine) and bool((coarse["bias overall [deg]"].abs().values
                                                  > fine["bias overall [deg]"].abs().values).all())
    trend = ("The bias shrinks from D = " + fmt(coarse["D or h [mm]"].iloc[0]) + " mm but has not converged."
             if shrinks and len(pm["D or h [mm]"].unique()) > 1 else "No resolution study backs these angles.")
    return (f"The continuum's crack kinks {fmt(k['kink angle [deg]'])} +- {fmt(k['uncertainty [deg]'])} deg toward the "
            f"load, while the PM's crack at D = {fmt(fine['D or h [mm]'].iloc[0])} mm runs at {runs} "
            f"(+- {fmt(fine['+- overall [deg]'].max())} deg): the lattice bends the crack toward its own lines, and "
            f"less at beta = 4. {trend} The load it costs is not resolved: the PM's peaks differ from the "
            f"straight-path cohesive load by {loads}, the size of its error on B4, whose path is straight.")


def report(results: Results, out: Path, quick: bool) -> None:
    res = [results[c.name] for c in cases(quick)]
    bad = [c.name for c, r in zip(cases(quick), res) if r is None or not r.complete]
    if bad:
        raise RuntimeError(f"{NAME}: runs not complete: {', '.join(bad)}")
    kink, (straight, straight_curve) = continuum(), straight_ligament(quick)
    rows, draw = [], []
    for r in res:
        m = measure(r)
        draw.append((r.case, m))
        rows.append({"solver": r.case.meta["solver"], "beta": r.case.meta["beta"], "D or h [mm]": r.case.meta["D or h [mm]"],
                     "path angle near tip [deg]": m["near tip [deg]"], "+- near tip [deg]": m["near tip resolution [deg]"],
                     "path angle overall [deg]": m["overall [deg]"], "+- overall [deg]": m["overall resolution [deg]"],
                     "open crack only, overall [deg]": m["open crack overall [deg]"],
                     "continuum kink [deg]": kink["kink angle [deg]"],
                     "bias near tip [deg]": m["near tip [deg]"] - kink["kink angle [deg]"],
                     "bias overall [deg]": m["overall [deg]"] - kink["kink angle [deg]"],
                     "peak [N]": m["peak [N]"], "CMOD at peak [mm]": m["CMOD at peak [mm]"],
                     "peak vs straight cohesive [%]": 100 * (m["peak [N]"] / straight["peak [N]"] - 1),
                     "damaged bonds or elements": m["damaged"], "wall time, loaded machine [s]": r.cost_s})
    df = pd.DataFrame(rows)
    fem = df[df.solver == "FEM Q1"].iloc[-1]
    df["peak vs finest FEM [%]"] = 100 * (df["peak [N]"] / fem["peak [N]"] - 1)
    df["peak change from coarser [%]"] = 100 * df.groupby("solver")["peak [N]"].pct_change()
    fem = df[df.solver == "FEM Q1"].iloc[-1]
    write_table(df, out)
    write_table(pd.DataFrame([{**kink, "MTS": "Erdogan & Sih 1963"}]), out, "continuum")
    write_table(pd.DataFrame([{"path": "straight ligament above the notch (vertical)", **straight}]), out, "cohesive")
    tip, lig, _ = _geometry(res[0].scene)
    _damage_figure(draw, tip, kink["kink angle [deg]"], out / "fig_damaged.png")
    _paths_figure(draw, tip, lig, kink["kink angle [deg]"], out / "fig_paths.png")
    _curves_figure(draw, straight_curve, out / "fig_load_cmod.png")
    pm = df[df.solver.str.startswith("PM")]
    fine, coarse = pm.groupby("solver").last(), pm.groupby("solver").first()
    at = lambda t, col: " and ".join(f"{fmt(r[col])} +- {fmt(r['+- ' + col.split('angle ')[1]])} deg (beta = {r['beta']:g})"
                                     for _, r in t.iterrows())
    resolved = len(PM_D[quick]) > 1
    lead = ("Quick sweep (D = h = 6.25 mm only, four particle rows in the ligament, no resolution study), lattice bias"
            if quick else "Lattice bias")
    finding = (f"{lead}: the continuum's crack kinks {fmt(kink['kink angle [deg]'])} +- "
               f"{fmt(kink['uncertainty [deg]'])} deg toward the load (K_II / K_I = {fmt(kink['K_II / K_I'])}, maximum "
               f"tangential stress), while the PM's damaged bonds at D = {fmt(fine['D or h [mm]'].iloc[0])} mm run at "
               f"{at(fine, 'path angle overall [deg]')} over {OVERALL * lig * 1e3:g} mm of the ligament (near the tip "
               f"{at(fine, 'path angle near tip [deg]')}), a bias of "
               f"{' and '.join(fmt(kink['kink angle [deg]'] - v) for v in fine['path angle overall [deg]'])} deg"
               + (f" that is not yet converged (D = {fmt(coarse['D or h [mm]'].iloc[0])} mm: "
                  f"{at(coarse, 'path angle overall [deg]')}). " if resolved else ". ")
               + f"The FEM crack band (Q1, h = {fmt(fem['D or h [mm]'])} mm, a lattice of its own) runs at "
               f"{fmt(fem['path angle overall [deg]'])} +- {fmt(fem['+- overall [deg]'])} deg overall, "
               f"{fmt(fem['path angle near tip [deg]'])} +- {fmt(fem['+- near tip [deg]'])} deg near the tip, its open crack "
               f"(damage > 0.9) at {fmt(fem['open crack only, overall [deg]'])} deg: no unbiased path either. "
               f"Peak loads: PM {' and '.join(fmt(v) for v in fine['peak [N]'])} N (beta = {' and '.join(f'{b:g}' for b in BETAS)}"
               + (f"; {' and '.join(signed(v) for v in fine['peak change from coarser [%]'])} from D = "
                  f"{fmt(coarse['D or h [mm]'].iloc[0])} mm), FEM {fmt(fem['peak [N]'])} N "
                  f"({signed(fem['peak change from coarser [%]'])} from the coarser mesh)" if resolved else
                  f"), FEM {fmt(fem['peak [N]'])} N")
               + f", the cohesive reference on the straight ligament {fmt(straight['peak [N]'])} N "
               f"+- {fmt(straight['uncertainty [%]'])} %: the PM's peaks differ from the straight path's load by "
               f"{' and '.join(signed(v) for v in fine['peak vs straight cohesive [%]'])}"
               + (", of the order of the PM's own difference on B4 (notes) and of beta = 4's change with D" if resolved else "")
               + ": the load a path costs is not resolved here.")
    notes = [
        "Path angles are from the notch's line (vertical), positive toward the load; the continuum's kink from "
        "K_I, K_II of the elastic beam (reference_fem/lefm.py, 6-node triangles with 12 bisections at the tip; "
        f"uncertainty 3 x the change between h = {LEFM_H[0] * 1e3:g} and {LEFM_H[1] * 1e3:g} mm, plus the angle's change for "
        f"K_II / K_I off by {200 * K_ACCURACY:g} %, K_I and K_II each within {100 * K_ACCURACY:g} % as K_I is of Srawley's "
        "formula for the centred notch) by "
        "theta = 2 atan[(K_I - sqrt(K_I^2 + 8 K_II^2)) / (4 K_II)] (Erdogan & Sih 1963). A path angle is the "
        f"least-squares line through the tip of the weighted mean x of each row's damaged set, over the first "
        f"{NEAR_TIP:g} (near tip) and {OVERALL:g} (overall) of the ligament, at the last frame (t_end, CMOD about "
        "0.2 mm: well past the peak). The +- columns are the resolution of that angle on the lattice, "
        "atan(D / 2 / reach): half a column at the end of the reach. The column 'open crack only' repeats the overall "
        f"angle on the open crack alone (bonds past {OPEN:g} f_t / E, FEM damage > 0.9, unweighted): the measure's "
        "sensitivity to what counts as the crack.",
        "The load it costs: the cohesive reference (reference_fem.cohesive, Q2, the scene's bilinear law) takes only "
        "a vertical interface, so it gives the load of the straight path the beta = 1 lattice follows, not of the "
        "kinked one; the continuum's load on its own path is not computed here. The FEM crack band (Q1, structured "
        "mesh) is a second lattice of its own: its path is biased by its element rows and columns too. On B4, whose "
        "continuum path is straight, the PM at beta = 1 peaks at 1225 / 1223 N (D = 3.125 / 1.5625 mm, "
        "studies/scenes/notched_beam_b4.toml) against the cohesive reference's 1255 N (bilinear, reports/validation): "
        "2.5 % below it with no kink to miss, the baseline against which the offset beam's differences are to be read.",
        f"Runs made with {run_versions(results)}."]
    cmds = [r.case.command(f"runs/{NAME}/{r.case.name}") for r in res]
    write_readme(out, NAME, TITLE, finding, quick, tables=("table", "continuum", "cohesive"),
                 figures=["fig_damaged.png", "fig_paths.png", "fig_load_cmod.png"], commands=cmds, notes=notes,
                 summary=summary(out))


def _kink_line(ax, tip, angle_deg: float, reach: float) -> None:
    t = math.radians(angle_deg)
    ax.plot([1e3 * tip[0], 1e3 * (tip[0] + reach * math.tan(t))], [1e3 * tip[1], 1e3 * (tip[1] + reach)], "k--", lw=1.2,
            label=f"continuum kink {angle_deg:.1f} deg")


def _damage_figure(draw, tip, kink: float, path: Path) -> None:
    """One panel per run on shared axes: the notch, the damaged bonds (segments) or elements (squares) shaded by
    their weight over the run's largest, the measured path and the continuum's kink."""
    from matplotlib.collections import LineCollection
    n = len(draw)
    ncol = min(n, 3)
    nrow = -(-n // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.6 * nrow), sharex=True, sharey=True, squeeze=False)
    for ax in axes.flat[n:]:
        fig.delaxes(ax)                          # a panel without a case is no axes
    for ax, (case, m) in zip(axes.flat, draw):
        seg, w = m["_segments"], m["_weights"]
        shade = w / w.max() if len(w) and w.max() > 0 else np.zeros(len(w))
        if seg.ndim == 3:
            ax.add_collection(LineCollection(1e3 * seg, array=shade, cmap="Reds", clim=(-0.2, 1.0), lw=1.4))
        else:
            ax.scatter(1e3 * seg[:, 0], 1e3 * seg[:, 1], c=shade, cmap="Reds", vmin=-0.2, vmax=1.0, marker="s", s=12)
        ax.plot([1e3 * tip[0]] * 2, [0.0, 1e3 * tip[1]], "k-", lw=2.5, label="notch")
        p = m["_points"]
        ax.plot(1e3 * np.r_[tip[0], p[:, 1]], 1e3 * np.r_[tip[1], p[:, 0]], "b.-", ms=4, lw=0.8, label="measured path")
        _kink_line(ax, tip, kink, 25e-3)
        ax.set(title=f"{case.meta['solver']}, {case.meta['D or h [mm]']:g} mm", xlabel="x [mm]", ylabel="y [mm]",
               xlim=(40, 110), ylim=(0, 50), aspect="equal")
        ax.legend(fontsize=7, loc="lower right")
    save(fig, path)


def _paths_figure(draw, tip, lig: float, kink: float, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(5.0, 4.2))
    for case, m in draw:
        p = m["_points"]
        ax.plot(1e3 * np.r_[tip[0], p[:, 1]], 1e3 * np.r_[tip[1], p[:, 0]], "o-", ms=3,
                label=f"{case.meta['solver']}, {case.meta['D or h [mm]']:g} mm")
    _kink_line(ax, tip, kink, lig)
    ax.set(xlabel="x [mm]", ylabel="y [mm]", xlim=(50, 95), ylim=(20, 50), aspect="equal",
           title="crack paths: weighted mean x of each row's damage")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    save(fig, path)


def _curves_figure(draw, straight: pd.DataFrame, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    for case, m in draw:
        cmod, load = m["_curve"]
        ax.plot(1e3 * cmod, load, label=f"{case.meta['solver']}, {case.meta['D or h [mm]']:g} mm")
    ax.plot(1e3 * straight.cmod_m, straight.load_N, "k--", lw=1.4, label="cohesive reference, straight ligament")
    ax.set(xlabel="CMOD [mm]", ylabel="load [N]", xlim=(0, 0.25), title="load against CMOD")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    save(fig, path)
