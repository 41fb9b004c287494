"""Model builder: a Scene becomes arrays (particles, bond groups per spring law, supports, loads).

All physics choices are resolved here once; the integrator only calls `internal_forces`.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from particle.core.crossing import bonds_cut_by_line
from particle.core.ramp import ramp_rate
from particle.core.scene import History, Scene, SceneError
from particle.core.softening import band_delta
from . import grid_kernel, kernels, perturb, stencil_gen
from .bonds import Bonds, build_bonds
from .grid import Grid, GridGroup, structure
from .lattice import Particles, build_particles
from .materials import LAWS, SOFTENING_COLUMN, STRENGTH_COLUMNS, Law, pair_params
from .selection import select

BOND_FIELDS = ("i", "j", "ex", "ey", "r0", "sx", "sy", "sr", "ki", "kj", "pid")
# unsigned indices need no negative-index wrap-around in the kernel; the image signs are exactly +-1
KERNEL_DTYPES = {"i": np.uint32, "j": np.uint32, "sx": np.int8, "sy": np.int8, "sr": np.int8}
PARALLEL_MIN_BONDS = 4_000      # below this a group's kernel runs serially (starting threads costs ~10 us a call)


@dataclass
class BondGroup:
    """Bonds sharing one spring law, in the order of `kernels.chunk_layout`: their positions in the
    model's bond table, parameter rows, state, last stresses, and the chunk bounds of the threaded
    kernel. The bond-list kernel's per-bond arrays (`arrays`, 55 B a bond) are taken from the table when
    first needed; the structured kernel never needs them (`release`)."""
    law: Law
    index: np.ndarray                 # positions of these bonds in the model's Bonds table
    pid: np.ndarray                   # (bonds,) uint32: the bond's row of `par`
    par: np.ndarray                   # (distinct parameter rows, law's columns)
    st: np.ndarray
    sn: np.ndarray                    # stresses of the last force call that stored them (a recorded step)
    tau: np.ndarray
    chunks: tuple[np.ndarray, np.ndarray, np.ndarray]     # starts, mids, coff
    cross: np.ndarray                 # (cross bonds, 3) j-forces of the cross bonds (threaded kernel)
    table: Bonds                      # the model's bond table
    cache: dict | None = None         # the built `arrays`, None until needed

    @property
    def n(self) -> int:
        return len(self.index)

    @property
    def arrays(self) -> dict[str, np.ndarray]:
        """Per bond, BOND_FIELDS in the kernels' dtypes ("pid" = the bond's row of `par`)."""
        if self.cache is None:
            self.cache = self.subset(np.arange(self.n))
        return self.cache

    def subset(self, pos: np.ndarray) -> dict[str, np.ndarray]:
        """BOND_FIELDS of the bonds at positions `pos` of the group, in the kernels' dtypes."""
        out = {k: np.ascontiguousarray(v, KERNEL_DTYPES.get(k)) for k, v in self.table.take(self.index[pos]).items()}
        out["pid"] = self.pid[pos]
        return out

    def release(self) -> None:
        """Free the bond-list arrays (rebuilt from the table if the bond-list kernel runs again)."""
        self.cache = None
        self.__dict__.pop("_args", None)

    def bond_par(self) -> np.ndarray:
        """The parameters of every bond (bonds, columns)."""
        return self.par[self.pid]

    def args(self) -> tuple:
        """The kernel arguments after (U, F): chunk bounds, scatter buffer, bond arrays (built once)."""
        if not hasattr(self, "_args"):
            self._args = (*self.chunks, self.cross, *(self.arrays[k] for k in BOND_FIELDS))
        return self._args


@dataclass(frozen=True)
class LoadSet:
    """Loads as fixed nodal force vectors times their time factor: F(t) = sum_k h_k(t) base_k."""
    dofs: list[np.ndarray]
    base: list[np.ndarray]
    history: list[History]



@dataclass(frozen=True)
class MovingDofs:
    """Held dofs moving at velocity v r(t), r the ramp of duration T (`ramp.ramp`): sorted flat dof
    indices, v [m/s] and T [s] per dof."""
    dofs: np.ndarray
    velocity: np.ndarray
    ramp: np.ndarray

    def acceleration(self, t: float) -> np.ndarray:
        """Prescribed acceleration v r'(t) of each dof [m/s2]."""
        return self.velocity * np.array([ramp_rate(t, T) for T in self.ramp])


@dataclass
class Model:
    scene: Scene
    particles: Particles
    bonds: Bonds
    groups: list[BondGroup]
    fixed: np.ndarray                 # flat dof indices held (at zero or at a prescribed velocity)
    loads: LoadSet
    v0: np.ndarray                    # (N, 3) initial velocity
    area: float                       # spring cross-section A = D b
    corotational: bool
    choices: dict = field(default_factory=dict)
    threads: int = 1
    parallel_min_bonds: int = PARALLEL_MIN_BONDS
    moving: MovingDofs = None
    kernel: str = "bond_list"         # "generated" (`stencil_gen`), "structured" (`grid`) or "bond_list"; see `use_kernel`
    kernel_reason: str = ""           # why the structured kernel does not apply ("" if it runs)
    generated_reason: str = ""        # why the generated kernel does not run on the structured layout ("" if it runs)
    kernel_request: str = "auto"
    grid: Grid | None = None
    grid_groups: list[GridGroup] | None = None

    def __post_init__(self):
        if self.moving is None:
            self.moving = MovingDofs(np.zeros(0, np.int64), np.zeros(0), np.zeros(0))

    def use_kernel(self, kind: str = "auto") -> None:
        """Run the bond forces with the generated per-stencil kernel (`particle.pm.stencil_gen`), the
        structured lattice kernel (`particle.pm.grid`) or the bond list; record the choice and the
        reason for each fall-back in `choices`. All give the same forces to round-off.

        "structured": the structured kernel wherever its layout can express the model; "auto" (the
        default of `build_model`): the structured layout for models whose laws are all stateless (the
        vectorised gather form) and for a model of one bond group with state that the generated
        half-stencil kernel runs (`stencil_gen.refusal`), and on it the generated kernel where that
        applies (`_pick_generated`); other models with state run the bond list (the structured two-pass
        form measured slower than the bond list: T2 212 against 145 us a step, T4 367 against 233, CPU
        time; several groups step in one compiled loop of bond-list groups, `multistep`); "generated":
        the same as "auto"; "bond_list": always the bond list."""
        if kind not in ("auto", "generated", "structured", "bond_list"):
            raise ValueError(f"kernel = {kind!r}: one of auto, generated, structured, bond_list")
        reason = "bond_list requested" if kind == "bond_list" else ""
        unknown = [g.law.name for g in self.groups if not grid_kernel.known(g.law.code)]
        if not reason and unknown:
            reason = f"spring law {unknown[0]} has no structured kernel"
        stateful = [g for g in self.groups if g.law.code not in grid_kernel.STATELESS]
        auto = kind in ("auto", "generated")
        if not reason and auto and stateful:
            reason = self._stateful_reason(stateful[0])
        grid = groups = None
        if not reason:
            grid, groups, reason = structure(self)
        if not reason and auto and stateful and (why := stencil_gen.refusal(grid, stateful[0], self.corotational,
                                                                          self.threaded(stateful[0]))):
            reason = self._stateful_reason(stateful[0], why)
            grid = groups = None
        self.kernel = "bond_list" if reason else "structured"
        self.kernel_reason, self.grid, self.grid_groups, self.kernel_request = reason, grid, groups, kind
        for g in self.groups:
            if reason:
                g.args()                    # built once here, shared by the elastic copies
            else:
                g.release()
        self.choices["kernel_fallback_reason"] = reason or None
        self._pick_generated()

    def _stateful_reason(self, g: BondGroup, why: str = "") -> str:
        """Why a model with state (its group g) runs the bond list under "auto" ('' where the generated
        half-stencil kernel may run it: one group; `why`, its refusal on the layout)."""
        if len(self.groups) > 1:
            why = "several bond groups (they step in one compiled loop of bond-list groups, multistep)"
        elif not why:
            why = stencil_gen.refusal(None, g, self.corotational, self.threaded(g))
        return (f"spring law {g.law.name} has state and the generated kernel does not run it: {why} (the structured "
                "two-pass form is slower than the bond list; Model.use_kernel('structured') runs it)") if why else ""

    def _pick_generated(self) -> None:
        """On the structured layout, the generated kernel where every group allows it (`stencil_gen.refusal`:
        a stateless law on one parameter row or a law of `stencil_gen.STATEFUL`, small kinematics, serial);
        `choices` records the kernel and why the generated one does not run."""
        if self.kernel == "bond_list":
            self.generated_reason = self.kernel_reason
        elif self.kernel_request == "structured":
            self.kernel, self.generated_reason = "structured", "structured requested"
        else:
            why = next((r for g in self.groups if (r := stencil_gen.refusal(self.grid, g, self.corotational,
                                                                             self.threaded(g)))), "")
            self.kernel = "generated" if not why else "structured"
            self.generated_reason = why
        self.choices["kernel"] = self.kernel
        self.choices["kernel_generated_refusal"] = self.generated_reason or None

    def group_key(self, g: BondGroup, corotational: bool) -> tuple[str, bool, float] | None:
        """(law, corotational, moment arm / r0) of group g's forces in a compiled multi-group step
        (`multistep`), or None where that step does not apply (the structured kernel, or threads)."""
        if self.kernel != "bond_list" or self.threaded(g):
            return None
        return g.law.code, bool(corotational), perturb.factor("moment_arm")

    def force_kernel(self, k: int, g: BondGroup, corotational: bool, store: bool):
        """(compiled kernel, its arguments after the step arguments up to A) for group k, whose bonds
        (or an elastic copy of them, `elastic_copy_groups`) are g."""
        if self.kernel == "bond_list":
            return kernels.bond_kernel(g.law.code, corotational, self.threaded(g)), (bool(store), *g.args())
        gg = self.grid_groups[k]
        images = tuple(gg.image_bonds[f] for f in BOND_FIELDS)
        if self._generated(g, corotational):
            run = stencil_gen.kernel(stencil_gen.key_of(self.grid, g.law.code, stencil_gen.FASTMATH))
            return run, (bool(store), *stencil_gen.layout_args(self.grid, gg), *images)
        run = grid_kernel.grid_kernel(g.law.code, corotational, self.threaded(g))
        two = grid_kernel.two_pass(g.law.code, corotational)
        return run, (bool(store), *gg.args(self.grid, two), *images)

    def _generated(self, g: BondGroup, corotational: bool) -> bool:
        """Whether group g's force call (in these kinematics) runs the generated kernel."""
        return self.kernel == "generated" and not stencil_gen.refusal(self.grid, g, corotational, self.threaded(g))

    def compiled_kernels(self) -> frozenset[tuple]:
        """The compiled kernels a run of this model calls, each as (path, law, corotational, threaded):
        the elastic force kernel of the stable time step (small kinematics), and the steps' kernels:
        the multi-group loop of `multistep` (path "multistep", the tuple of group keys) where it
        applies, else every group's force kernel (and these too where a support ramp needs the
        Python step)."""
        out = {(self._path(g, False), "elastic", False, self.threaded(g)) for g in self.groups}
        keys = tuple(self.group_key(g, self.corotational) for g in self.groups)
        multi = len(keys) > 1 and None not in keys
        if multi:
            out.add(("multistep", keys, False, False))
        if not multi or np.any(self.moving.ramp > 0.0):
            out |= {(self._path(g, self.corotational), g.law.code, bool(self.corotational), self.threaded(g))
                    for g in self.groups}
        return frozenset(out)

    def _path(self, g: BondGroup, corotational: bool) -> str:
        """The kernel a group's force call compiles: bond_list, structured, or generated/<its digest>."""
        if self.grid is not None and self._generated(g, corotational):
            return "generated/" + stencil_gen.digest(stencil_gen.key_of(self.grid, g.law.code, stencil_gen.FASTMATH))
        return "structured" if self.kernel == "generated" else self.kernel

    def set_threads(self, n: int) -> None:
        """Run the bond kernels of groups with at least `parallel_min_bonds` bonds on n threads (1 =
        serial; smaller groups stay serial, where starting threads costs more than it saves); results
        agree with serial to round-off."""
        import numba
        if not 1 <= n <= numba.config.NUMBA_NUM_THREADS:
            raise ValueError(f"threads = {n}: must be between 1 and {numba.config.NUMBA_NUM_THREADS} "
                             "(the cores numba sees)")
        numba.set_num_threads(n)
        threaded = [self.threaded(g) for g in self.groups]
        self.threads = n
        stateful = any(g.law.code not in grid_kernel.STATELESS for g in self.groups)
        if stateful and self.kernel_request in ("auto", "generated") and threaded != [self.threaded(g) for g in
                                                                                         self.groups]:
            self.use_kernel(self.kernel_request)     # a law with state: the serial generated kernel or the bond list
        else:
            self._pick_generated()

    @property
    def n_dofs(self) -> int:
        return 3 * self.particles.n

    def internal_forces(self, U: np.ndarray, F: np.ndarray, groups: list[BondGroup] | None = None,
                        corotational: bool | None = None, store: bool = True, dt: float = 0.0
                        ) -> tuple[float, float]:
        """Add the spring forces and moments at U (N, 3) into F (N, 3), update the spring state, and
        return the stored (strain) and dissipated energy [J]; `store` keeps the bond stresses; dt [s] is
        the time step the call advances (rate-dependent laws; 0 = a force call outside a time step)."""
        corot = self.corotational if corotational is None else corotational
        stored = dissipated = 0.0
        idle = idle_step_args(F, dt)
        for k, g in enumerate(self.groups if groups is None else groups):
            run, args = self.force_kernel(k, g, corot, store)
            out = run(0, 0, U, *idle, *args, self.area, g.par, g.st, g.sn, g.tau)
            stored += out[3]
            dissipated += out[4]
        return stored, dissipated

    def threaded(self, g: BondGroup) -> bool:
        """Whether group g runs on the threads (see `set_threads`)."""
        return self.threads > 1 and g.n >= self.parallel_min_bonds

    def bond_stress(self) -> tuple[np.ndarray, np.ndarray]:
        """Normal and shear stress of every bond, in the order of `bonds` [Pa]."""
        sn, tau = np.zeros(self.bonds.n), np.zeros(self.bonds.n)
        for g in self.groups:
            sn[g.index], tau[g.index] = g.sn, g.tau
        return sn, tau

    def bond_state(self) -> dict[str, np.ndarray]:
        """Every state variable of the laws in use, per bond in the order of `bonds` (0 where absent)."""
        out: dict[str, np.ndarray] = {}
        for g in self.groups:
            for k, name in enumerate(g.law.state_names):
                out.setdefault(name, np.zeros(self.bonds.n))[g.index] = g.st[:, k]
        return out

    def elastic_copy_groups(self) -> list[BondGroup]:
        """The same bonds with elastic springs of the initial moduli, for force calls that store no stresses
        (the stable time step): the stress arrays are the groups' own, not copies (320 MB at 1e7 particles)."""
        return [replace(g, law=LAWS["elastic"], par=np.ascontiguousarray(g.par[:, :2]), st=np.zeros((g.n, 0)),
                        cross=np.zeros_like(g.cross)) for g in self.groups]


def idle_step_args(F: np.ndarray, dt: float) -> tuple:
    """The time-step arguments of a kernel call with n = 0 (a force call only; they go unused but for
    dt, which rate-dependent laws read), records included."""
    empty, index, none, flags = np.zeros(0), np.zeros(0, np.int64), np.zeros((0, 0)), np.zeros(0, np.bool_)
    return F, F, F, F, dt, index, none, none, flags, empty, empty, 0.0, 0.0, index, none, index, index


def build_model(scene: Scene) -> Model:
    p = build_particles(scene)
    b = build_bonds(scene, p)
    _check_weaken_lines(scene, p, b)
    groups = _groups(scene, p, b)
    fixed = _fixed_dofs(scene, p)
    loads = _loads(scene, p)
    v0 = np.zeros((p.n, 3))
    for name, iv in scene.initial_velocity.items():
        idx, _ = select(scene, p, iv.select, f"initial_velocity.{name}.select")
        v0[idx, 0], v0[idx, 1] = iv.value
    v0.ravel()[fixed] = 0.0
    held = _held_motions(scene, p)
    for name, s in scene.supports.items():
        idx, _ = select(scene, p, s.select, f"supports.{name}.select")
        for k, comp in enumerate("xy"):
            if comp in s.dofs:
                v0[idx, k] = s.velocity[k] if s.velocity_ramp == 0.0 else 0.0
    moving = {d: (v, ramp) for d, (_, v, ramp) in held.items() if v != 0.0}
    dofs = np.array(sorted(moving), np.int64)
    moving_dofs = MovingDofs(dofs, np.array([moving[d][0] for d in dofs]), np.array([moving[d][1] for d in dofs]))
    sol = scene.solver
    choices = {
        "method": sol.method, "beta": sol.beta, "weight": sol.weight, "radius_factor": sol.radius_factor,
        "influence_radius_m": b.radius, "boundary": sol.boundary, "n0_interior": b.n0_interior,
        "shear_factor": sol.shear_factor, "kinematics": sol.kinematics,
        "moment_arm": "r0/2 per particle (energy-consistent; the printed r_ij is the bond length)",
        "shear_strain": "gamma = (du . t)/r0 - (theta_i + theta_j)/2",
        "effective_shear_modulus_beta1": "shear_factor * G / 2 on the square lattice",
        "mass": "rho D^2 b", "rotary_inertia": "m D^2 / 6",
        "symmetry": "mirror neighbours (u* = -u, v* = v, theta* = -theta for an x-plane)",
        "mass_scaling": sol.mass_scaling,
        "notches": "bonds cut by a notch (or its mirror image) removed; faces treated as free surfaces "
                   "by the boundary treatment",
        "crack_band_width_m": b.band_width,
    }
    model = Model(scene, p, b, groups, fixed, loads, v0, p.spacing * p.thickness,
                  sol.kinematics == "corotational", choices, moving=moving_dofs)
    model.use_kernel("auto")
    return model


def _groups(scene: Scene, p: Particles, b: Bonds) -> list[BondGroup]:
    mats = [scene.materials[n] for n in p.material_names]
    mi, mj = p.material[b.i], p.material[b.j]
    pair_code = mi * len(mats) + mj
    laws: dict[str, list] = {}
    for code in np.unique(pair_code):
        law, par = pair_params(mats[code // len(mats)], mats[code % len(mats)], scene.solver.shear_factor)
        if scene.solver.elastic:                      # an elastic analysis: initial moduli, no state
            law, par = LAWS["elastic"], par[:2]
        laws.setdefault(law.name, []).append((code, par))
    groups = []
    for name, items in laws.items():
        law = LAWS[name]
        idx = np.flatnonzero(np.isin(pair_code, [c for c, _ in items]))
        perm, starts, mids, coff = kernels.chunk_layout(b.i[idx], b.j[idx], p.n)
        idx = idx[perm]
        width = max(len(par) for _, par in items)
        table = np.zeros((len(mats) ** 2, width))
        for code, par in items:
            table[code, :len(par)] = par
        par = table[pair_code[idx]]
        par[:, 1] *= perturb.factor("shear_modulus")         # test hook, identity by default
        _weaken(scene, p, b, idx, par, STRENGTH_COLUMNS[name])
        if name in SOFTENING_COLUMN:
            _crack_band(mats, mi[idx], mj[idx], b.r0[idx], par, SOFTENING_COLUMN[name], b.band_width)
        rows, pid = _distinct_rows(par)
        groups.append(BondGroup(law, idx, pid, np.ascontiguousarray(rows),
                                np.zeros((len(idx), law.n_state)), np.zeros(len(idx)), np.zeros(len(idx)),
                                (starts, mids, coff), np.zeros((int((starts[1:] - mids).sum()), 3)), b))
    return groups


def _distinct_rows(par: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distinct rows, row index of each bond as uint32): each column factorised on its own (1D
    unique), the codes combined into one integer key (a scene has a few distinct rows)."""
    key = np.zeros(len(par), np.int64)
    radix = 1
    for col in par.T:
        values, code = np.unique(col, return_inverse=True)
        if radix * len(values) >= 2 ** 62:                   # too many distinct values for one key
            key = np.unique(key, return_inverse=True)[1].reshape(-1).astype(np.int64)
            radix = int(key.max()) + 1 if len(key) else 1
        key += radix * code.reshape(-1)
        radix *= len(values)
    _, first, pid = np.unique(key, return_index=True, return_inverse=True)
    return par[first], pid.reshape(-1).astype(np.uint32)


def crossing(p: Particles, b: Bonds, idx: np.ndarray, axis: str, at: float) -> np.ndarray:
    """Mask of the bonds `idx` cut by the line axis = at (the half-open rule of `crossing.line_cuts`)."""
    return bonds_cut_by_line(p.x, b.i[idx], b.r0[idx], b.ex[idx], b.ey[idx], axis, at, p.spacing)[0]


def _check_weaken_lines(scene: Scene, p: Particles, b: Bonds) -> None:
    """Refuse a weaken line that cuts no bond, naming the nearest lines that do."""
    for name, w in scene.weaken.items():
        bonds_cut_by_line(p.x, b.i, b.r0, b.ex, b.ey, w.axis, w.at, p.spacing, f"weaken.{name}.line.{w.axis}")


def _weaken(scene: Scene, p: Particles, b: Bonds, idx: np.ndarray, par: np.ndarray, cols) -> None:
    for w in scene.weaken.values():
        hit = crossing(p, b, idx, w.axis, w.at)
        for c in cols:
            par[hit, c] *= w.factor


def _crack_band(mats, mi, mj, r0, par, col, band: float) -> None:
    """Tension softening slope Es of each concrete spring (column `col` of `par`; ft = column 2).

    softening_modulus with crack_band_length h (Bazant & Oh 1983): the spring's fracture energy per
    unit area, 1/2 ft^2 (1/E + 1/Es) r0, equals that of a band of width h: 1/Es_b = (h/r0)(1/E + 1/Es) - 1/E.
    fracture_energy G_F: every spring's energy density under the envelope is g = G_F / h_b, with h_b
    the lattice's band width (`Bonds.band_width`, h_b = D at beta = 1), so that a straight crack that
    breaks the springs crossing it dissipates G_F per unit area; g = ft^2/(2E) + ft^2/Es PHI (the law's
    area, `particle.core.softening`), so 1/Es = delta/ft (`band_delta`): linear (PHI = 1/2)
    1/Es = 2 g/ft^2 - 1/E, exponential 1/Es = g/ft^2 - 1/(2E).
    1/Es <= 0 is a snap-back of the spring (G_F <= ft^2 h_b / (2E)) and is refused."""
    for k, m in enumerate(mats):
        if m.model != "concrete":
            continue
        sel = (mi == k) | (mj == k)
        E, gf, h = m.E, m.params["fracture_energy"], m.params["crack_band_length"]
        if gf > 0.0:
            ft = par[sel, 2]
            inv = np.where(ft > 0, band_delta(gf, np.maximum(ft, 1e-300), E, band, m.softening)
                           / np.maximum(ft, 1e-300), 1.0 / E)
            if np.any(inv <= 0):
                ft_max = float(ft.max())
                raise SceneError(f"materials.{m.name}.fracture_energy", gf,
                                 f"gives a snap-back of the springs (band width {band:.4g} m, ft = {ft_max:.4g} Pa); "
                                 f"must be > ft^2 h / (2E) = {ft_max ** 2 * band / (2 * E):.4g} J/m2")
            par[sel, col] = 1.0 / inv
        elif h > 0:
            Es = m.params["softening_modulus"]
            inv = (h / r0[sel]) * (1 / E + 1 / Es) - 1 / E
            if np.any(inv <= 0):
                raise SceneError(f"materials.{m.name}.crack_band_length", h,
                                 f"is too short for springs of length {r0[sel].max():.4g} m (snap-back); must be > "
                                 f"{r0[sel].max() / (1 + E / Es):.4g} m")
            par[sel, col] = 1.0 / inv


def _held_motions(scene: Scene, p: Particles) -> dict[int, tuple[str, float, float]]:
    """Every held translation dof -> (support, velocity, ramp). A dof that two supports hold at different
    velocities (or ramps; at rest counts as velocity 0), or a support moving particles next to a symmetry
    plane across it (their mirror images move the other way), is refused by name, as the FEM does."""
    held: dict[int, tuple[str, float, float]] = {}
    for name, s in scene.supports.items():
        idx, _ = select(scene, p, s.select, f"supports.{name}.select")
        for k, comp in enumerate("xy"):
            if comp not in s.dofs:
                continue
            near = [m.name for m in scene.symmetry.values() if "xy".index(m.axis) == k and
                    np.any(np.abs(p.x[idx, k] - m.at) <= 0.5 * p.spacing * (1 + 1e-6))]
            if s.velocity[k] != 0.0 and near:
                raise SceneError(f"supports.{name}.velocity", list(s.velocity), f"moves particles next to symmetry "
                                 f"plane '{near[0]}' across it (their mirror images move the other way)")
            mine = (name, s.velocity[k], s.velocity_ramp if s.velocity[k] != 0.0 else 0.0)
            for d in (3 * idx + k).tolist():
                other = held.setdefault(d, mine)
                if other[1:] != mine[1:]:
                    raise SceneError(f"supports.{name}.velocity", list(s.velocity),
                                     f"holds {comp} of particles that support '{other[0]}' holds at another velocity "
                                     f"({other[1]:g} m/s, ramp {other[2]:g} s): a dof has one prescribed motion")
    return held


def _fixed_dofs(scene: Scene, p: Particles) -> np.ndarray:
    comp = {"x": 0, "y": 1, "rot": 2}
    out = []
    for name, s in scene.supports.items():
        idx, _ = select(scene, p, s.select, f"supports.{name}.select")
        for d in s.dofs:
            out.append(3 * idx + comp[d])
    return np.unique(np.concatenate(out)) if out else np.zeros(0, np.int64)


def _loads(scene: Scene, p: Particles) -> LoadSet:
    dofs, base, hist = [], [], []
    for name, ld in scene.loads.items():
        idx, w = select(scene, p, ld.select, f"loads.{name}.select")
        dofs.append(np.concatenate([3 * idx, 3 * idx + 1]))
        base.append(np.concatenate([ld.force * ld.direction[0] * w, ld.force * ld.direction[1] * w]))
        hist.append(ld.history)
    return LoadSet(dofs, base, hist)
