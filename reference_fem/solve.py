"""Explicit FEM reference: central differences, row-sum lumped mass, precomputed strain operator.

Step n: eps = B u_n, material update at the quadrature points, f_int = B^T (w sigma),
a_n = (f_ext(t_n) - f_int) / m, v_n = v_{n-1/2} + dt/2 a_n, v_{n+1/2} = v_n + dt/2 a_n,
u_{n+1} = u_n + dt v_{n+1/2}. Energies at every step: kinetic 1/2 v_n M v_n, strain 1/2 sum w sigma.eps_e,
dissipated sum w sigma_y d(ebar) (backward Euler), external work by the trapezoidal rule.
dt = safety * 2 / omega_max of the constrained lumped system (Lanczos), safety <= 0.9 enforced.
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
import scipy.sparse as sp

from particle.output import FrameWriter, peak_memory_mb, probe_peaks, write_history, write_summary
from particle.scene import Material, Scene, SceneError
from . import boundary, operators
from .frames import frame_data, subcells
from .mesh import FemMesh, build_mesh
from .plasticity import NCOMP, elastic_matrix, j2_update
from .probes import State, build_probes

MAX_SAFETY = 0.9


@dataclass
class Group:
    """Quadrature points of one material."""
    qps: np.ndarray | slice
    material: Material
    D: np.ndarray
    plastic: bool


@dataclass
class Model:
    fm: FemMesh
    B: sp.csr_matrix
    BT: sp.csr_matrix
    w: np.ndarray                 # (n_qp,) integration weights
    m: np.ndarray                 # (n_dofs,) lumped mass
    minv: np.ndarray              # 1/m, 0 on constrained DOFs
    loads: list
    v0: np.ndarray
    groups: list[Group]
    omega_max: float
    dt: float
    steps: int

    @property
    def plastic(self) -> bool:
        return any(g.plastic for g in self.groups)


def _groups(scene: Scene, fm: FemMesh) -> list[Group]:
    out = []
    for k, name in enumerate(fm.body_names):
        mat = scene.materials[scene.bodies[name].material]
        if mat.model not in ("elastic", "elastoplastic"):
            raise SceneError(f"materials.{mat.name}.model", mat.model, "the FEM reference supports elastic, elastoplastic")
        qps = np.flatnonzero(np.repeat(fm.body == k, fm.n_qp))
        out.append(Group(qps, mat, elastic_matrix(mat.E, mat.nu, fm.dim), mat.model == "elastoplastic"))
    merged: dict[str, Group] = {}
    for g in out:                                    # one group per material
        if g.material.name in merged:
            merged[g.material.name].qps = np.concatenate([merged[g.material.name].qps, g.qps])
        else:
            merged[g.material.name] = g
    groups = list(merged.values())
    if len(groups) == 1:
        groups[0].qps = slice(None)
    return groups


def time_step(scene: Scene, omega: float) -> tuple[float, int]:
    """(dt, steps) from solver.dt or solver.safety; refuses more than 0.9 of 2/omega_max."""
    limit = 2.0 / omega
    t_end = scene.solver.t_end
    if scene.solver.dt is not None:
        dt = scene.solver.dt
        if dt > MAX_SAFETY * limit:
            raise SceneError("solver.dt", dt, f"exceeds {MAX_SAFETY} x the FEM stability limit 2/omega_max = "
                             f"{limit:.6g} s (max {MAX_SAFETY * limit:.6g} s)")
        return dt, math.ceil(t_end / dt - 1e-9)
    steps = math.ceil(t_end / (scene.solver.safety * limit) - 1e-9)
    return t_end / steps, steps


def build_model(scene: Scene) -> Model:
    """Mesh, operators, supports, loads and the stable time step of a scene."""
    if scene.solver.dt is None and scene.solver.safety > MAX_SAFETY:
        raise SceneError("solver.safety", scene.solver.safety, f"must be <= {MAX_SAFETY} for the FEM reference "
                         "(dt = safety * 2/omega_max)")
    fm = build_mesh(scene)
    groups = _groups(scene, fm)
    B = operators.strain_operator(fm)
    w = operators.qp_weights(fm)
    rho = np.array([scene.materials[scene.bodies[n].material].density for n in fm.body_names])[fm.body]
    m = operators.lumped_mass(fm, rho)
    fixed = boundary.fixed_dofs(fm, scene)
    D_qp = np.empty((len(w),) + groups[0].D.shape)
    for g in groups:
        D_qp[g.qps] = g.D
    omega = operators.omega_max(operators.stiffness(B, D_qp, w), m, ~fixed)
    dt, steps = time_step(scene, omega)
    minv = np.where(fixed, 0.0, 1.0 / m)
    v0 = boundary.initial_velocity(fm, scene) * (minv > 0)
    return Model(fm, B, B.T.tocsr(), w, m, minv, boundary.load_vectors(fm, scene), v0, groups, omega, dt, steps)


class PlasticState:
    """Plastic strain and equivalent plastic strain at the quadrature points (elasto-plastic only)."""

    def __init__(self, n_qp: int, ncomp: int):
        self.eps_p = np.zeros((n_qp, ncomp))
        self.ebar = np.zeros(n_qp)


def stress_update(model: Model, eps: np.ndarray, sigma: np.ndarray, st: PlasticState | None) -> float:
    """Fill sigma from eps (and advance the plastic state); returns the step's dissipation [J]."""
    diss = 0.0
    for g in model.groups:
        if not g.plastic:
            sigma[g.qps] = eps[g.qps] @ g.D
            continue
        mat = g.material
        s, ep, de = j2_update(eps[g.qps], st.eps_p[g.qps], mat.E, mat.nu, mat.params["yield_stress"])
        sigma[g.qps], st.eps_p[g.qps] = s, ep
        st.ebar[g.qps] += de
        diss += mat.params["yield_stress"] * float(model.w[g.qps] @ de)
    return diss


def _integrate(scene: Scene, model: Model, progress: bool,
               on_frame: Callable[[float, State, PlasticState | None], None] | None) -> tuple:
    fm, B, BT, w, dt = model.fm, model.B, model.BT, model.w, model.dt
    ncomp = NCOMP[fm.dim]
    tol = 1e-9 * max(max(b.size) for b in scene.bodies.values())
    probes = build_probes(fm, scene.probes, B, w, operators.element_gradients(fm), tol)
    st = PlasticState(len(w), ncomp) if model.plastic else None
    u, v = np.zeros(fm.n_dofs), model.v0.copy()
    vh = v.copy()
    du = np.zeros_like(u)
    sigma = np.zeros((len(w), ncomp))
    energy = dict(kinetic=0.0, strain=0.0, dissipated=0.0, external=0.0, error=0.0)
    state = State(u, v, np.zeros_like(sigma), sigma, energy)
    fext_prev = _external(model, 0.0)
    every, fevery = scene.output.history_every, scene.output.frames_every
    t_rec, rows, wext_hist, err_hist = [], [], [], []
    status, reason = "complete", ""
    last_print = time.perf_counter()
    n = 0
    try:
        for n in range(model.steps + 1):
            t = n * dt
            eps = (B @ u).reshape(-1, ncomp)
            energy["dissipated"] += stress_update(model, eps, sigma, st)
            fext = _external(model, t)
            energy["external"] += 0.5 * float((fext + fext_prev) @ du)
            a = (fext - BT @ (w[:, None] * sigma).ravel()) * model.minv
            if n > 0:
                np.add(vh, 0.5 * dt * a, out=v)
            energy["kinetic"] = 0.5 * float(model.m @ (v * v))
            eel = eps - st.eps_p if st is not None else eps
            energy["strain"] = 0.5 * float(w @ np.einsum("qc,qc->q", sigma, eel))
            energy["error"] = energy["kinetic"] + energy["strain"] + energy["dissipated"] - energy["external"]
            wext_hist.append(energy["external"])
            err_hist.append(energy["error"])
            if not math.isfinite(energy["kinetic"] + energy["strain"] + energy["external"]):
                bad = next(k for k, x in energy.items() if not math.isfinite(x))
                status, reason = "aborted", f"non-finite {bad} energy at step {n}, t = {t:.6g} s"
                break
            state.eps = eps
            if n % every == 0 or n == model.steps:
                t_rec.append(t)
                rows.append([f(state) for f in probes.values()])
            if on_frame is not None and fevery and n % fevery == 0:
                on_frame(t, state, st)
            if progress and n % 64 == 0 and time.perf_counter() - last_print >= scene.output.progress_every:
                last_print = time.perf_counter()
                print(f"[fem] step {n}/{model.steps}  t = {t:.6g} s  ({100.0 * n / model.steps:.1f} %)",
                      file=sys.stderr, flush=True)
            if n == model.steps:
                break
            np.add(v, 0.5 * dt * a, out=vh)
            np.multiply(vh, dt, out=du)
            u += du
            fext_prev = fext
    except KeyboardInterrupt:
        status, reason = "interrupted", f"interrupted at step {n}, t = {n * dt:.6g} s"
    cols = np.array(rows, float).reshape(len(rows), len(probes))
    columns = {name: cols[:, k] for k, name in enumerate(probes)}
    return np.array(t_rec), columns, status, reason, n, np.array(wext_hist), np.array(err_hist), energy


def _external(model: Model, t: float) -> np.ndarray:
    f = np.zeros(model.fm.n_dofs)
    for vec, hist in model.loads:
        h = hist(t)
        if h != 0.0:
            f += h * vec
    return f


def max_rel_error(wext: np.ndarray, err: np.ndarray) -> float:
    """max |error| / W_ext over the steps after W_ext first reaches 1 % of its final value."""
    if wext.size == 0 or wext[-1] <= 0:
        return float("nan")
    k = int(np.argmax(wext >= 0.01 * wext[-1]))
    return float(np.max(np.abs(err[k:]) / wext[k:]))


def _simulate(scene: Scene, progress: bool, out_dir: Path | None) -> tuple:
    t0 = time.perf_counter()
    model = build_model(scene)
    fm = model.fm
    on_frame = None
    if out_dir is not None and scene.output.frames_every:
        writer = FrameWriter(out_dir)
        ctype, cells, A = subcells(fm)

        def on_frame(t, state, st):
            pd, cd = frame_data(fm, A, state.u, state.v, state.sigma, st.ebar if st is not None else None)
            writer.write(t, fm.nodes, [(ctype, cells)], pd, cd)
    setup = time.perf_counter() - t0
    if progress:
        print(f"[fem] {fm.element}: {fm.n_nodes} nodes, {fm.n_elements} elements, dt = {model.dt:.4g} s, "
              f"{model.steps} steps (setup {setup:.2f} s)", file=sys.stderr, flush=True)
    with np.errstate(over="ignore", invalid="ignore"):          # non-finite values abort the run instead
        t, columns, status, reason, n, wext, err, energy = _integrate(scene, model, progress, on_frame)
    units = {name: p.unit for name, p in scene.probes.items()}
    summary: dict[str, Any] = {
        "status": status, "reason": reason, "solver": "fem", "element": fm.element, "scene": scene.title,
        "counts": {"nodes": fm.n_nodes, "elements": fm.n_elements, "dofs": fm.n_dofs,
                   "quadrature_points": len(model.w)},
        "dt": model.dt, "steps": n, "t_end": n * model.dt,
        "wall_time_s": time.perf_counter() - t0, "setup_time_s": setup,
        "peak_memory_mb": peak_memory_mb(),
        "probes": probe_peaks(t, columns, units),
        "energy": {k: energy[k] for k in ("kinetic", "strain", "dissipated", "external")}
                  | {"max_rel_error": max_rel_error(wext, err)},
    }
    if progress and status != "complete":
        print(f"[fem] {status}: {reason}", file=sys.stderr, flush=True)
    return t, columns, units, summary


def simulate(scene: Scene, progress: bool = True, out_dir: Path | None = None) -> tuple[np.ndarray, dict, dict, dict]:
    """Run the FEM reference; returns (t, columns, units, summary). With `out_dir`, also writes
    history.csv, summary.json and frames.pvd + frames/*.vtu there."""
    if out_dir is None:
        return _simulate(scene, progress, None)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t, columns, units, summary = _simulate(scene, progress, out_dir)
    write_history(out_dir / "history.csv", t, columns, units)
    write_summary(out_dir / "summary.json", summary)
    return t, columns, units, summary


def run(scene: Scene, out_dir: Path, progress: bool = True) -> dict:
    """Run and write history.csv, summary.json (and frames.pvd + frames/*.vtu); returns the summary."""
    return simulate(scene, progress, out_dir)[3]


def info(scene: Scene) -> dict:
    """Sizes, dt and steps of the FEM model of a scene, without running it."""
    model = build_model(scene)
    return {"scene": scene.title, "method": "fem", "element": scene.solver.fem_element,
            "nodes": model.fm.n_nodes, "elements": model.fm.n_elements, "dofs": model.fm.n_dofs, "dt": model.dt,
            "steps": model.steps, "omega_max": model.omega_max}
