"""T1's cost: the 800-particle run with every output, and T1 against the FEM reference at equal accuracy
(every run in a fresh process; the reference is the converged FEM on three quad2 grids); CPU time
beside wall time, medians of interleaved repeats (`clock`)."""
from __future__ import annotations

import json
import os
import sys

import numpy as np
import pandas as pd

from particle.analytic.series import Beam, first_peak, midspan_response, timoshenko_modes
from particle.core.run import simulate
from particle.core.scene import load_scene
from .clock import REPEATS, clocks, interleaved, median, run_child, since
from .paths import ROOT, SCENES

PM_VARIANTS = {"as printed": (), "corrected": ("solver.shear_factor=2",)}   # corrected: lattice shear modulus = G
TOLERANCES = {"elastic": (3.0, 1.5, 1.0, 0.5, 0.2), "J2": (3.0, 1.5, 1.0, 0.5)}     # % of the reference peak
T1_SCENES = {"elastic": "steel_beam_elastic.toml", "J2": "steel_beam_plastic.toml"}
REFERENCE_GRIDS = {True: (0.04, 0.02), False: (0.04, 0.02, 0.01)}   # quick / full: FEM quad2 h [m], coarse to fine


def t1_run(scene_file: str, method: str, spacing: float, element: str = "quad2",
           extra: tuple[str, ...] = ()) -> tuple[float, float, float, int]:
    """(first peak of the load point [m], wall time [s], CPU time [s] of the whole simulate call, steps) to
    12 ms, after a warm-up run in this process. The times are measured around the call, so the set-up
    is counted once for every solver; `t1_equal_accuracy` takes the medians of interleaved repeats."""
    over = [f'solver.method="{method}"', f"bodies.beam.spacing={spacing}", "solver.t_end=0.012",
            "output.history_every=5", f'solver.fem_element="{element}"', *extra]
    simulate(load_scene(SCENES / scene_file, over[:1] + over[4:] + ["solver.t_end=1e-5"]), progress=False)   # warm-up
    start = clocks()
    res = simulate(load_scene(SCENES / scene_file, over), progress=False)
    wall, cpu = since(start)
    return first_peak(res.t, -res.columns["load_point_v"])[0], wall, cpu, res.summary["steps"]


def _fresh_t1_run(*args) -> tuple[float, float, float, int]:
    """`t1_run` in a fresh process (``--t1-run``): no run leaves caches or memory to the next."""
    r, _, _ = run_child([sys.executable, "-m", "studies.bench", "--t1-run", json.dumps(args)], cwd=ROOT)
    return tuple(json.loads(r.stdout.strip().splitlines()[-1]))


def equal_accuracy_cases(quick: bool) -> list[tuple[str, float, str, str]]:
    """(method, spacing [m], FEM element or "-", PM variant or "-") of the candidate runs; the reference grids
    (FEM quad2 at REFERENCE_GRIDS) run apart, the coarser of them are candidates too."""
    pm = (0.04, 0.02) + (() if quick else (0.01, 0.005))
    fem = [("quad1", 0.04)] + ([] if quick else [("quad1", 0.02), ("quad1", 0.01)])
    return ([("pm", s, "-", v) for v in PM_VARIANTS for s in pm] + [("fem", s, e, "-") for e, s in fem]
            + [("fem", s, "quad2", "-") for s in REFERENCE_GRIDS[quick][:-1]])


def t1_equal_accuracy(quick: bool, run=None, repeats: int = REPEATS) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """T1 elastic and J2, each run in a fresh process, `repeats` interleaved rounds of every run (medians
    of the wall and CPU times; the peak is the same in every round): first peak of the load point against
    the converged FEM (quad2 on REFERENCE_GRIDS, the finest the reference, its uncertainty by
    `gci.verdict`: the GCI on three grids in the asymptotic range, else 3 x their spread), times, and
    per tolerance the cheapest run of each method within it. The elastic runs also carry their
    difference from the Timoshenko series (model form of the beam theory, not the judge).
    Returns (runs, references, ratios)."""
    from studies.engine.gci import verdict
    run = run or _fresh_t1_run
    beam = Beam(L=3.2, h=0.2, b=0.1, E=2e11, nu=0.3, rho=7850.0)
    t = np.linspace(0, 0.04, 40001)
    series = first_peak(t, midspan_response(timoshenko_modes(beam), t, [0, 2.5e-3, 5e-3], [0, 1e6, 0]))[0]
    cases = {}
    for kind, scene_file in T1_SCENES.items():
        for h in REFERENCE_GRIDS[quick]:
            cases[kind, "fem", h, "quad2", "-"] = (scene_file, "fem", h, "quad2")
        for method, spacing, element, variant in equal_accuracy_cases(quick):
            cases.setdefault((kind, method, spacing, element, variant),
                             (scene_file, method, spacing, "quad2" if element == "-" else element,
                              PM_VARIANTS.get(variant, ())))
    done = {}
    for key, results in interleaved(cases, run, repeats).items():
        done[key] = (results[0][0], median([r[1] for r in results]), median([r[2] for r in results]), results[0][3])
        print(f"  T1 {' '.join(map(str, key))}: peak {1e3 * done[key][0]:.4f} mm, {done[key][2]:.2f} s CPU, "
              f"{done[key][1]:.2f} s wall", file=sys.stderr)
    rows, refs = [], []
    for kind in T1_SCENES:
        grid = {h: done[kind, "fem", h, "quad2", "-"] for h in REFERENCE_GRIDS[quick]}
        v = verdict([*grid], [p for p, _, _, _ in grid.values()])
        finest = REFERENCE_GRIDS[quick][-1]
        ref = grid[finest][0]
        refs.append({"case": kind, "reference": f"FEM quad2 h = {1e3 * finest:.0f} mm",
                     "peak_mm": 1e3 * ref, "uncertainty_pct": v["uncertainty [%]"],
                     "uncertainty_rule": v["uncertainty rule"], "grids_mm": " / ".join(f"{1e3 * h:.0f}" for h in grid),
                     "wall_s": grid[finest][1], "cpu_s": grid[finest][2],
                     "series_peak_mm": 1e3 * series if kind == "elastic" else np.nan,
                     "reference_minus_series_pct": 100 * (ref / series - 1) if kind == "elastic" else np.nan})
        for method, spacing, element, variant in equal_accuracy_cases(quick):
            pk, wall, cpu, steps = done[kind, method, spacing, element, variant]
            rows.append({"case": kind, "method": method, "variant": variant, "element": element, "spacing_m": spacing,
                         "peak_mm": 1e3 * pk, "error_pct": 100 * (pk / ref - 1), "wall_s": wall, "cpu_s": cpu,
                         "steps": steps, "repeats": repeats,
                         "series_error_pct": 100 * (pk / series - 1) if kind == "elastic" else np.nan})
    runs, refs = pd.DataFrame(rows), pd.DataFrame(refs)
    return runs, refs, equal_accuracy_ratios(runs, refs)


def equal_accuracy_ratios(runs: pd.DataFrame, refs: pd.DataFrame | None = None,
                          tolerances: dict[str, tuple[float, ...]] | None = None) -> pd.DataFrame:
    """Per case, PM variant ("either" = the cheapest of both) and tolerance: the cheapest PM run and the
    cheapest FEM run (and quad2 run) in CPU time within the tolerance of the reference, FEM / PM CPU time
    (and wall time beside), which method reaches it, and whether the tolerance lies above 3 x the
    reference's uncertainty (`judged`)."""
    ratios = []
    best = lambda d: d.loc[d["cpu_s"].idxmin()] if len(d) else None
    label = lambda r: ("none" if r is None else f"D = {1e3 * r['spacing_m']:g} mm" if r["method"] == "pm"
                       else f"{r['element']} h = {1e3 * r['spacing_m']:g} mm")
    over = lambda f, p, col: f[col] / p[col] if p is not None and f is not None else np.nan
    unc = {} if refs is None else dict(zip(refs["case"], refs["uncertainty_pct"]))
    for kind, g in runs.groupby("case", sort=False):
        variants = list(g.loc[g["method"] == "pm", "variant"].unique())
        for variant in variants + ["either"]:
            for tol in (tolerances or TOLERANCES).get(kind, ()):
                ok = g[g["error_pct"].abs() <= tol]
                pm = ok[(ok["method"] == "pm") & (ok["variant"].isin(variants if variant == "either" else [variant]))]
                fem = ok[ok["method"] == "fem"]
                p, f, f2 = best(pm), best(fem), best(fem[fem["element"] == "quad2"])
                ratios.append({"case": kind, "pm_variant": variant, "tolerance_pct": tol,
                               "cheapest_pm": label(p) + (f" ({p['variant']})" if variant == "either" and p is not None
                                                          else ""),
                               "pm_s": p["cpu_s"] if p is not None else np.nan,
                               "pm_wall_s": p["wall_s"] if p is not None else np.nan, "cheapest_fem": label(f),
                               "fem_s": f["cpu_s"] if f is not None else np.nan,
                               "fem_wall_s": f["wall_s"] if f is not None else np.nan,
                               "fem_over_pm": over(f, p, "cpu_s"), "fem_over_pm_wall": over(f, p, "wall_s"),
                               "fem_quad2_over_pm": over(f2, p, "cpu_s"),
                               "reached_by": {(True, True): "both", (True, False): "PM only", (False, True): "FEM only",
                                              (False, False): "neither"}[(p is not None, f is not None)],
                               "judged": bool(tol > 3 * unc.get(kind, 0.0))})
    return pd.DataFrame(ratios)


def equal_accuracy_speedup(ratio: pd.DataFrame, column: str = "fem_over_pm") -> float:
    """The smallest FEM / PM (`column`: CPU time, or "fem_over_pm_wall") over the judged tolerances that the PM
    (either variant) reaches: inf where only the PM reaches one, NaN where it reaches none."""
    r = ratio[(ratio["pm_variant"] == "either") & ratio["judged"] & ratio["reached_by"].isin(("both", "PM only"))]
    return float(r[column].fillna(np.inf).min()) if len(r) else float("nan")


def t1_timing(repeats: int = 7) -> dict:
    """T1 elastic, 800 particles, 40 ms with every output file: median total CPU and wall time (set-up,
    time loop, history, summary, frames) and output share in this process (compiled code warm) over
    `repeats` (at least REPEATS), with the median CPU time of each phase as summary.json states it (set-up,
    time loop, finish) and the last run's set-up and loop (wall time); fresh processes with numba's cache
    warm, REPEATS of them (medians), and one with an empty compilation cache (the one-off compile, about a
    minute: once)."""
    import tempfile
    scene = SCENES / "steel_beam_elastic.toml"
    simulate(load_scene(scene, ["solver.t_end=1e-4"]), out_dir=tempfile.mkdtemp(), progress=False)
    walls, cpus, shares, writing, phases = [], [], [], [], []
    for _ in range(max(repeats, REPEATS)):
        with tempfile.TemporaryDirectory() as out:
            start = clocks()
            res = simulate(load_scene(scene), out_dir=out, progress=False)
            wall, cpu = since(start)
            walls.append(wall)
            cpus.append(cpu)
            shares.append(res.summary["output_time_s"]["total"] / wall)
            writing.append(res.summary["output_time_s"]["writing"] / wall)
            phases.append(res.summary["cpu_time_s"])
    code = (f"from particle.core.run import simulate; "
            f"from particle.core.scene import load_scene; import tempfile; "
            f"simulate(load_scene({str(scene)!r}), out_dir=tempfile.mkdtemp(), progress=False)")
    fresh = {"cold": [], "warm": []}
    for label, cache in [("cold", tempfile.mkdtemp())] + [("warm", None)] * REPEATS:
        env = {**os.environ, **({"NUMBA_CACHE_DIR": cache} if cache else {})}
        fresh[label].append(run_child([sys.executable, "-c", code], env=env, cwd=ROOT)[1:])
    return {"total_s": median(cpus), "total_wall_s": median(walls), "output_share": median(shares),
            "kernel": res.summary["choices"]["kernel"], "setup_wall_s": res.summary["time_s"]["setup"],
            "writing_share": median(writing), "repeats": len(walls),
            "steps": res.summary["steps"], "loop_wall_s": res.summary["time_s"]["loop"],
            **{f"{p}_cpu_s": median([c[p] for c in phases]) for p in ("setup", "loop", "finish")},
            "process_cold_cache_s": fresh["cold"][0][1], "process_cold_cache_wall_s": fresh["cold"][0][0],
            "process_warm_cache_s": median([c for _, c in fresh["warm"]]),
            "process_warm_cache_wall_s": median([w for w, _ in fresh["warm"]])}
