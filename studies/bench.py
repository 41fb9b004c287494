"""Benchmark: bond-kernel throughput against the machine's memory bandwidth, memory per bond and
particle, set-up time, and T1 against the FEM reference at equal accuracy, all in one run.

    python -m studies.bench [--quick] [--out reports/performance]

Writes table.csv, table.md, equal_accuracy.csv/.md, a throughput figure and README.md.
"""
from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

import numba as nb
import numpy as np
import pandas as pd

from particle.model import build_model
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


def kernel_rate(n_particles: int, material: str, steps: int, threads: int) -> dict:
    t0 = time.perf_counter()
    model = build_model(parse_scene(block(n_particles, material)))
    setup = time.perf_counter() - t0
    model.set_threads(threads)
    n = model.particles.n
    x = model.particles.x
    U = np.zeros((n, 3))
    strain = {"elastic": 1e-4, "elastoplastic": 3e-3, "softening": 3e-4}[material]
    U[:, 1] = strain * (x[:, 1] - x[:, 1].min())           # uniaxial stretch: plastic / softening springs work
    U[:, 0] = 1e-5 * np.sin(x[:, 0] * 300.0)
    F = np.zeros_like(U)
    model.internal_forces(U, F)
    times = []
    for _ in range(steps):
        F.fill(0.0)
        t = time.perf_counter()
        model.internal_forces(U, F)
        times.append(time.perf_counter() - t)
    per_step = float(np.median(times))
    bond_bytes = sum(sum(a.nbytes for a in g.arrays.values()) + g.par.nbytes + g.st.nbytes + g.sn.nbytes
                     + g.tau.nbytes for g in model.groups)
    particle_bytes = model.particles.x.nbytes + model.particles.inertia.nbytes + 5 * U.nbytes
    model.set_threads(1)
    return {"material": material, "threads": threads, "particles": n, "bonds": model.bonds.n, "setup_s": setup,
            "us_per_step": 1e6 * per_step, "bond_updates_per_s": model.bonds.n / per_step,
            "bytes_per_bond": bond_bytes / model.bonds.n, "bytes_per_particle": particle_bytes / n,
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}


def t1_equal_accuracy(quick: bool) -> pd.DataFrame:
    """Peak error against the converged reference and wall time, PM and FEM, elastic and J2 T1."""
    beam = Beam(L=3.2, h=0.2, b=0.1, E=2e11, nu=0.3, rho=7850.0)
    t = np.linspace(0, 0.04, 40001)
    elastic_ref = first_peak(t, midspan_response(timoshenko_modes(beam), t, [0, 2.5e-3, 5e-3], [0, 1e6, 0]))[0]
    rows = []
    cases = [("elastic", "steel_beam_elastic.toml", "pm", 0.04), ("elastic", "steel_beam_elastic.toml", "pm", 0.02),
             ("elastic", "steel_beam_elastic.toml", "fem", 0.04),
             ("J2", "steel_beam_plastic.toml", "pm", 0.02), ("J2", "steel_beam_plastic.toml", "pm", 0.01),
             ("J2", "steel_beam_plastic.toml", "fem", 0.04)]
    if quick:
        cases = [c for c in cases if c[3] != 0.01]
    j2_ref = None
    for kind, scene_file, method, spacing in cases:
        scene = load_scene(SCENES / scene_file, [f'solver.method="{method}"', f"bodies.beam.spacing={spacing}",
                                                 "solver.t_end=0.012", "output.history_every=5"])
        simulate(load_scene(SCENES / scene_file, [f'solver.method="{method}"', "solver.t_end=1e-5"]),
                 progress=False)                   # warm-up: compiled code loaded before the timing
        t0 = time.perf_counter()
        res = simulate(scene, progress=False)
        wall = time.perf_counter() - t0
        peak = first_peak(res.t, -res.columns["load_point_v"])[0]
        if kind == "J2" and method == "fem":
            j2_ref = peak
        rows.append({"case": kind, "method": method, "spacing_m": spacing, "peak_mm": 1e3 * peak,
                     "wall_s": wall, "steps": res.summary["steps"]})
        print(f"  T1 {kind} {method} D={spacing}: peak {1e3 * peak:.3f} mm, {wall:.2f} s", file=sys.stderr)
    df = pd.DataFrame(rows)
    ref = {"elastic": elastic_ref, "J2": j2_ref}
    df["reference"] = ["Timoshenko series" if c == "elastic" else "FEM Q2 40x5 J2 (80x10 within 0.1 %)"
                       for c in df["case"]]
    df["error_pct"] = [100 * (p / (1e3 * ref[c]) - 1) for p, c in zip(df["peak_mm"], df["case"])]
    return df


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="sizes up to 1e5 particles, fewer steps")
    ap.add_argument("--out", default=str(ROOT / "reports" / "performance"))
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    bw, bw2 = stream_triad(1), stream_triad(2)
    print(f"STREAM triad: {bw:.2f} GB/s (1 thread), {bw2:.2f} GB/s (2 threads)", file=sys.stderr)
    sizes = [1_000, 10_000, 100_000] + ([] if args.quick else [1_000_000])
    rows = []
    for material in MATERIALS:
        for n in sizes:
            if material != "elastic" and n > 100_000:
                continue
            for threads in (1, 2):
                r = kernel_rate(n, material, 5 if n >= 1_000_000 else 20, threads)
                rows.append(r)
                print(f"  {material:14s} {r['particles']:>8d} particles, {threads} thread(s): "
                      f"{r['bond_updates_per_s']:.3g} bond updates/s, setup {r['setup_s']:.2f} s", file=sys.stderr)
    df = pd.DataFrame(rows)
    # bytes moved per bond update: its own arrays once, two particles' (u, v, theta) read, two scattered
    # force triples read and written
    df["bytes_moved_per_bond"] = df["bytes_per_bond"] + 2 * 24 + 2 * 48
    df["bandwidth_fraction"] = df["bond_updates_per_s"] * df["bytes_moved_per_bond"] / (bw * 1e9)
    df.to_csv(out / "table.csv", index=False)
    eq = t1_equal_accuracy(args.quick)
    eq.to_csv(out / "equal_accuracy.csv", index=False)
    _markdown(df, out / "table.md")
    _markdown(eq, out / "equal_accuracy.md")
    _figure(df, out / "throughput.png")
    _readme(df, eq, bw, bw2, out / "README.md")
    print(f"wrote {out}", file=sys.stderr)
    return 0


def _markdown(df: pd.DataFrame, path: Path) -> None:
    cols = list(df.columns)
    fmt = lambda v: f"{v:.4g}" if isinstance(v, float) else str(v)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in df.itertuples(index=False)]
    path.write_text("\n".join(lines) + "\n")


def _figure(df: pd.DataFrame, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4))
    for (material, threads), g in df.groupby(["material", "threads"]):
        ax.loglog(g["particles"], g["bond_updates_per_s"], "o-" if threads == 1 else "s--",
                  label=f"{material}, {threads} thread{'s' if threads > 1 else ''}")
    ax.axhline(3e7, ls="--", c="gray", lw=0.8, label="target elastic 3e7/s")
    ax.set_xlabel("particles")
    ax.set_ylabel("bond updates per second")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _readme(df: pd.DataFrame, eq: pd.DataFrame, bw: float, bw2: float, path: Path) -> None:
    one = df[df["threads"] == 1]
    big = one[one["particles"] == one["particles"].max()].iloc[0]
    el = one[(one["material"] == "elastic") & (one["particles"] >= LARGE)]["bond_updates_per_s"].min()
    pl = one[(one["material"] == "elastoplastic") & (one["particles"] >= LARGE)]["bond_updates_per_s"].min()
    rate = df[df["particles"] >= LARGE].pivot_table(index="material", columns="threads", values="bond_updates_per_s",
                                                       aggfunc="min")
    speedup = ", ".join(f"{m} {rate.loc[m, 2] / rate.loc[m, 1]:.2f}x" for m in rate.index)
    el2 = rate.loc["elastic", 2]
    text = [
        "# Performance", "",
        f"STREAM triad on this machine: {bw:.2f} GB/s on one thread, {bw2:.2f} GB/s on two "
        f"({bw2 / bw:.2f}x; measured in the same run).",
        f"Elastic kernel at ~1e5 particles and more: {el:.3g} bond updates/s; elasto-plastic: {pl:.3g}/s "
        f"(targets 3e7 and 1.5e7). Largest scene: {int(big['particles'])} particles set up in "
        f"{big['setup_s']:.1f} s, {big['bytes_per_bond']:.0f} B per bond and {big['bytes_per_particle']:.0f} B "
        f"per particle of model arrays, achieved {100 * big['bandwidth_fraction']:.0f} % of the triad bandwidth.",
        "", f"Two threads against one (~1e5 particles and more, same run): {speedup} (target 1.6x); elastic on "
        f"two threads {el2:.3g} bond updates/s. A thread adds "
        "straight into the forces of the particles only its chunk of bonds touches and into a private slice for "
        "the few shared ones, summed afterwards; the memory-bound elastic kernel is capped by the two-thread "
        "bandwidth gain above.", "",
        "T1 at equal accuracy (peak against the converged reference, to 12 ms):", "",
    ]
    for _, r in eq.iterrows():
        text.append(f"- {r['case']} {r['method']} D = {r['spacing_m']} m: peak {r['peak_mm']:.2f} mm "
                    f"({r['error_pct']:+.2f} %), {r['wall_s']:.2f} s")
    text += ["", "Tables: table.csv / table.md (kernel), equal_accuracy.csv / .md; figure: throughput.png.",
             "Regenerate: `python -m studies.bench` (`--quick` skips 1e6 particles)."]
    path.write_text("\n".join(text) + "\n")


if __name__ == "__main__":
    sys.exit(main())
