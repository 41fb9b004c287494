"""Benchmark: bond-kernel throughput of the structured and bond-list kernels against the machine's
memory bandwidth (STREAM triad, same run), bytes per bond with a bytes-moved model, a large scene's
set-up and steps, T1's cost, and T1 against the FEM reference at equal accuracy, each beside its target.

    python -m studies.bench [--quick] [--sizes 1e3,1e5] [--big N] [--no-accuracy] [--out reports/performance]

Writes targets.csv/.md, table.csv/.md, equal_accuracy*.csv/.md, runs.json, throughput.png and README.md.
Run it on a quiet machine: the load average at the start is written beside the numbers.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numba as nb
import numpy as np
import pandas as pd

from particle.model import build_model
from particle.output import atomic_write_text, peak_memory_mb
from particle.run import simulate
from particle.scene import load_scene, parse_scene
from particle.timestep import stable_dt
from reference_fem.series import Beam, first_peak, midspan_response, timoshenko_modes

ROOT = Path(__file__).resolve().parents[1]
LARGE = 90_000          # "1e5 particles or more": the 316 x 316 block holds 99856
SCENES = ROOT / "studies" / "scenes"
MATERIALS = {
    "elastic": {"model": "elastic", "E": 2e11, "nu": 0.3, "density": 7850.0},
    "elastoplastic": {"model": "elastoplastic", "E": 2e11, "nu": 0.3, "density": 7850.0, "yield_stress": 3e8},
    "softening": {"model": "concrete", "E": 2e10, "nu": 0.2, "density": 2500.0, "tensile_strength": 2e6,
                  "compressive_strength": 2e7, "softening_modulus": 1e8},
}


@nb.njit(cache=True, parallel=True)
def _triad(a, b, c, s):
    for i in nb.prange(a.shape[0]):
        a[i] = b[i] + s * c[i]


def stream_triad(threads: int = 1, n: int = 20_000_000, repeat: int = 5) -> float:
    """STREAM triad a = b + s c on `threads` threads; bandwidth [GB/s] counting 3 x 8 bytes per element (median)."""
    nb.set_num_threads(threads)
    a, b, c = np.zeros(n), np.random.rand(n), np.random.rand(n)
    _triad(a, b, c, 3.0)
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        _triad(a, b, c, 3.0)
        times.append(time.perf_counter() - t)
    nb.set_num_threads(1)
    return 24.0 * n / np.median(times) / 1e9


def block(n_particles: int, material: str) -> dict:
    """A square block of about n particles, pulled at its top edge (so inelastic springs do work)."""
    side = max(2, int(round(np.sqrt(n_particles))))
    D = 0.01
    return {"materials": {"m": MATERIALS[material]},
            "bodies": {"b": {"size": [side * D, side * D], "spacing": D, "thickness": 0.01, "material": "m"}},
            "solver": {"t_end": 1.0}}


KERNELS = ("structured", "bond_list")


def layout_bytes(model) -> dict[str, float]:
    """Bytes per bond of the kernel in use (`model.kernel`) for one step without stored stresses:
    `model` = model data read (bond-list arrays, or slot codes, bond indices where a law has state,
    per-site c and per-offset constants), `state` = spring state read and written back, `scratch` =
    written and read again in the step (the structured two-pass force buffer, the bond list's
    cross-chunk scatter buffer; for a step without stored stresses), `particle` = U read and F read and written (72 B a particle; the
    structured gather form also copies U into rows, +48 B), all over the bonds of the model."""
    nb_ = max(model.bonds.n, 1)
    n = model.particles.n
    state = sum(g.st.nbytes for g in model.groups)
    if model.kernel == "structured":
        from particle.grid import model_bytes_per_bond
        data = sum(model_bytes_per_bond(model.grid, gg, g.n, g.law.n_state) * g.n
                   for g, gg in zip(model.groups, model.grid_groups))
        scratch = sum(24.0 * model.grid.half * model.grid.sites for g in model.groups if g.law.n_state)
        particle = (72.0 + (48.0 if any(g.law.n_state == 0 for g in model.groups) else 0.0)) * n
    else:
        data = sum(sum(a.nbytes for a in g.arrays.values()) + g.par.nbytes for g in model.groups)
        scratch = sum(g.cross.nbytes for g in model.groups)
        particle = 72.0 * n
    return {"model": data / nb_, "state": state / nb_, "scratch": scratch / nb_, "particle": particle / nb_}


def kernel_rate(n_particles: int, material: str, repeats: int, kernel: str = "structured") -> list[dict]:
    """Bond-kernel time of one force call on a stretched block with `kernel` ("structured" or
    "bond_list"), on 1 and 2 threads alternately (so that drift of the machine hits both alike): medians
    over `repeats`, for the steps without records (stresses not stored) and for recorded steps; the
    speed-up is the median of the paired ratios. Bytes per bond from `layout_bytes`."""
    t0 = time.perf_counter()
    model = build_model(parse_scene(block(n_particles, material)))
    model.use_kernel(kernel)
    setup = time.perf_counter() - t0
    n = model.particles.n
    x = model.particles.x
    U = np.zeros((n, 3))
    strain = {"elastic": 1e-4, "elastoplastic": 3e-3, "softening": 3e-4}[material]
    U[:, 1] = strain * (x[:, 1] - x[:, 1].min())           # uniaxial stretch: plastic / softening springs work
    U[:, 0] = 1e-5 * np.sin(x[:, 0] * 300.0)
    F = np.zeros_like(U)

    def timed(store: bool) -> float:
        F.fill(0.0)
        t = time.perf_counter()
        model.internal_forces(U, F, store=store)
        return time.perf_counter() - t
    times = {(th, st): [] for th in (1, 2) for st in (False, True)}
    for threads in (1, 2):                                  # compile and warm both paths
        model.set_threads(threads)
        timed(False), timed(True)
    for _ in range(repeats):
        for threads in (1, 2):
            model.set_threads(threads)
            for store in (False, True):
                times[threads, store].append(timed(store))
    model.set_threads(1)
    ratio = float(np.median(np.array(times[1, False]) / np.array(times[2, False])))
    size = layout_bytes(model)
    rows = []
    for threads in (1, 2):
        per_step = float(np.median(times[threads, False]))
        rows.append({"kernel": model.kernel, "material": material, "threads": threads, "particles": n,
                     "bonds": model.bonds.n, "setup_s": setup, "us_per_step": 1e6 * per_step,
                     "us_per_recorded_step": 1e6 * float(np.median(times[threads, True])),
                     "bond_updates_per_s": model.bonds.n / per_step,
                     "speedup_2_threads": ratio if threads == 2 else 1.0,
                     "bytes_per_bond": size["model"], "state_bytes_per_bond": size["state"],
                     "scratch_bytes_per_bond": size["scratch"], "particle_bytes_per_bond": size["particle"],
                     "peak_rss_mb": peak_memory_mb()})
    return rows


def bytes_moved(df: pd.DataFrame) -> pd.Series:
    """DRAM traffic model of one bond update [B], each array touched once per call: model data read,
    state read and written back, scratch written and read back, the particles' share."""
    return (df["bytes_per_bond"] + 2 * df["state_bytes_per_bond"] + 2 * df["scratch_bytes_per_bond"]
            + df["particle_bytes_per_bond"])


PM_VARIANTS = {"as printed": (), "corrected": ("solver.shear_factor=2",)}   # corrected: lattice shear modulus = G
TOLERANCES = {"elastic": (3.0, 1.5, 1.0, 0.5, 0.2), "J2": (3.0, 1.5, 1.0, 0.5)}     # % of the reference peak
T1_SCENES = {"elastic": "steel_beam_elastic.toml", "J2": "steel_beam_plastic.toml"}
REFERENCE_GRIDS = {True: (0.04, 0.02), False: (0.04, 0.02, 0.01)}   # quick / full: FEM quad2 h [m], coarse to fine
SPEEDUP_TARGET = 5.0                # the particle method at least this much faster at every tolerance it reaches


def t1_run(scene_file: str, method: str, spacing: float, element: str = "quad2",
           extra: tuple[str, ...] = ()) -> tuple[float, float, int]:
    """(first peak of the load point [m], wall time [s] of the whole simulate call, steps) to 12 ms, after a
    warm-up run in this process; the median wall of three runs when a run is short. The wall time is
    measured around the call, so the set-up is counted once for every solver."""
    over = [f'solver.method="{method}"', f"bodies.beam.spacing={spacing}", "solver.t_end=0.012",
            "output.history_every=5", f'solver.fem_element="{element}"', *extra]
    simulate(load_scene(SCENES / scene_file, over[:1] + over[4:] + ["solver.t_end=1e-5"]), progress=False)   # warm-up
    walls = []
    for _ in range(3):
        t0 = time.perf_counter()
        res = simulate(load_scene(SCENES / scene_file, over), progress=False)
        walls.append(time.perf_counter() - t0)
        if walls[-1] > 2.0:
            break
    return first_peak(res.t, -res.columns["load_point_v"])[0], float(np.median(walls)), res.summary["steps"]


def _fresh_t1_run(*args) -> tuple[float, float, int]:
    """`t1_run` in a fresh process (``--t1-run``): no run leaves caches or memory to the next."""
    r = subprocess.run([sys.executable, "-m", "studies.bench", "--t1-run", json.dumps(args)], capture_output=True,
                       text=True, cwd=ROOT, check=True)
    return tuple(json.loads(r.stdout.strip().splitlines()[-1]))


def equal_accuracy_cases(quick: bool) -> list[tuple[str, float, str, str]]:
    """(method, spacing [m], FEM element or "-", PM variant or "-") of the candidate runs; the reference grids
    (FEM quad2 at REFERENCE_GRIDS) run apart, the coarser of them are candidates too."""
    pm = (0.04, 0.02) + (() if quick else (0.01, 0.005))
    fem = [("quad1", 0.04)] + ([] if quick else [("quad1", 0.02), ("quad1", 0.01)])
    return ([("pm", s, "-", v) for v in PM_VARIANTS for s in pm] + [("fem", s, e, "-") for e, s in fem]
            + [("fem", s, "quad2", "-") for s in REFERENCE_GRIDS[quick][:-1]])


def t1_equal_accuracy(quick: bool, run=None) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """T1 elastic and J2, each run in a fresh process: first peak of the load point against the converged
    FEM (quad2 on REFERENCE_GRIDS, the finest the reference, its uncertainty by `gci.verdict`: the GCI
    on three grids in the asymptotic range, else 3 x their spread), wall
    time, and per tolerance the cheapest run of each method within it. The elastic runs also carry their
    difference from the Timoshenko series (model form of the beam theory, not the judge).
    Returns (runs, references, ratios)."""
    from .gci import verdict
    run = run or _fresh_t1_run
    beam = Beam(L=3.2, h=0.2, b=0.1, E=2e11, nu=0.3, rho=7850.0)
    t = np.linspace(0, 0.04, 40001)
    series = first_peak(t, midspan_response(timoshenko_modes(beam), t, [0, 2.5e-3, 5e-3], [0, 1e6, 0]))[0]
    rows, refs = [], []
    for kind, scene_file in T1_SCENES.items():
        grid = {}
        for h in REFERENCE_GRIDS[quick]:
            grid[h] = run(scene_file, "fem", h, "quad2")
            print(f"  T1 {kind} reference FEM quad2 h = {1e3 * h:.0f} mm: peak {1e3 * grid[h][0]:.4f} mm, "
                  f"{grid[h][1]:.2f} s", file=sys.stderr)
        v = verdict([*grid], [p for p, _, _ in grid.values()])
        finest = REFERENCE_GRIDS[quick][-1]
        ref = grid[finest][0]
        refs.append({"case": kind, "reference": f"FEM quad2 h = {1e3 * finest:.0f} mm",
                     "peak_mm": 1e3 * ref, "uncertainty_pct": v["uncertainty [%]"],
                     "uncertainty_rule": v["uncertainty rule"], "grids_mm": " / ".join(f"{1e3 * h:.0f}" for h in grid),
                     "wall_s": grid[finest][1],
                     "series_peak_mm": 1e3 * series if kind == "elastic" else np.nan,
                     "reference_minus_series_pct": 100 * (ref / series - 1) if kind == "elastic" else np.nan})
        for method, spacing, element, variant in equal_accuracy_cases(quick):
            known = grid.get(spacing) if (method, element) == ("fem", "quad2") else None
            pk, wall, steps = known or run(scene_file, method, spacing, "quad2" if element == "-" else element,
                                           PM_VARIANTS.get(variant, ()))
            rows.append({"case": kind, "method": method, "variant": variant, "element": element, "spacing_m": spacing,
                         "peak_mm": 1e3 * pk, "error_pct": 100 * (pk / ref - 1), "wall_s": wall, "steps": steps,
                         "series_error_pct": 100 * (pk / series - 1) if kind == "elastic" else np.nan})
            print(f"  T1 {kind} {method} {variant} {element} D = {1e3 * spacing:g} mm: peak {1e3 * pk:.4f} mm "
                  f"({rows[-1]['error_pct']:+.3f} %), {wall:.2f} s", file=sys.stderr)
    runs, refs = pd.DataFrame(rows), pd.DataFrame(refs)
    return runs, refs, equal_accuracy_ratios(runs, refs)


def equal_accuracy_ratios(runs: pd.DataFrame, refs: pd.DataFrame | None = None,
                          tolerances: dict[str, tuple[float, ...]] | None = None) -> pd.DataFrame:
    """Per case, PM variant ("either" = the cheapest of both) and tolerance: the cheapest PM run and the
    cheapest FEM run (and quad2 run) within the tolerance of the reference, FEM / PM wall time, which
    method reaches it, and whether the tolerance lies above 3 x the reference's uncertainty (`judged`)."""
    ratios = []
    best = lambda d: d.loc[d["wall_s"].idxmin()] if len(d) else None
    label = lambda r: ("none" if r is None else f"D = {1e3 * r['spacing_m']:g} mm" if r["method"] == "pm"
                       else f"{r['element']} h = {1e3 * r['spacing_m']:g} mm")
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
                               "pm_s": p["wall_s"] if p is not None else np.nan, "cheapest_fem": label(f),
                               "fem_s": f["wall_s"] if f is not None else np.nan,
                               "fem_over_pm": f["wall_s"] / p["wall_s"] if p is not None and f is not None else np.nan,
                               "fem_quad2_over_pm": (f2["wall_s"] / p["wall_s"] if p is not None and f2 is not None
                                                     else np.nan),
                               "reached_by": {(True, True): "both", (True, False): "PM only", (False, True): "FEM only",
                                              (False, False): "neither"}[(p is not None, f is not None)],
                               "judged": bool(tol > 3 * unc.get(kind, 0.0))})
    return pd.DataFrame(ratios)


def equal_accuracy_speedup(ratio: pd.DataFrame) -> float:
    """The smallest FEM / PM over the judged tolerances that the PM (either variant) reaches: inf where only the
    PM reaches one, NaN where it reaches none."""
    r = ratio[(ratio["pm_variant"] == "either") & ratio["judged"] & ratio["reached_by"].isin(("both", "PM only"))]
    return float(r["fem_over_pm"].fillna(np.inf).min()) if len(r) else float("nan")


def t1_timing(repeats: int = 7) -> dict:
    """T1 elastic, 800 particles, 40 ms with every output file: median total wall time (set-up, time loop,
    history, summary, frames) and output share in this process (compiled code warm), and one fresh
    process with an empty compilation cache (the one-off compile) and one with the cache warm."""
    import tempfile
    scene = SCENES / "steel_beam_elastic.toml"
    simulate(load_scene(scene, ["solver.t_end=1e-4"]), out_dir=tempfile.mkdtemp(), progress=False)
    walls, shares, writing = [], [], []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            res = simulate(load_scene(scene), out_dir=out, progress=False)
            walls.append(time.perf_counter() - t0)
            shares.append(res.summary["output_time_s"]["total"] / walls[-1])
            writing.append(res.summary["output_time_s"]["writing"] / walls[-1])
    code = (f"import time; t = time.perf_counter(); from particle.run import simulate; "
            f"from particle.scene import load_scene; import tempfile; "
            f"simulate(load_scene({str(scene)!r}), out_dir=tempfile.mkdtemp(), progress=False); "
            f"print(time.perf_counter() - t)")
    fresh = {}
    for label, cache in (("cold", tempfile.mkdtemp()), ("warm", None)):
        env = {**os.environ, **({"NUMBA_CACHE_DIR": cache} if cache else {})}
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT, check=True)
        fresh[label] = float(r.stdout.split()[-1])
    return {"total_s": float(np.median(walls)), "output_share": float(np.median(shares)),
            "kernel": res.summary["choices"]["kernel"], "setup_s": res.summary["setup_time_s"],
            "writing_share": float(np.median(writing)),
            "steps": res.summary["steps"], "loop_s": res.summary["wall_time_s"],
            "process_cold_cache_s": fresh["cold"], "process_warm_cache_s": fresh["warm"]}


def million_steps(n_particles: int = 1_000_000, steps: int = 100) -> dict:
    """Set up an elastic block of n particles and run `steps` full time steps in this (fresh) process. The
    set-up is all a run does before its first step: the model (`model_s`) and its stable time step
    (`time_step_s`: Lanczos on the force kernel, `timestep.omega_max`)."""
    from particle.integrate import Stepper
    t0 = time.perf_counter()
    model = build_model(parse_scene(block(n_particles, "elastic")))
    t1 = time.perf_counter()
    dt, _ = stable_dt(model)
    stepper = Stepper(model, dt)
    t2 = time.perf_counter()
    y = model.particles.x[:, 1]
    stepper.V[:, 1] = 1e-2 * (y - y.mean()) / np.ptp(y)        # a stretching block: every spring works
    stepper.steps(steps)
    run = time.perf_counter() - t2
    return {"particles": model.particles.n, "bonds": model.bonds.n, "setup_s": t2 - t0, "model_s": t1 - t0,
            "time_step_s": t2 - t1, "steps": steps, "run_s": run, "peak_rss_mb": peak_memory_mb(),
            "kernel": model.kernel}


def recorded_sweep(reports: Path = ROOT / "reports") -> dict:
    """The run times the studies' own tables record (`wall time [s]` columns under `reports/`, the
    benchmark's excepted): an estimate of the full `python -m studies run all` sweep, not a timing of
    it. Each table's runs were timed by the study's last run, on the code of that day; a run that two
    studies share is counted in each (the sweep runs it once), the reference meshes without a row are
    not counted. `two_jobs_min` = sum / 2 (2 cores, perfect balance)."""
    tables, runs, total = [], 0, 0.0
    for f in sorted(reports.glob("*/*.csv")):
        if f.parent.name == "performance":
            continue
        d = pd.read_csv(f)
        if "wall time [s]" in d:
            w = d["wall time [s]"]
            tables.append(f"{f.parent.name}/{f.name}")
            runs += int(w.notna().sum())
            total += float(w.sum())
    return {"tables": tables, "runs": runs, "sum_s": total, "two_jobs_min": total / 2 / 60}


TARGETS = {      # the table: (measure, target, comparison)
    "elastic_rate": ("elastic kernel, 1 thread, >= 1e5 particles [bond updates/s]", 2.5e8, ">="),
    "plastic_rate": ("elasto-plastic kernel, 1 thread, >= 1e5 particles [bond updates/s]", 1e8, ">="),
    "elastic_bytes": ("bytes per bond, elastic (model data) [B]", 16.0, "<="),
    "two_threads": ("two threads against one, elastic, >= 1e5 particles [x]", 1.3, ">="),
    "t1_warm": ("T1 800 particles, 40 ms, every output file, warm process [s]", 0.15, "<="),
    "t1_fresh": ("T1 in a fresh process, numba cache warm [s]", 1.0, "<="),
    "big_setup": ("large scene set-up, its stable time step included [s]", 30.0, "<="),
    "big_memory": ("large scene peak resident memory [MB]", 6000.0, "<="),
    "equal_accuracy": ("T1 at equal accuracy: FEM / PM wall time, smallest over the tolerances the PM reaches [x]",
                       SPEEDUP_TARGET, ">="),
    "sweep": ("full studies run all on 2 cores [min]: the run times the studies' tables record / 2 (an estimate, "
              "not timed here)", 10.0, "<="),
}


def targets_table(df: pd.DataFrame, t1: dict | None, big: dict | None, ratio: pd.DataFrame | None = None,
                  sweep: dict | None = None) -> pd.DataFrame:
    """Measured against target, per kernel layout where the measure depends on it."""
    rows = []
    big_rows = df["particles"] >= LARGE
    large = df[big_rows] if big_rows.any() else df[df["particles"] == df["particles"].max()]   # tiny test runs

    def add(key, value, kernel="-", note=""):
        measure, target, op = TARGETS[key]
        ok = (value >= target) if op == ">=" else (value <= target)
        rows.append({"measure": measure, "kernel": kernel, "measured": value, "target": f"{op} {target:g}",
                     "met": bool(ok) if np.isfinite(value) else False, "particles": note})
    for kernel, g in large.groupby("kernel", sort=False):
        one = g[g["threads"] == 1]
        n = f"{int(g['particles'].max())}"
        for key, mat in (("elastic_rate", "elastic"), ("plastic_rate", "elastoplastic")):
            v = one.loc[one["material"] == mat, "bond_updates_per_s"]
            if len(v):
                add(key, float(v.min()), kernel, n)
        v = one.loc[one["material"] == "elastic", "bytes_per_bond"]
        if len(v):
            add("elastic_bytes", float(v.max()), kernel, n)
        v = g.loc[(g["material"] == "elastic") & (g["threads"] == 2), "speedup_2_threads"]
        if len(v):
            add("two_threads", float(v.min()), kernel, n)
    if t1 is not None:
        add("t1_warm", t1["total_s"], t1["kernel"], "800")
        add("t1_fresh", t1["process_warm_cache_s"], t1["kernel"], "800")
    if big is not None:
        add("big_setup", big["setup_s"], big["kernel"], str(big["particles"]))
        add("big_memory", big["peak_rss_mb"], big["kernel"], str(big["particles"]))
    if ratio is not None:
        add("equal_accuracy", equal_accuracy_speedup(ratio), "-", "T1")
    if sweep is not None and sweep["runs"]:
        add("sweep", sweep["two_jobs_min"], "-", f"{sweep['runs']} runs")
    return pd.DataFrame(rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="sizes up to 1e5 particles, fewer steps")
    ap.add_argument("--sizes", default=None, help="comma-separated particle counts of the kernel rows "
                    "(default 1e3, 1e4, 1e5 and, without --quick, 1e6)")
    ap.add_argument("--repeats", type=int, default=None, help="timed calls per kernel row (default 41; 11 at 1e6)")
    ap.add_argument("--big", type=int, default=None, help="particles of the large-scene run in a fresh process "
                    "(default 1e7, the target's size; 1e6 with --quick; 0 = skip)")
    ap.add_argument("--no-accuracy", action="store_true", help="skip T1 at equal accuracy against the FEM")
    ap.add_argument("--no-t1", action="store_true", help="skip the T1 timings")
    ap.add_argument("--triad-size", type=int, default=20_000_000, help="elements of each STREAM triad array")
    ap.add_argument("--out", default=str(ROOT / "reports" / "performance"))
    ap.add_argument("--reports", default=str(ROOT / "reports"), help="the studies' reports whose recorded run "
                    "times estimate the full sweep")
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
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    load = Path("/proc/loadavg").read_text().split()[:3] if Path("/proc/loadavg").exists() else ["?"] * 3
    git = subprocess.run(["git", "describe", "--always", "--dirty"], capture_output=True, text=True, cwd=ROOT)
    code = git.stdout.strip() or "unknown"
    print(f"load average before the run: {' '.join(load)}", file=sys.stderr)
    bw, bw2 = stream_triad(1, args.triad_size), stream_triad(2, args.triad_size)
    print(f"STREAM triad: {bw:.2f} GB/s (1 thread), {bw2:.2f} GB/s (2 threads)", file=sys.stderr)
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
                      f"bond updates/s on 1 thread, {two['bond_updates_per_s']:.3g} on 2 "
                      f"({two['speedup_2_threads']:.2f}x), {one['bytes_per_bond']:.1f} B/bond", file=sys.stderr)
    df = pd.DataFrame(rows)
    df["bytes_moved_per_bond"] = bytes_moved(df)
    df["bandwidth_fraction"] = (df["bond_updates_per_s"] * df["bytes_moved_per_bond"]
                                / (np.where(df["threads"] > 1, bw2, bw) * 1e9))
    _write_table(df, out / "table")
    _figure(df, out / "throughput.png")
    t1 = None if args.no_t1 else t1_timing()
    if t1 is not None:
        print(f"  T1 800 particles with outputs: {t1['total_s']:.3f} s ({t1['kernel']}), fresh process "
              f"{t1['process_warm_cache_s']:.2f} s", file=sys.stderr)
    big = None
    if args.big is None:
        args.big = 1_000_000 if args.quick else 10_000_000
    if args.big:
        r = subprocess.run([sys.executable, "-m", "studies.bench", "--million", str(args.big)], capture_output=True,
                           text=True, cwd=ROOT, check=True)
        big = json.loads(r.stdout.strip().splitlines()[-1])
        print(f"  {big['particles']} particles, {big['steps']} steps: set-up {big['setup_s']:.1f} s (model "
              f"{big['model_s']:.1f} s, time step {big['time_step_s']:.1f} s), run "
              f"{big['run_s']:.1f} s, peak {big['peak_rss_mb']:.0f} MB", file=sys.stderr)
    eq = refs = ratio = None
    if not args.no_accuracy:
        eq, refs, ratio = t1_equal_accuracy(args.quick)
        for name, frame in (("equal_accuracy", eq), ("equal_accuracy_reference", refs),
                            ("equal_accuracy_ratio", ratio)):
            _write_table(frame, out / name)
    sweep = recorded_sweep(Path(args.reports))
    targets = targets_table(df, t1, big, ratio, sweep)
    _write_table(targets, out / "targets")
    cli = list(argv if argv is not None else sys.argv[1:])
    atomic_write_text(out / "runs.json", json.dumps({"code": code, "argv": cli,
                                                     "load_average": load, "triad_GBps": [bw, bw2], "t1_800": t1,
                                                     "large": big, "recorded_sweep": sweep}, indent=2) + "\n")
    _readme(df, targets, eq, refs, ratio, bw, bw2, t1, big, load, out / "README.md",
            f"python -m studies.bench {' '.join(cli)}".strip(), code, sweep)
    print(f"wrote {out}", file=sys.stderr)
    return 0


def _write_table(df: pd.DataFrame, stem: Path) -> None:
    """stem.csv (full precision) and stem.md (4 significant digits), each written atomically."""
    cols = list(df.columns)
    fmt = lambda v: f"{v:.4g}" if isinstance(v, float) else str(v)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in df.itertuples(index=False)]
    atomic_write_text(stem.with_suffix(".csv"), df.to_csv(index=False))
    atomic_write_text(stem.with_suffix(".md"), "\n".join(lines) + "\n")


def _figure(df: pd.DataFrame, path: Path) -> None:
    from .report import plt, save_figure          # imported here: the fresh-process runs need no matplotlib
    fig, ax = plt.subplots(figsize=(6, 4))
    for (kernel, material, threads), g in df.groupby(["kernel", "material", "threads"]):
        ax.loglog(g["particles"], g["bond_updates_per_s"], "o-" if threads == 1 else "s--",
                  label=f"{kernel} {material}, {threads} thread{'s' if threads > 1 else ''}")
    ax.axhline(TARGETS["elastic_rate"][1], ls="--", c="gray", lw=0.8, label="target elastic 2.5e8/s")
    ax.set_xlabel("particles")
    ax.set_ylabel("bond updates per second")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)


def _readme(df: pd.DataFrame, targets: pd.DataFrame, eq, refs, ratio, bw: float, bw2: float, t1: dict | None,
            big: dict | None, load: list[str], path: Path, command: str = "python -m studies.bench",
            code: str = "unknown", sweep: dict | None = None) -> None:
    fmt = lambda v: f"{v:.3g}" if isinstance(v, float) else str(v)
    text = [
        "# Performance", "",
        f"Run as `{command}` on code {code}. Load average when the run started: {' '.join(load)} (the numbers mean something only on a quiet "
        f"machine). STREAM triad in the same run: {bw:.2f} GB/s on one thread, {bw2:.2f} GB/s on two "
        f"({bw2 / bw:.2f}x).", "",
        "## Measured against target (targets.csv)", "",
        "| measure | kernel | particles | measured | target | met |", "|---|---|---|---|---|---|",
    ]
    text += [f"| {r['measure']} | {r['kernel']} | {r['particles']} | {fmt(r['measured'])} | {r['target']} | "
             f"{'yes' if r['met'] else 'no'} |" for _, r in targets.iterrows()]
    text += ["", "## Bond kernel (table.csv)", "",
             "Structured: the bonds as fixed lattice offsets (`particle/grid.py`, `particle/grid_kernel.py`); "
             "bond list: index arrays per bond (`particle/kernels.py`). `bytes_per_bond` is the model data a step "
             "reads per bond; `bytes_moved_per_bond` adds the spring state (read and written), scratch buffers "
             "(written and read) and the particles' U and F; `bandwidth_fraction` = rate x bytes moved / triad.", "",
             "| kernel | material | threads | particles | bond updates/s | B/bond model | B/bond moved | of triad | 2 threads |",
             "|---|---|---|---|---|---|---|---|---|"]
    for _, r in df.iterrows():
        text.append(f"| {r['kernel']} | {r['material']} | {r['threads']} | {r['particles']} | {r['bond_updates_per_s']:.3g} "
                    f"| {r['bytes_per_bond']:.1f} | {r['bytes_moved_per_bond']:.1f} | {100 * r['bandwidth_fraction']:.0f} % "
                    f"| {r['speedup_2_threads']:.2f}x |")
    if t1 is not None:
        text += ["", "## T1, 800 particles, 40 ms, every output file", "",
                 f"- Median total wall time in a warm process ({t1['kernel']} kernel): {t1['total_s']:.3f} s "
                 f"({t1['steps']} steps; set-up {t1['setup_s']:.3f} s, time loop {t1['loop_s']:.3f} s); writing "
                 f"the history and the VTU frames {100 * t1['writing_share']:.1f} %, with the probe records "
                 f"{100 * t1['output_share']:.1f} %.",
                 f"- A fresh process, imports included: {t1['process_warm_cache_s']:.2f} s with numba's on-disk cache "
                 f"warm, {t1['process_cold_cache_s']:.1f} s with an empty one."]
    if big is not None:
        text += ["", f"A {big['particles']}-particle elastic block ({big['bonds']} bonds, {big['kernel']} kernel) in a "
                 f"fresh process: set-up {big['setup_s']:.1f} s (the model {big['model_s']:.1f} s, its stable time "
                 f"step {big['time_step_s']:.1f} s), {big['steps']} steps in {big['run_s']:.2f} s, "
                 f"peak resident memory {big['peak_rss_mb']:.0f} MB."]
    if sweep is not None and sweep["runs"]:
        text += ["", f"The full `python -m studies run all` sweep is not timed here (it takes hours). The studies' own "
                 f"tables record {sweep['runs']} runs of {sweep['sum_s'] / 3600:.2f} h in all "
                 f"({len(sweep['tables'])} tables, each timed by its study's last run on the code of that day): "
                 f"{sweep['two_jobs_min']:.0f} min on 2 cores at perfect balance. A run that two studies share is "
                 "counted in each, so this may overstate the sweep, by at most 2x if every run were shared; the "
                 "FEM reference meshes without a table row are not counted."]
    if ratio is not None:
        text += ["", "## T1 at equal accuracy (first peak of the load point, to 12 ms)", "",
                 "Every run in a fresh process after a warm-up run; wall time around the whole simulate call, the "
                 "set-up counted once for every solver. Reference: the converged FEM "
                 "(equal_accuracy_reference.csv):", ""]
        for _, r in refs.iterrows():
            text.append(f"- {r['case']}: {r['reference']}, peak {r['peak_mm']:.4f} mm, numerical uncertainty "
                        f"{r['uncertainty_pct']:.3g} % ({r['uncertainty_rule']}, quad2 h = {r['grids_mm']} mm)"
                        + (f"; the Timoshenko series gives {r['series_peak_mm']:.4f} mm, the converged 2D continuum "
                           f"differs from the beam theory by {r['reference_minus_series_pct']:+.3f} % (model form)"
                           if np.isfinite(r["series_peak_mm"]) else ""))
        either = ratio[ratio["pm_variant"] == "either"]
        pm_reached = either[either["judged"] & either["reached_by"].isin(("both", "PM only"))]
        short = pm_reached[pm_reached["fem_over_pm"] < SPEEDUP_TARGET]
        one = either[either["reached_by"].isin(("PM only", "FEM only"))]
        text += ["", f"**Verdict: the particle method is at least {SPEEDUP_TARGET:g}x faster than the FEM at every judged "
                 f"tolerance it reaches: {'no' if len(short) else 'yes'}.**"
                 + (" Short of it: " + "; ".join(f"{r['case']} {r['tolerance_pct']:g} % ({r['fem_over_pm']:.2f}x)"
                                                 for _, r in short.iterrows()) + "." if len(short) else "")
                 + (" Reached by one method only: " + "; ".join(f"{r['case']} {r['tolerance_pct']:g} % ({r['reached_by']})"
                                                               for _, r in one.iterrows()) + "." if len(one) else
                    " Every tolerance is reached by both methods or by neither.")]
        text += ["", f"Cheapest run of each method within each tolerance, the particle method printed or corrected, any "
                 f"D (equal_accuracy_ratio.csv; target FEM / PM >= {SPEEDUP_TARGET:g} at every tolerance the PM "
                 f"reaches; `judged` only above 3 x the reference's uncertainty):", "",
                 "| case | tolerance [%] | cheapest PM | PM [s] | cheapest FEM | FEM [s] | FEM / PM | reached by |",
                 "|---|--:|---|--:|---|--:|--:|---|"]
        text += [f"| {r['case']} | {r['tolerance_pct']:g} | {r['cheapest_pm']} | {fmt(r['pm_s'])} | "
                 f"{r['cheapest_fem']} | {fmt(r['fem_s'])} | {fmt(r['fem_over_pm'])} | {r['reached_by']}"
                 f"{'' if r['judged'] else ' (not judged)'} |" for _, r in either.iterrows()]
        text += ["", "All runs (equal_accuracy.csv; error against the reference, and for the elastic case against "
                 "the series):", ""]
        for _, r in eq.iterrows():
            text.append(f"- {r['case']} {r['method']} {r['variant']} {r['element']} D = {1e3 * r['spacing_m']:g} mm: "
                        f"peak {r['peak_mm']:.4f} mm ({r['error_pct']:+.3f} %"
                        + (f"; {r['series_error_pct']:+.3f} % against the series" if np.isfinite(r["series_error_pct"])
                           else "") + f"), {r['wall_s']:.2f} s, {r['steps']} steps")
    text += ["", "Tables: targets, table (kernel), equal_accuracy, equal_accuracy_reference, equal_accuracy_ratio, "
             "as .csv and .md; runs.json; figure throughput.png.",
             "Regenerate: `python -m studies.bench` (`--quick`, `--sizes`, `--big`, `--no-accuracy`, `--no-t1`)."]
    atomic_write_text(path, "\n".join(text) + "\n")


if __name__ == "__main__":
    sys.exit(main())
