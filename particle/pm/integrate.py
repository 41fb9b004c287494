"""Explicit central-difference time loop shared by the PM and DEM models (paper eq. 2).

The PM stepper (the loop over steps is the shared driver, `particle.core.driver`). Each step: internal
forces (kernels), external loads, leapfrog update, energy bookkeeping
(kinetic, strain, dissipated, external work by the trapezoidal rule), a cheap finite / energy
growth check, and the callbacks that record history and frames.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from particle.core.driver import (  # noqa: F401  (run_steps: the shared driver's loop, re-exported for tests)
    Unstable, run_steps,
)
from particle.core.ramp import ramp_integral
from . import contact, kernels, multistep, perturb
from .model import Model
from .probes import State

NO_STEPS = np.zeros(0, np.int64)         # a compiled call without records
NO_ROWS = np.zeros((0, 0))
FIRST_STEP = np.zeros(1, np.int64)       # a call that keeps the stresses of its one step (`step`)
FACTOR_WINDOW = 4096                     # steps of load factors evaluated in one pass (`Stepper._factors`)


@dataclass
class Stepper:
    """The mutable state of a run: U = u_n, V = v(n - 1/2), step counter, energies."""
    model: Model
    dt: float
    U: np.ndarray = None
    V: np.ndarray = None
    n: int = 0
    external: float = 0.0
    f_prev: np.ndarray = None
    u_prev: np.ndarray = None
    scale: float = 0.0

    def __post_init__(self):
        m = self.model
        self.U = np.zeros((m.particles.n, 3)) if self.U is None else self.U
        self.V = m.v0.copy() if self.V is None else self.V
        self.F = np.zeros_like(self.U)
        self.mass = np.ascontiguousarray(m.particles.inertia, float)
        self.inv = 1.0 / self.mass
        free = np.ones_like(self.U)
        free.ravel()[m.fixed] = 0.0
        self.inv_free = self.inv * free                  # 1/m on free dofs, 0 on held ones
        moving = m.moving.dofs
        self.moving = moving
        ramped = m.moving.ramp > 0.0
        self.ramps = [(T, moving[ramped & (m.moving.ramp == T)], m.moving.velocity[ramped & (m.moving.ramp == T)])
                      for T in np.unique(m.moving.ramp[ramped])]
        self.ramp_end = max((T for T, _, _ in self.ramps), default=0.0)
        self.load_dofs = np.unique(np.concatenate([*m.loads.dofs, moving])).astype(np.int64)
        self.load_pos = [np.searchsorted(self.load_dofs, d) for d in m.loads.dofs]
        self.reacting = np.zeros(len(self.load_dofs), np.bool_)      # per load dof: a moving support
        self.reacting[np.searchsorted(self.load_dofs, moving)] = True
        self.base = np.zeros((len(m.loads.base), len(self.load_dofs)))
        for k, (pos, base) in enumerate(zip(self.load_pos, m.loads.base)):
            np.add.at(self.base[k], pos, base)
        self.factors = np.zeros(len(m.loads.base))
        self.contact = contact.Contact(m) if m.scene.rigid else None    # rigid bodies: `contact.py`
        self._kernels: dict[tuple, tuple[Callable, tuple]] = {}         # `_kernel`, resolved once
        self._table = (0, 0.0, np.empty((0, 0)))                        # `_factors`: first step, dt, factors
        if self.f_prev is None:
            self.f_prev = np.zeros(len(self.load_dofs))
            self.u_prev = np.zeros(len(self.load_dofs))

    def steps(self, n: int) -> None:
        """Advance n steps without records: one compiled call (the same operations in the same order as
        `step`, so the same numbers) where `_compilable`, else `step` n times."""
        while n > 0 and self._ramping():                # ramp: Python steps
            self.step(False)
            n -= 1
        if n <= 0:
            return
        if not self._compilable():
            for _ in range(n):
                self.step(False)
            return
        kinetic, strain, dissipated, _, bad = self._compiled(n, False)
        self._finish(kinetic, strain, dissipated, bad)

    def _compilable(self) -> bool:
        """Whether runs of steps compile: a model of one bond group, or of several that `multistep`
        steps (serial bond-list groups, `Model.group_key`)."""
        m = self.model
        if self.contact is not None:                    # contact steps in Python (`contact.py`)
            return False
        return len(m.groups) == 1 or (len(m.groups) > 1 and
                                      all(m.group_key(g, m.corotational) is not None for g in m.groups))

    def _ramping(self) -> bool:
        """Whether a support ramp still needs the Python step (`_ramp_velocity`) at this step."""
        return bool(self.ramps) and (self.n - 1) * self.dt < self.ramp_end

    def _compiled(self, n: int, store: bool, rsteps: np.ndarray = NO_STEPS, rec: np.ndarray = NO_ROWS,
                  plan: tuple[np.ndarray, np.ndarray] = (NO_STEPS, NO_STEPS)) -> tuple[float, float, float, int, int]:
        """n steps in one compiled call: the kernel of a model's one bond group (its n > 0 contract),
        or the loop over the group kernels of `multistep`; the steps `rsteps` (of this call, ascending)
        record the entries of `plan` (source codes, indices: `probes.ProbeSet.plan`) into the rows of
        `rec`, keeping the bond stresses there if `store`. Returns the kinetic, strain and dissipated
        energy of the last step, the steps done and the energy check's code (0: passed; `_finish`)."""
        run, rest = self._kernel(store)
        done, self.external, kinetic, strain, dissipated, self.scale, bad = run(
            n, self.n, self.U, self.V, self.F, self.inv_free, self.mass, self.dt, self.load_dofs, self.base,
            self._factors(n), self.reacting, self.f_prev, self.u_prev, self.scale, self.external, rsteps, rec, *plan,
            *rest)
        self.n += done
        return kinetic, strain, dissipated, done, bad

    def _factors(self, n: int) -> np.ndarray:
        """The load factors of steps self.n .. self.n + n - 1 (n rows, one column per load; `History.at`, the
        Python step's numbers), rows of a table evaluated FACTOR_WINDOW steps at a time (a compiled call of
        up to `driver.BLOCK` steps then costs no numpy pass of its own)."""
        first, dt, table = self._table
        if not (first <= self.n and self.n + n <= first + len(table) and dt == self.dt):
            first, dt = self.n, self.dt
            times = (first + np.arange(max(n, FACTOR_WINDOW))) * dt
            table = np.column_stack([h.at(times) for h in self.model.loads.history]) if self.model.loads.history \
                else np.empty((len(times), 0))
            self._table = first, dt, table
        return table[self.n - first:self.n - first + n]

    def _kernel(self, store: bool) -> tuple[Callable, tuple]:
        """(compiled run, its arguments after the step arguments) of the model's groups, resolved once per
        store flag and kernel choice (`Model.force_kernel`; the group arrays are the groups' own, so the
        tuple stays valid): one group's kernel takes its arrays one by one, the multi-group loop of
        `multistep` one tuple per group."""
        m = self.model
        key = (store, m.kernel, m.threads, perturb.factor("moment_arm"))
        if key not in self._kernels:
            calls = [m.force_kernel(k, g, m.corotational, store) for k, g in enumerate(m.groups)]
            groups = tuple((*args, m.area, g.par, g.st, g.sn, g.tau) for (_, args), g in zip(calls, m.groups))
            if len(calls) == 1:
                self._kernels[key] = calls[0][0], groups[0]
            else:
                keys = tuple(m.group_key(g, m.corotational) for g in m.groups)
                self._kernels[key] = multistep.step_kernel(keys), groups
        return self._kernels[key]

    def _finish(self, kinetic: float, strain: float, dissipated: float, bad: int) -> None:
        """After a compiled call: abort (`_check`, naming the failed step) if its energy check failed."""
        if bad:
            self.n -= 1
            self._check(self.n * self.dt, kinetic, strain, dissipated)
            self.n += 1

    def recorded(self, n: int, rsteps: np.ndarray, plan: tuple[np.ndarray, np.ndarray], store: bool,
                 emit: Callable[[np.ndarray, np.ndarray], None]) -> bool:
        """Advance n steps in one compiled call, recording the steps rsteps (of this call) with `plan`
        (`_compiled`); the rows of the steps done before any abort go to emit(steps, rows) first.
        False (nothing done) where the steps do not compile or a ramp still needs the Python step."""
        if not self._compilable() or self._ramping():
            return False
        rec = np.zeros((len(rsteps), len(plan[0])))
        n0 = self.n
        kinetic, strain, dissipated, done, bad = self._compiled(n, store, rsteps, rec, plan)
        kept = int(np.searchsorted(rsteps, done - 1 if bad else done))     # an aborted step keeps no record
        emit(n0 + rsteps[:kept], rec[:kept])
        self._finish(kinetic, strain, dissipated, bad)
        return True

    def step(self, record: bool) -> State | None:
        """Advance from t_n to t_(n+1); return the state at t_n if `record`. A recorded step outside a
        ramp is one compiled step (the same operations)."""
        m, F, t = self.model, self.F, self.n * self.dt
        first = self.n == 0
        if record and self._compilable() and not self._ramping():
            U_n, V_before = self.U.copy(), self.V.copy()
            kinetic, strain, dissipated, _, bad = self._compiled(1, True, FIRST_STEP)
            self._finish(kinetic, strain, dissipated, bad)
            v_n = V_before if first else 0.5 * (V_before + self.V)
            return State(t, U_n, v_n, kinetic, strain, dissipated, self.external)
        F.fill(0.0)
        strain, dissipated = m.internal_forces(self.U, F, store=record, dt=self.dt)    # stresses kept on records only
        for k, h in enumerate(m.loads.history):
            self.factors[k] = h(t)
        self.external += kernels.external_forces(F.reshape(-1), self.U.reshape(-1), self.load_dofs, self.base,
                                                 self.factors, self.reacting, self.f_prev, self.u_prev)
        if self.ramps:
            self._ramp_velocity(t)
        if self.contact is not None:
            self.contact.apply(self.U, self.V, F, t, self.dt, first)
        if record:
            U_n, V_before = self.U.copy(), self.V.copy()
        kinetic = kernels.advance(self.U, self.V, F, self.inv_free, self.mass, self.dt, first)
        if self.contact is not None:
            body_kinetic, stored, friction, work = self.contact.advance(self.dt, first)
            kinetic, strain, dissipated, self.external = (kinetic + body_kinetic, strain + stored,
                                                          dissipated + friction, self.external + work)
        self._check(t, kinetic, strain, dissipated)
        self.n += 1
        if not record:
            return None
        v_n = V_before if first else 0.5 * (V_before + self.V)
        rigid = None if self.contact is None else self.contact.record.copy()
        return State(t, U_n, v_n, kinetic, strain, dissipated, self.external, rigid)

    def _ramp_velocity(self, t: float) -> None:
        """Held dofs on a ramp move at v (R(t + dt) - R(t)) / dt over this step, so that u = v R(t) at
        every step (`ramp.ramp_integral`); the work of the inertia force m a on them, the change of
        their kinetic energy 1/2 m (v_new^2 - v_old^2), is added to the external work."""
        V, inv = self.V.reshape(-1), self.inv.reshape(-1)
        for T, dofs, v in self.ramps:
            f = 1.0 if t >= T else (ramp_integral(t + self.dt, T) - ramp_integral(t, T)) / self.dt
            new = v * f
            self.external += float(np.sum(0.5 * (new * new - V[dofs] ** 2) / inv[dofs]))
            V[dofs] = new

    def _check(self, t, kinetic, strain, dissipated) -> None:
        """Abort on the energy check of `kernels.energy_check`, naming step, time and particle."""
        total = kinetic + strain + dissipated
        self.scale = kernels.energy_scale(self.n, total, self.scale, self.load_dofs, self.f_prev, self.inv_free,
                                          self.dt, self.external)
        code = kernels.energy_check(self.n, total, self.external, self.scale)
        if code:
            bad = ("non-finite energy (displacement or force is NaN or inf)" if code == 1 else
                   f"energy growth: kinetic + strain + dissipated = {total:.6g} J against external work "
                   f"{self.external:.6g} J")
            U = np.where(np.isfinite(self.U), self.U, np.inf)
            p = int(np.argmax(np.abs(U).max(axis=1)))
            raise Unstable(f"unstable at step {self.n}, t = {t:.6g} s: {bad}; largest motion at particle {p} "
                           f"(x = {self.model.particles.x[p, 0]:.4g}, y = {self.model.particles.x[p, 1]:.4g} m)")
