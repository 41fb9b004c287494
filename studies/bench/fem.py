"""The FEM reference's step, Python against compiled (`reference_fem.compiled`), on T1 elastic and J2 at
three quad1 meshes (the finest past the caches), and each solver's distance to its roofline: bytes
moved per step (a traffic model, every array once per step) against the STREAM triad bandwidth, for the
FEM and the PM's T1 step.

    python -m studies.bench.fem [--out reports/performance/fem] [--steps 200] [--triad-size 5000000]

Times in CPU time (process time, one thread) with the load average beside them; medians of
interleaved repeats (`clock`). The timed steps start from the state at 4 ms (past the load's peak: the
J2 beam yields there), restored from a checkpoint before each repeat.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from particle.core.output import atomic_write_text
from particle.core.scene import load_scene
from .clock import REPEATS, interleaved, load_average, machine_state, median
from .paths import ROOT, SCENES

CASES = {"elastic": "steel_beam_elastic.toml", "J2": "steel_beam_plastic.toml"}
MESHES = (0.04, 0.02, 0.005)           # quad1 element edge [m]; the finest past the caches (the roofline regime)
START = 4e-3                          # [s] the timed steps start here
RECORD_EVERY = 5                      # the records of the "recorded" rows (as the equal-accuracy runs keep them)
ROOFLINE_TARGET = 2.0                 # each solver within this factor of its roofline (issue 27, item 6)


def fem_setup(scene_file: str, h: float):
    """(model, probe map, checkpoint at START) of T1 with the FEM, quad1, element edge h."""
    from reference_fem import compiled, operators
    from reference_fem.probes import probe_map
    from reference_fem.solve import FemStepper, build_model
    scene = load_scene(SCENES / scene_file, ['solver.method="fem"', 'solver.fem_element="quad1"',
                                              f"bodies.beam.spacing={h}"])
    model = build_model(scene)
    tol = 1e-9 * max(max(b.size) for b in scene.bodies.values())
    pm = probe_map(model.fm, scene.probes, model.B, model.w, operators.element_gradients(model.fm), tol,
                   model.supports)
    assert not compiled.python_reason(scene, model), compiled.python_reason(scene, model)
    st = FemStepper(model, pm, fast=True)
    st.steps(int(round(START / model.dt)))
    return model, pm, st.checkpoint()


def fem_bytes(model, stepper) -> dict[str, float]:
    """Bytes moved by one compiled step (`compiled.advance`), each array once: `model` = B and B^T (CSR,
    as the kernel holds them), w, 1/m, the free mass, the held-DOF mask and the load vectors, read;
    `state` = u, v, v_(n-1/2), du, f_app_prev, sigma read and written, eps_p and ebar read (and written
    where a group is plastic); `scratch` = eps, w sigma, f_int, f_ext, a written and read back."""
    ops, loads, *_ = stepper.kernel
    nd, nq = model.fm.n_dofs, stepper.sigma.size
    data = sum(a.nbytes for a in ops) + loads[0].nbytes
    plastic = 2.0 if model.plastic else 1.0
    state = 2.0 * (5 * nd + nq) * 8 + plastic * (nq + len(model.w)) * 8
    scratch = 2.0 * (2 * nq + 3 * nd) * 8
    return {"model_B": float(data), "state_B": state, "scratch_B": scratch, "total_B": data + state + scratch}


def fem_rows(steps: int, repeats: int = REPEATS) -> list[dict]:
    """Per case and mesh: CPU time per step and per node-step of the Python step and of the compiled
    one, bare (`steps(k)`) and with the probes recorded every RECORD_EVERY steps; medians of
    interleaved repeats from the same checkpoint."""
    from reference_fem.solve import FemStepper
    rows = []
    for case, scene_file in CASES.items():
        for h in MESHES:
            model, pm, (arrays, meta) = fem_setup(scene_file, h)

            def timed(fast: bool, record: bool) -> float:
                st = FemStepper(model, pm, fast)
                st.restore({k: a.copy() for k, a in arrays.items()}, meta)
                ebar0 = None if st.st is None else st.st.ebar.copy()
                t0 = time.process_time()
                if not record:
                    st.steps(steps)
                elif fast:
                    st.recorded(steps, np.arange(0, steps, RECORD_EVERY, dtype=np.int64), lambda s, r: None)
                else:
                    for k in range(steps):
                        s = st.step(k % RECORD_EVERY == 0)
                        if s is not None:
                            st.sample(s)
                cpu = time.process_time() - t0
                timed.yielding = 0 if ebar0 is None else int((st.st.ebar > ebar0).sum())
                timed.stepper = st
                return cpu
            cases = {(f, r): (f, r) for f in (False, True) for r in (False, True)}
            interleaved(cases, timed, 1)                                  # compile and warm both paths
            times = interleaved(cases, timed, repeats)
            size = fem_bytes(model, timed.stepper)
            for (fast, record), t in times.items():
                us = 1e6 * median(t) / steps
                rows.append({"case": case, "element": "quad1", "h_m": h, "nodes": model.fm.n_nodes,
                             "dofs": model.fm.n_dofs, "quadrature_points": len(model.w),
                             "step": "compiled" if fast else "python", "records": f"every {RECORD_EVERY}" if record
                             else "none", "us_per_step": us, "ns_per_node_step": 1e3 * us / model.fm.n_nodes,
                             "steps": steps, "repeats": len(t), "yielding_points": timed.yielding,
                             "bytes_per_step": size["total_B"], **size})
                print(f"  FEM {case} h = {1e3 * h:g} mm ({model.fm.n_nodes} nodes) {rows[-1]['step']:8s} records "
                      f"{rows[-1]['records']:8s}: {us:8.1f} us a step CPU, {rows[-1]['ns_per_node_step']:.1f} ns a "
                      f"node-step", file=sys.stderr)
    return rows


def pm_rows(steps: int, repeats: int = REPEATS) -> list[dict]:
    """The PM's T1 step (the scenes as shipped, D = 20 mm; `integrate.Stepper.steps`, compiled) in CPU
    time from the state at START on (the repeats one after the other), and its bytes moved: `studies.bench.kernels.layout_bytes` per bond
    (model data, state twice, scratch twice, the particles' U and F) plus the update's V read and
    written, 1/m read and U written (96 B a particle)."""
    from particle.pm.integrate import Stepper
    from particle.pm.model import build_model
    from particle.pm.timestep import stable_dt
    from .kernels import layout_bytes
    rows = []
    for case, scene_file in CASES.items():
        model = build_model(load_scene(SCENES / scene_file))
        dt, _ = stable_dt(model)
        st = Stepper(model, dt)
        st.steps(int(round(START / dt)))

        def timed() -> float:                      # each repeat continues from the last one
            t0 = time.process_time()
            st.steps(steps)
            return time.process_time() - t0
        interleaved({0: ()}, timed, 1)
        t = interleaved({0: ()}, timed, repeats)[0]
        per = layout_bytes(model)
        total = model.bonds.n * (per["model"] + 2 * per["state"] + 2 * per["scratch"] + per["particle"]) \
            + 96.0 * model.particles.n
        us = 1e6 * median(t) / steps
        rows.append({"case": case, "particles": model.particles.n, "bonds": model.bonds.n, "kernel": model.kernel,
                     "us_per_step": us, "ns_per_particle_step": 1e3 * us / model.particles.n, "steps": steps,
                     "repeats": len(t), "bytes_per_step": total})
        print(f"  PM T1 {case} ({model.particles.n} particles, {model.kernel}): {us:.1f} us a step CPU",
              file=sys.stderr)
    return rows


def roofline(fem: pd.DataFrame, pm: pd.DataFrame, triad_GBps: float) -> pd.DataFrame:
    """Per solver and case: bytes per step, the step at the triad bandwidth (the roofline) and measured
    over it (the compiled FEM step, bare; the PM step); below 1 the step's data stay in cache."""
    rows = []
    f = fem[(fem["step"] == "compiled") & (fem["records"] == "none")]
    for _, r in f.iterrows():
        rows.append({"solver": "fem", "case": r["case"], "size": f"{r['nodes']} nodes (h = {1e3 * r['h_m']:g} mm)",
                     "bytes_per_step": r["bytes_per_step"], "us_per_step": r["us_per_step"]})
    for _, r in pm.iterrows():
        rows.append({"solver": "pm", "case": r["case"], "size": f"{r['particles']} particles ({r['kernel']})",
                     "bytes_per_step": r["bytes_per_step"], "us_per_step": r["us_per_step"]})
    out = pd.DataFrame(rows)
    out["roofline_us"] = out["bytes_per_step"] / (triad_GBps * 1e3)
    out["over_roofline"] = out["us_per_step"] / out["roofline_us"]
    out["within_target"] = out["over_roofline"] <= ROOFLINE_TARGET
    return out


def figure(fem: pd.DataFrame, path: Path) -> None:
    """CPU time per node-step against nodes, Python and compiled, bare and recorded; one panel per case
    (shared axes)."""
    from studies.engine.report import plt, save_figure
    fig, axes = plt.subplots(1, len(CASES), figsize=(7.2, 3.6), sharex=True, sharey=True, squeeze=False)
    for ax, case in zip(axes[0], CASES):
        for k, ((step, rec), g) in enumerate(fem[fem["case"] == case].groupby(["step", "records"])):
            ax.loglog(g["nodes"], g["ns_per_node_step"], "o-" if rec == "none" else "s--", color=f"C{k // 2}",
                      ms=4, label=f"{step}, records {rec}")
        ax.set_title(f"T1 {case}, FEM quad1", fontsize=9)
        ax.set_xlabel("nodes [-]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("CPU time per node-step [ns]")
    handles = {l: h for ax in axes[0] for h, l in zip(*ax.get_legend_handles_labels())}
    fig.legend(handles.values(), handles.keys(), loc="lower center", ncol=2, fontsize=8)
    fig.tight_layout(rect=(0, 0.14, 1, 1))
    save_figure(fig, path)


def readme_lines(fem: pd.DataFrame, roof: pd.DataFrame, triad_GBps: float) -> list[str]:
    """The section of the benchmark's README (its numbers from the two tables)."""
    key = ["case", "h_m", "records"]
    py = fem[fem["step"] == "python"].set_index(key)["us_per_step"]
    co = fem[fem["step"] == "compiled"].set_index(key)["us_per_step"]
    speed = (py / co).reset_index(name="x")
    bare = speed[speed["records"] == "none"]["x"]
    text = ["## The FEM step, Python and compiled (fem_step.csv, roofline.csv)", "",
            f"The compiled FEM step is {bare.min():.1f}-{bare.max():.1f}x faster than the Python one on T1 (quad1, "
            f"h = {', '.join(f'{1e3 * h:g}' for h in MESHES)} mm), {speed['x'].max():.0f}x at most with records "
            f"every {RECORD_EVERY} steps; against the triad bandwidth ({triad_GBps:.2f} GB/s per CPU-second) "
            f"the steps run at {roof['over_roofline'].min():.2f}-{roof['over_roofline'].max():.2f}x their "
            "roofline (bytes moved per step / bandwidth; below 1 the data stay in cache).", "",
            "| case | h [mm] | nodes | step | records | us a step (CPU) | ns a node-step | points yielding |",
            "|---|--:|--:|---|---|--:|--:|--:|"]
    text += [f"| {r['case']} | {1e3 * r['h_m']:g} | {r['nodes']} | {r['step']} | {r['records']} | "
             f"{r['us_per_step']:.1f} | {r['ns_per_node_step']:.1f} | {r['yielding_points']} |"
             for _, r in fem.iterrows()]
    text += ["", "| solver | case | size | bytes a step | us a step (CPU) | roofline [us] | measured / roofline |",
             "|---|---|---|--:|--:|--:|--:|"]
    text += [f"| {r['solver']} | {r['case']} | {r['size']} | {r['bytes_per_step']:.4g} | {r['us_per_step']:.1f} | "
             f"{r['roofline_us']:.2f} | {r['over_roofline']:.2f} |" for _, r in roof.iterrows()]
    return text


def run(out: Path, steps: int = 200, triad_size: int = 5_000_000, repeats: int = REPEATS,
        triad_GBps: float | None = None) -> tuple[pd.DataFrame, pd.DataFrame, list[str]]:
    """Measure, write fem_step and roofline (.csv, .md) and fem_step.png into `out`; returns the two
    tables and the README section. `triad_GBps`: the benchmark's own triad (else measured here)."""
    from .kernels import stream_triad
    from .report import _write_table
    out.mkdir(parents=True, exist_ok=True)
    if triad_GBps is None:
        triad_GBps = stream_triad(triad_size, threads=(1,))[1]["cpu_GBps"]
    fem = pd.DataFrame(fem_rows(steps, repeats))
    pm = pd.DataFrame(pm_rows(steps, repeats))
    roof = roofline(fem, pm, triad_GBps)
    _write_table(fem, out / "fem_step")
    _write_table(roof, out / "roofline")
    figure(fem, out / "fem_step.png")
    return fem, roof, readme_lines(fem, roof, triad_GBps)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m studies.bench.fem", description=__doc__)
    ap.add_argument("--out", default=str(ROOT / "reports" / "performance" / "fem"))
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=REPEATS)
    ap.add_argument("--triad-size", type=int, default=5_000_000)
    args = ap.parse_args(argv)
    load_before = load_average()
    _, _, text = run(Path(args.out), args.steps, args.triad_size, max(args.repeats, REPEATS))
    load_after = load_average()
    head = ["# The FEM step and the rooflines", "", text[2], "",
            f"Run as `python -m studies.bench.fem {' '.join(argv if argv is not None else sys.argv[1:])}`. Load "
            f"average (1, 5, 15 min) before: {' '.join(load_before)}, after: {' '.join(load_after)}: the machine was "
            f"{machine_state([load_before, load_after])}. CPU times, medians of interleaved repeats; under load "
            "they still grow somewhat (shared caches and memory)."]
    atomic_write_text(Path(args.out) / "README.md", "\n".join(head + text[3:]) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
