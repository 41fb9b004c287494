"""Explicit FEM reference: central differences, row-sum lumped mass, precomputed strain operator.

Step n: eps = B u_n, material update at the quadrature points, f_int = B^T (w sigma),
a_n = (f_ext(t_n) - f_int + f_c) / m (f_c: rigid bodies' contact, contact.py), v_n = v_{n-1/2} + dt/2 a_n, v_{n+1/2} = v_n + dt/2 a_n,
u_{n+1} = u_n + dt v_{n+1/2}. Energies at every step: kinetic 1/2 v_n M v_n, strain 1/2 sum w sigma.eps_e,
dissipated sum w sigma_y d(ebar) (backward Euler) plus the fracture energy of the concrete crack band
(damage.py), external work by the trapezoidal rule of the applied forces (loads, and on held DOFs the
support reactions, f_int there) over the displacement increments.
dt = safety * 2 / omega_max of the constrained lumped system (Lanczos), safety <= 0.9 enforced.
Moving supports: their held DOFs follow u = v R(t) (particle.core.ramp); their own mass belongs to the support
(not in the kinetic energy). solver.elastic: every material elastic with its initial moduli.
solver.mass_scaling: every density multiplied by it. What the FEM honours: capabilities.py.
The loop over steps, records, frames, signals, checkpoints and resume is the shared driver
(`particle.core.driver`); `FemStepper` is the FEM's side of its contract.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

from particle.core.checkpoint import check_shapes
from particle.core.driver import Result, Unstable, drive, finish
from particle.core.driver import summary as run_summary
from particle.core.scene import Material, Scene, SceneError
from particle.core.contact import frame_bodies
from particle.core.timing import RunClock
from . import boundary, capabilities, compiled, damage, notches, operators
from .contact import FemContact
from .frames import UNITS, frame_data, node_average, node_material, subcells
from .mesh import FemMesh, build_mesh
from .plasticity import NCOMP, elastic_matrix, j2_hardening, j2_update, voigt_product
from .probes import ENERGIES, ProbeMap, State, probe_map

MAX_SAFETY = 0.9
ENERGY_SERIES = ("kinetic", "strain", "dissipated", "external")     # kept per step for the balance error


@dataclass
class Group:
    """Quadrature points of one material (element-major: each element's points are contiguous)."""
    qps: np.ndarray | slice
    material: Material
    D: np.ndarray
    kind: str                                  # "elastic" | "plastic" | "damage"
    law: damage.Softening | None = None        # damage: the crack-band softening law
    n_el: int = 0                              # damage: elements of the group
    pairs: np.ndarray = None                   # damage: two-element bands on a notch's line (group-local)
    law_pair: damage.Softening | None = None   # damage: their law (band width 2 h)
    lines: tuple = ()                          # damage: lines of quadrature points per axis (damage.band_lines)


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
    fixed: np.ndarray = None      # (n_dofs,) held DOFs (supports, symmetry planes, a slot's own nodes)
    motions: list = None          # boundary.Motion of the moving supports
    supports: dict = None         # support name -> direction -> held DOFs
    contact: FemContact | None = None   # rigid bodies in contact with the boundary nodes (contact.py)

    @property
    def plastic(self) -> bool:
        return any(g.kind == "plastic" for g in self.groups)


KIND = {"elastic": "elastic", "elastoplastic": "plastic", "concrete": "damage"}


def _groups(scene: Scene, fm: FemMesh) -> list[Group]:
    """One group per material; with solver.elastic every group is elastic (initial moduli)."""
    merged: dict[str, Group] = {}
    for k, name in enumerate(fm.body_names):
        mat = scene.materials[scene.bodies[name].material]
        qps = np.flatnonzero(np.repeat((fm.body == k) & fm.solid, fm.n_qp))
        if mat.name in merged:
            merged[mat.name].qps = np.concatenate([merged[mat.name].qps, qps])
            continue
        kind = "elastic" if scene.solver.elastic else KIND[mat.model]
        law = damage.softening(mat, fm.h) if kind == "damage" else None
        merged[mat.name] = Group(qps, mat, elastic_matrix(mat.E, mat.nu, fm.dim), kind, law)
    groups = list(merged.values())
    tips = notches.tip_pairs(fm, scene)
    for g in groups:
        g.n_el = len(g.qps) // fm.n_qp
        if g.kind == "damage":
            local = np.full(fm.n_elements, -1)
            elements = g.qps[::fm.n_qp] // fm.n_qp
            local[elements] = np.arange(len(elements))
            pairs = local[tips]
            g.pairs = pairs[(pairs >= 0).all(axis=1)]
            g.law_pair = damage.softening(g.material, 2.0 * fm.h) if len(g.pairs) else None
            g.lines = damage.band_lines(fm.qp[:fm.n_qp])
    if len(groups) == 1 and fm.void is None:
        groups[0].qps = slice(None)
    return groups


def banded(scene: Scene, fm: FemMesh) -> np.ndarray:
    """Per body (fm.body_names): True where its material softens in a regularised crack band (damage.py)."""
    mats = [scene.materials[scene.bodies[n].material] for n in fm.body_names]
    return np.array([not scene.solver.elastic and m.model == "concrete" and damage.fracture_energy(m)[1]
                     for m in mats], bool)


def time_step(scene: Scene, omega: float) -> tuple[float, int]:
    """(dt, steps) from solver.dt or solver.safety; refuses more than 0.9 of 2/omega_max. A given dt is
    the rule of every solver: steps = ceil(t_end / dt), each of t_end / steps (<= dt, ending at t_end)."""
    if not omega > 0.0:
        raise SceneError("supports", list(scene.supports), "leave no free dof that an element can strain: "
                         "no stable time step")
    limit = 2.0 / omega
    t_end = scene.solver.t_end
    if scene.solver.dt is not None:
        dt = scene.solver.dt
        if dt > MAX_SAFETY * limit:
            raise SceneError("solver.dt", dt, f"exceeds {MAX_SAFETY} x the FEM stability limit 2/omega_max = "
                             f"{limit:.6g} s (max {MAX_SAFETY * limit:.6g} s)")
        steps = max(1, math.ceil(t_end / dt - 1e-9))
        return t_end / steps, steps
    steps = max(1, math.ceil(t_end / (scene.solver.safety * limit) - 1e-9))     # t_end below one step: one
    return t_end / steps, steps


def build_model(scene: Scene, threads: int = 1, resume: bool = False) -> Model:
    """Mesh (split along the notches; a slot where the crack band acts, notches.slot), operators, supports,
    loads and the stable time step of a scene; refuses first whatever the FEM does not implement (its
    capability table)."""
    capabilities.CAPABILITIES["fem"].check(scene, threads, resume)
    if scene.solver.dt is None and scene.solver.safety > MAX_SAFETY:
        raise SceneError("solver.safety", scene.solver.safety, f"must be <= {MAX_SAFETY} for the FEM reference "
                         "(dt = safety * 2/omega_max)")
    fm = notches.split(build_mesh(scene), scene)
    fm = notches.slot(fm, scene, banded(scene, fm))
    groups = _groups(scene, fm)
    B = operators.strain_operator(fm)
    w = operators.qp_weights(fm)
    rho = np.array([scene.materials[scene.bodies[n].material].density for n in fm.body_names])[fm.body]
    m = operators.lumped_mass(fm, rho * fm.solid * scene.solver.mass_scaling)
    fixed = boundary.fixed_dofs(fm, scene)
    if fixed.all():
        raise SceneError("supports", list(scene.supports), "hold every dof of every node: nothing can move")
    fixed |= np.repeat(~fm.solid_nodes, fm.dim)          # a slot's own nodes: no mass, no force, held at rest
    motions = boundary.motions(fm, scene)
    D_qp = np.zeros((len(w),) + groups[0].D.shape)       # a slot's points: no stiffness
    for g in groups:
        D_qp[g.qps] = g.D
    omega = operators.omega_max(operators.stiffness(B, D_qp, w), m, ~fixed)
    contact = FemContact(scene, fm, m) if scene.rigid else None
    if contact is not None:
        omega = contact.omega(omega)
    dt, steps = time_step(scene, omega)
    minv = np.where(fixed, 0.0, 1.0 / np.where(fixed, 1.0, m))
    v0 = boundary.initial_velocity(fm, scene) * (minv > 0)
    return Model(fm, B, B.T.tocsr(), w, m, minv, boundary.load_vectors(fm, scene), v0, groups, omega, dt, steps,
                 fixed, motions, boundary.support_dofs(fm, scene), contact)


class PlasticState:
    """Material state at the quadrature points: plastic strain and equivalent plastic strain
    (elasto-plastic groups), kappa and damage per point (crack-band groups; kappa (n_el, per_element))."""

    def __init__(self, n_qp: int, ncomp: int, groups: list[Group] = (), per_element: int = 1):
        self.eps_p = np.zeros((n_qp, ncomp))
        self.ebar = np.zeros(n_qp)
        self.kappa = {k: np.zeros((g.n_el, per_element)) for k, g in enumerate(groups) if g.kind == "damage"}
        self.damage = np.zeros(n_qp) if self.kappa else None
        self.eps_prev = np.zeros((n_qp, ncomp)) if self.kappa else None


def stress_update(model: Model, eps: np.ndarray, sigma: np.ndarray, st: PlasticState | None) -> float:
    """Fill sigma from eps (and advance the material state over the step model.dt); returns the step's
    dissipation [J]. Elasto-plastic: von Mises J2, perfectly plastic, or with linear isotropic hardening
    and Cowper-Symonds overstress (`plasticity.j2_hardening`) when the material sets them."""
    diss = 0.0
    for k, g in enumerate(model.groups):
        if g.kind == "elastic":
            sigma[g.qps] = voigt_product(eps[g.qps], g.D)
            continue
        mat = g.material
        if g.kind == "damage":
            sigma[g.qps], st.kappa[k], d, dd = damage.update(eps[g.qps], st.eps_prev[g.qps], g.D, model.w[g.qps],
                                                             st.kappa[k], g.law, g.lines, g.pairs, g.law_pair)
            st.damage[g.qps] = d.ravel()
            st.eps_prev[g.qps] = eps[g.qps]
            diss += dd
            continue
        par = mat.params
        if par.get("hardening_modulus", 0.0) > 0.0 or par.get("rate_q", 0.0) > 0.0:
            s, ep, de, flow = j2_hardening(eps[g.qps], st.eps_p[g.qps], st.ebar[g.qps], mat.E, mat.nu,
                                           par["yield_stress"], par["hardening_modulus"], par["rate_D"] or 1.0,
                                           1.0 / par["rate_q"] if par["rate_q"] > 0.0 else 0.0, model.dt)
            diss += float(model.w[g.qps] @ (flow * de))
        else:
            s, ep, de = j2_update(eps[g.qps], st.eps_p[g.qps], mat.E, mat.nu, par["yield_stress"])
            diss += par["yield_stress"] * float(model.w[g.qps] @ de)
        sigma[g.qps], st.eps_p[g.qps] = s, ep
        st.ebar[g.qps] += de
    return diss


def compression_limit(model: Model, sigma: np.ndarray) -> str:
    """'' or the reason to stop: a concrete point past its compressive strength, which the FEM's
    concrete (elastic in compression) cannot follow."""
    for g in model.groups:
        if g.kind != "damage":
            continue
        fc = g.material.params["compressive_strength"]
        if 3.0 * np.abs(sigma[g.qps]).max() <= fc:        # |principal| <= Frobenius norm <= 3 max |component|
            continue
        low = float(damage.principal_min(sigma[g.qps]).min())
        if low < -fc:
            return (f"materials.{g.material.name}.compressive_strength = {fc:.6g} Pa reached (principal stress "
                    f"{low:.6g} Pa): the FEM's concrete is elastic in compression and cannot follow")
    return ""


class FemStepper:
    """The FEM's state under the driver's contract (`particle.core.driver.Stepper`): u_n, v_(n-1/2) (vh),
    the last increment du and applied forces f_app (for the trapezoidal external work), the material
    state (every array, dict of arrays and number of `PlasticState`), the energy accumulators and the
    per-step energy series (for the balance error). With `fast` (set before the loop from what the
    model holds, `compiled.python_reason`) runs of steps and their records are one compiled call
    (`compiled.advance`); `step` stays the Python step, the reference."""

    def __init__(self, model: Model, probes: ProbeMap, fast: bool = False):
        fm, w = model.fm, model.w
        self.model, self.probes, self.dt, self.n = model, probes, model.dt, 0
        self.ncomp = NCOMP[fm.dim]
        inelastic = any(g.kind != "elastic" for g in model.groups)
        self.st = PlasticState(len(w), self.ncomp, model.groups, fm.n_qp) if inelastic else None
        if self.st is not None and self.st.damage is not None:
            self.st.damage[np.repeat(~fm.solid, fm.n_qp)] = 1.0      # a slot shows as fully cracked
        self.u, self.v = np.zeros(fm.n_dofs), model.v0.copy()
        self.vh = self.v.copy()
        self.du = np.zeros_like(self.u)
        self.sigma = np.zeros((len(w), self.ncomp))
        self.f_app_prev = np.zeros(fm.n_dofs)
        self.m_free = model.m * (model.minv > 0)             # held nodes' mass belongs to the supports
        self.energy = dict(kinetic=0.0, strain=0.0, dissipated=0.0, external=0.0, error=0.0)
        self.series: dict[str, list[float]] = {k: [] for k in ENERGY_SERIES}
        self.state = State(self.u, self.v, np.zeros_like(self.sigma), self.sigma, self.energy)
        self.kernel = self._kernel_args() if fast else None

    def _kernel_args(self) -> tuple:
        """The model's operators, loads, groups, crack-band and motion tables and probe map as
        `compiled.advance` takes them."""
        m = self.model
        ops = (*compiled.element_tables(m), m.w, m.minv, self.m_free, m.fixed)
        loads = np.stack([f for f, _ in m.loads]) if m.loads else np.zeros((0, m.fm.n_dofs))
        return (ops, loads, compiled.group_tables(m), compiled.damage_tables(m), compiled.motion_tables(m),
                compiled.csr(self.probes.P), self.probes.offsets.astype(np.int64))

    def _material_arrays(self) -> tuple[np.ndarray, ...]:
        """(eps_p, ebar, kappa end to end, damage, eps_prev) of the material state, the live arrays where
        the state has them (restore() may have replaced them), else empty stand-ins."""
        st, n_qp = self.st, len(self.model.w)
        plastic = (st.eps_p, st.ebar) if st is not None else (np.zeros_like(self.sigma), np.zeros(n_qp))
        if st is None or st.damage is None:
            return (*plastic, np.zeros(0), np.zeros(n_qp), np.zeros_like(self.sigma))
        return (*plastic, compiled.kappa_of(self.model, st.kappa), st.damage, st.eps_prev)

    def _compiled(self, k: int, rsteps: np.ndarray, rec: np.ndarray) -> int:
        """k compiled steps recording rsteps into rec; the energies, series and material state kept;
        returns the steps done (raises Unstable, as `step`, where a step's energy went non-finite or a
        crack-band point passed its compressive strength)."""
        ops, loads, groups, band, motion, P, offsets = self.kernel
        eps_p, ebar, kappa, dmg, eps_prev = self._material_arrays()
        e = np.array([self.energy[k] for k in ENERGIES])
        series = np.zeros((k, 4))
        factors = compiled.load_factors(self.model.loads, self.n, k, self.dt)
        mfac = compiled.motion_factors(self.model.motions, self.n, k, self.dt)
        done, why = compiled.advance(k, self.n, self.dt, self.u, self.v, self.vh, self.du, self.f_app_prev,
                                     self.sigma, eps_p, ebar, e, series, ops, (loads, factors), groups,
                                     (*band, kappa, dmg, eps_prev), (*motion, mfac), rsteps, P, offsets, rec)
        if len(kappa):
            compiled.set_kappa(self.model, self.st.kappa, kappa)
        self.energy.update(zip(ENERGIES, e.tolist()))
        for j, key in enumerate(ENERGY_SERIES):
            self.series[key].extend(series[:done + bool(why), j].tolist())
        self.n += done
        if why == compiled.NON_FINITE:
            raise _non_finite(self.energy, self.n, self.n * self.dt)
        if why == compiled.CRUSHED:
            limit = compression_limit(self.model, self.sigma)
            raise Unstable(f"at step {self.n}, t = {self.n * self.dt:.6g} s: {limit}")
        return done

    def step(self, record: bool) -> State | None:
        """Advance from t_n to t_(n+1) (the module doc's update); return the state at t_n if `record`."""
        model, dt, energy, n = self.model, self.dt, self.energy, self.n
        t = n * dt
        u, v, vh = self.u, self.v, self.vh
        eps = (model.B @ u).reshape(-1, self.ncomp)
        energy["dissipated"] += stress_update(model, eps, self.sigma, self.st)
        fext = _external(model, t)
        f_int = model.BT @ (model.w[:, None] * self.sigma).ravel()
        if model.contact is not None:                     # the contact acts with the internal forces
            f_int -= model.contact.apply(u, vh, t, dt, n == 0)
        f_app = np.where(model.fixed, f_int, fext)        # on held DOFs: loads + reactions = f_int
        energy["external"] += 0.5 * float((f_app + self.f_app_prev) @ self.du)
        a = (fext - f_int) * model.minv
        if n > 0:
            np.add(vh, 0.5 * dt * a, out=v)
        for mo in model.motions:
            v[mo.dofs] = mo.speed(t)
        energy["kinetic"] = 0.5 * float(self.m_free @ (v * v))
        eel = eps - self.st.eps_p if self.st is not None else eps
        energy["strain"] = 0.5 * float(model.w @ np.einsum("qc,qc->q", self.sigma, eel))
        if model.contact is not None:
            model.contact.add_energy(energy, dt, n == 0)
        energy["error"] = energy["kinetic"] + energy["strain"] + energy["dissipated"] - energy["external"]
        for k in ENERGY_SERIES:
            self.series[k].append(energy[k])
        if not math.isfinite(energy["kinetic"] + energy["strain"] + energy["external"]):
            raise _non_finite(energy, n, t)
        limit = compression_limit(model, self.sigma)
        if limit:
            raise Unstable(f"at step {n}, t = {t:.6g} s: {limit}")
        state = None
        if record:                                        # u_n (the update below overwrites u in place)
            self.state.u, self.state.eps, self.state.f_int, self.state.f_ext = u.copy(), eps, f_int, fext
            self.state.rigid = None if model.contact is None else model.contact.record.copy()
            state = self.state
        np.add(v, 0.5 * dt * a, out=vh)
        for mo in model.motions:
            vh[mo.dofs] = (mo.displacement(t + dt) - mo.displacement(t)) / dt
        np.multiply(vh, dt, out=self.du)
        u += self.du
        for mo in model.motions:
            u[mo.dofs] = mo.displacement(t + dt)
        self.f_app_prev = f_app
        self.n += 1
        return state

    def steps(self, n: int) -> None:
        if self.kernel is not None:
            self._compiled(n, np.zeros(0, np.int64), np.zeros((0, len(self.probes.names))))
            return
        for _ in range(n):
            self.step(False)

    def recorded(self, n: int, rsteps: np.ndarray, emit) -> bool:
        """n compiled steps, the probes of steps rsteps (of this call) recorded inside and passed to
        emit(steps, rows), those before an abort first; False (nothing done) on the Python path."""
        if self.kernel is None:
            return False
        rec = np.zeros((len(rsteps), len(self.probes.names)))
        n0 = self.n
        try:
            self._compiled(n, rsteps, rec)
        finally:
            kept = int(np.searchsorted(rsteps, self.n - n0))
            emit(n0 + rsteps[:kept], rec[:kept])
        return True

    def sample(self, state: State) -> np.ndarray:
        """The probes' values at a recorded state (read before the next step: sigma, energies)."""
        return self.probes(state)

    def _arrays(self) -> dict[str, np.ndarray]:
        out = {"u": self.u, "v": self.v, "vh": self.vh, "du": self.du, "sigma": self.sigma,
               "f_app_prev": self.f_app_prev}
        for name, val in (vars(self.st).items() if self.st is not None else ()):   # every material state array
            if isinstance(val, np.ndarray):
                out[f"material.{name}"] = val
            elif isinstance(val, dict):
                out |= {f"material.{name}.{k}": a for k, a in val.items()}
        return out | (self.model.contact.arrays() if self.model.contact is not None else {})

    def _scalars(self) -> dict[str, float]:
        """The material state's plain numbers (a law may keep some besides its arrays)."""
        return {k: v for k, v in (vars(self.st).items() if self.st is not None else ())
                if isinstance(v, (int, float)) and not isinstance(v, bool)}

    def checkpoint(self) -> tuple[dict[str, np.ndarray], dict]:
        arrays = self._arrays() | {f"series.{k}": np.asarray(v, float) for k, v in self.series.items()}
        return arrays, {"n": self.n, "dt": self.dt, "energy": self.energy, "material": self._scalars()}

    def restore(self, arrays, meta) -> None:
        live = self._arrays()
        check_shapes(arrays, live)
        if meta["material"].keys() != self._scalars().keys():
            raise KeyError(f"material state {sorted(meta['material'])}, the run has {sorted(self._scalars())}")
        if meta["dt"] != self.dt or any(len(arrays[f"series.{k}"]) != meta["n"] for k in ENERGY_SERIES):
            raise ValueError("the checkpoint's time step or energy series do not fit this run")
        for k, a in live.items():
            if k == "f_app_prev":
                continue
            a[...] = arrays[k]
        self.f_app_prev = arrays["f_app_prev"].copy()
        for k, v in meta["material"].items():
            setattr(self.st, k, v)
        self.energy.update(meta["energy"])
        self.series = {k: arrays[f"series.{k}"].tolist() for k in ENERGY_SERIES}
        self.n = int(meta["n"])


def _non_finite(energy: dict[str, float], n: int, t: float) -> Unstable:
    bad = next(k for k, x in energy.items() if not math.isfinite(x))
    return Unstable(f"non-finite {bad} energy at step {n}, t = {t:.6g} s")


def _external(model: Model, t: float) -> np.ndarray:
    f = np.zeros(model.fm.n_dofs)
    for vec, hist in model.loads:
        h = hist(t)
        if h != 0.0:
            f += h * vec
    return f


def _choices(scene: Scene, model: Model, python: str) -> dict:
    """The modelling choices of the run (what each material became, crack-band widths, scaling, and
    the step: compiled, or Python and why)."""
    out: dict[str, Any] = {"elastic": scene.solver.elastic, "mass_scaling": scene.solver.mass_scaling,
                           "notches": list(scene.notches), "element_edge_m": model.fm.h,
                           "notch_slot_elements": int((~model.fm.solid).sum()),
                           "step": f"python: {python}" if python else "compiled"}
    for g in model.groups:
        c: dict[str, Any] = {"law": g.kind}
        if g.law is not None:
            c |= {"softening": g.law.law, "crack_band_m": g.law.h,
                  "fracture_energy_J_m2": g.law.G_F, "regularised": damage.fracture_energy(g.material)[1],
                  "notch_line_band_pairs": int(len(g.pairs))}
        out[f"material:{g.material.name}"] = c
    return out


def _simulate(scene: Scene, out: Path | None = None, progress: bool = True, resume: bool = False,
              threads: int = 1) -> Result:
    """Run the FEM reference on the shared driver (`particle.core.driver`): `running` / `interrupted` /
    `aborted` / `complete` summaries, SIGINT / SIGTERM, checkpoints every `output.checkpoint_every`
    steps and `resume` from the last one, bit for bit."""
    clock = RunClock()
    model = build_model(scene, threads, resume)
    fm = model.fm
    tol = 1e-9 * max(max(b.size) for b in scene.bodies.values())
    probes = probe_map(fm, scene.probes, model.B, model.w, operators.element_gradients(fm), tol, model.supports,
                       scene)
    python = compiled.python_reason(scene, model)        # the step's path, from what the model holds
    stepper = FemStepper(model, probes, fast=not python)
    frame = None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        if scene.output.frames_every or scene.output.frames_dt:
            ctype, cells, A = subcells(fm)
            N = node_average(fm)
            mats = tuple(scene.materials)
            body_material = np.array([mats.index(scene.bodies[b].material) for b in fm.body_names])
            material = node_material(fm, body_material[fm.body])
            st = stepper.st

            def frame(state: State) -> tuple:
                pd, cd = frame_data(fm, A, state.u, state.v, state.sigma, st.ebar if st is not None else None,
                                    st.damage if st is not None else None, N, material)
                mesh = fm.nodes, [(ctype, cells)], pd, cd
                return (*(mesh if model.contact is None else frame_bodies(scene, state.rigid, mesh)), UNITS)
    setup = clock.mark("setup")
    if progress:
        print(f"[fem] {fm.element}: {fm.n_nodes} nodes, {fm.n_elements} elements, dt = {model.dt:.4g} s, "
              f"{model.steps} steps (setup {setup:.2f} s)", file=sys.stderr, flush=True)
    with np.errstate(over="ignore", invalid="ignore"):              # non-finite values abort
        run = drive(stepper, model.steps, scene, out, stepper.sample, len(probes.names), frame, resume, progress, "fem")
    clock.mark("loop")
    columns = {name: run.samples[:, k] for k, name in enumerate(probes.names)}
    units = {name: p.unit for name, p in scene.probes.items()}
    summary = run_summary(scene, run, model.dt, model.steps, columns, units, stepper.series, bool(model.motions),
                          "fem")
    summary |= {"element": fm.element, "choices": _choices(scene, model, python),
                "counts": {"nodes": fm.n_nodes, "elements": fm.n_elements, "dofs": fm.n_dofs,
                           "quadrature_points": len(model.w), "fixed_dofs": int(model.fixed.sum())}}
    return finish(out, Result(run.t, columns, units, summary, None, clock))


def simulate(scene: Scene, progress: bool = True, out_dir: Path | None = None, threads: int = 1
             ) -> tuple[np.ndarray, dict, dict, dict]:
    """Run the FEM reference; returns (t, columns, units, summary). With `out_dir`, also writes
    history.csv, summary.json (`running` until the end; `interrupted` after SIGINT / SIGTERM) and
    frames.pvd + frames/*.vtu there. `threads` other than 1 is refused (the FEM is serial)."""
    r = _simulate(scene, None if out_dir is None else Path(out_dir), progress, False, threads)
    return r.t, r.columns, r.units, r.summary


def run(scene: Scene, out_dir: Path, progress: bool = True) -> dict:
    """Run and write history.csv, summary.json (and frames.pvd + frames/*.vtu); returns the summary."""
    return simulate(scene, progress, out_dir)[3]
