"""The scene's records (frozen dataclasses, SI units) and the values each field allows.

Every other module receives a `Scene` and never reads TOML or re-validates (`read.py` builds it).
"""
from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

METHODS = ("pm", "dem", "fem")
WEIGHTS = ("paper", "linear", "cosine")
BOUNDARY = ("none", "ghost", "interior_n0", "none_no_images")
KINEMATICS = ("small", "corotational")
SUPPORT_KINDS = {"fixed": ("x", "y", "rot"), "pinned": ("x", "y"), "roller": None}
PROBE_KINDS = ("displacement", "velocity", "rotation", "bond_stress", "bond_strain",
               "particle_stress", "section_force", "energy", "opening", "reaction", "contact")
SOFTENING = ("linear", "exponential", "bilinear", "cornelissen")   # curves: particle.core.softening
ENERGY_TERMS = ("kinetic", "strain", "dissipated", "external", "error")
EDGES = ("top", "bottom", "left", "right")
BETA_RANGE = (1.0, 25.0)        # the studies reach 25 (fixed Ar = 25 mm at D = 5 mm)
PROBE_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_.-]*")
RESERVED_COLUMNS = ("t",)       # history.csv's time column; the energy bookkeeping uses 'energy:*'
NAMED_TABLES = ("materials", "bodies", "supports", "symmetry", "loads", "weaken", "initial_velocity", "probes", "rigid")

DERIVED = "derived"
# Material models and their parameters: name -> default (None = required; DERIVED = computed).
MATERIAL_MODELS: dict[str, dict[str, Any]] = {
    "elastic": {},
    "elastoplastic": {"yield_stress": None, "shear_yield_stress": 0.0, "hardening_modulus": 0.0},
    "concrete": {"compressive_strength": None, "tensile_strength": None, "softening_modulus": DERIVED,
                 "fracture_energy": DERIVED, "cohesion": DERIVED, "friction_angle": DERIVED,
                 "residual_cohesion": DERIVED, "cohesion_fades": DERIVED, "crack_band_length": 0.0},
}
MATERIAL_CHOICES = {"concrete": ("softening",)}          # string-valued keys, stored as Material fields
MATERIAL_TABLES = {"elastoplastic": ("rate",)}            # table-valued keys, flattened into params
# rate dependence of the yield stress: kind -> parameters (name, default, unit, lower bound (open)).
# Cowper-Symonds sigma_y,dyn = sigma_y (1 + (rate / D)^(1/q)); the defaults are the usual mild-steel values.
RATE_KINDS = {"cowper_symonds": (("D", 40.4, "1/s", 0.0), ("q", 5.0, "-", 0.0))}
RIGID_SHAPES = ("circle", "plate")
RIGID_MOTIONS = ("fixed", "prescribed", "free")
COMPOSITE_KEYS = ("model", "concrete", "steel", "bar_area", "E", "nu", "density", "tensile_yield",
                  "compressive_yield", "shear_yield_stress")


@dataclass(frozen=True)
class Material:
    """Isotropic material (SI): E [Pa], nu [-], density [kg/m3]; model-specific `params` [Pa, deg, J/m2];
    `softening` is the shape of the concrete tension-softening curve (one of SOFTENING)."""
    name: str
    model: str
    E: float
    nu: float
    density: float
    params: dict[str, float] = field(default_factory=dict)
    softening: str = "linear"

    @property
    def G(self) -> float:
        return self.E / (2.0 * (1.0 + self.nu))


@dataclass(frozen=True)
class Body:
    """A rectangle [x0, x0+lx] x [y0, y0+ly] filled with particles of diameter `spacing` [m]."""
    name: str
    origin: tuple[float, float]
    size: tuple[float, float]
    spacing: float
    thickness: float
    material: str

    @property
    def shape(self) -> tuple[int, int]:
        return (round(self.size[0] / self.spacing), round(self.size[1] / self.spacing))


@dataclass(frozen=True)
class Selection:
    """Particles picked by `point` (nearest), `box` (centres inside) or `edge` (outer row, by overlap)."""
    kind: str
    point: tuple[float, float] | None = None
    box: tuple[float, float, float, float] | None = None
    edge: str | None = None
    span: tuple[float, float] | None = None
    body: str | None = None


@dataclass(frozen=True)
class Support:
    """Held dofs; with `velocity` v [m/s] the held translations move at v r(t), r the smooth ramp of
    duration `velocity_ramp` [s] (particle/core/ramp.py; 0 = constant velocity from t = 0)."""
    name: str
    kind: str
    dofs: tuple[str, ...]
    select: Selection
    velocity: tuple[float, float] = (0.0, 0.0)
    velocity_ramp: float = 0.0


@dataclass(frozen=True)
class Notch:
    """A cut along the segment `start` -> `end` [m]: every spring crossing it is removed."""
    name: str
    start: tuple[float, float]
    end: tuple[float, float]


@dataclass(frozen=True)
class Weaken:
    """Strengths of the springs crossing the line `axis` = `at` are multiplied by `factor`."""
    name: str
    axis: str
    at: float
    factor: float


@dataclass(frozen=True)
class Symmetry:
    """Mirror plane `axis` = `at`: the mirror image of the body is a neighbour (SPEC §1)."""
    name: str
    axis: str
    at: float


@dataclass(frozen=True)
class History:
    """Piecewise-linear time factor: points (t [s], factor [-]); constant after the last point."""
    times: tuple[float, ...]
    values: tuple[float, ...]

    def __call__(self, t: float) -> float:
        ts, vs = self.times, self.values
        if t <= ts[0]:
            return vs[0] if t == ts[0] else 0.0 if ts[0] > 0 else vs[0]
        if t >= ts[-1]:
            return vs[-1]
        lo, hi = 0, len(ts) - 1
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if ts[mid] <= t:
                lo = mid
            else:
                hi = mid
        t0, t1 = ts[lo], ts[hi]
        return vs[lo] + (vs[hi] - vs[lo]) * (t - t0) / (t1 - t0) if t1 > t0 else vs[hi]

    def at(self, t: np.ndarray) -> np.ndarray:
        """The factor at every time of `t` [s]: `__call__`'s branches and operations element by element (the
        same doubles), the interval found by `searchsorted` (the last point at or before t)."""
        ts, vs, t = np.asarray(self.times, float), np.asarray(self.values, float), np.asarray(t, float)
        hi = np.minimum(np.searchsorted(ts, t, side="right"), len(ts) - 1)
        lo = np.maximum(hi - 1, 0)
        t0, t1 = ts[lo], ts[hi]
        span = t1 > t0
        inside = np.where(span, vs[lo] + (vs[hi] - vs[lo]) * (t - t0) / np.where(span, t1 - t0, 1.0), vs[hi])
        before = np.where(t == ts[0], vs[0], 0.0 if ts[0] > 0 else vs[0])
        return np.where(t <= ts[0], before, np.where(t >= ts[-1], vs[-1], inside))


@dataclass(frozen=True)
class Load:
    """Total force `force` [N] along `direction`, times `history(t)`, shared over the selection."""
    name: str
    select: Selection
    force: float
    direction: tuple[float, float]
    history: History


@dataclass(frozen=True)
class InitialVelocity:
    name: str
    select: Selection
    value: tuple[float, float]


@dataclass(frozen=True)
class Rigid:
    """A rigid body (scene/rigid.py): a circle of radius `size` or a plate of width `size` with the outward
    unit normal `normal` of its contact face, at `position` [m]; `motion` fixed | prescribed (velocity v
    times the ramp of duration velocity_ramp) | free (mass [kg], inertia [kg m2], 0 = no rotation,
    initial velocity [m/s], gravity [m/s2]); Coulomb `friction` [-]; `penalty` factor on the contact stiffness."""
    name: str
    shape: str
    size: float
    position: tuple[float, float]
    motion: str
    normal: tuple[float, float] = (0.0, 1.0)
    velocity: tuple[float, float] = (0.0, 0.0)
    velocity_ramp: float = 0.0
    mass: float = 0.0
    inertia: float = 0.0
    gravity: tuple[float, float] = (0.0, 0.0)
    friction: float = 0.0
    penalty: float = 1.0


@dataclass(frozen=True)
class Probe:
    """A named read-out. opening: u(between[1]) - u(between[0]) at the particles (nodes) nearest the two
    points, component x, y or normal (along the unit vector from point 1 to point 2) [m]. reaction:
    the total force that the support `support` exerts on the body through its held dofs in `component`,
    over the full thickness [N] (a support pushing the body towards -y gives a negative value).
    contact: the total force that the rigid body `body` exerts on the particles (nodes) [N]; a
    displacement, velocity or rotation with `body` reads that rigid body's motion."""
    name: str
    kind: str
    at: tuple[float, float] | None
    component: str
    line: tuple[str, float] | None = None
    between: tuple[tuple[float, float], tuple[float, float]] | None = None
    support: str | None = None
    body: str | None = None

    @property
    def unit(self) -> str:
        return {"displacement": "m", "velocity": "m/s", "rotation": "rad", "bond_stress": "Pa",
                "bond_strain": "-", "particle_stress": "Pa", "section_force": "N",
                "energy": "J", "opening": "m", "reaction": "N", "contact": "N"}[self.kind]


@dataclass(frozen=True)
class Solver:
    method: str = "pm"
    beta: float = 1.0
    weight: str = "paper"
    radius_factor: float = 1.0
    boundary: str = "ghost"
    shear_factor: float = 1.0
    kinematics: str = "small"
    elastic: bool = False
    safety: float = 0.8
    t_end: float = 0.04
    dt: float | None = None
    fem_element: str = "quad2"
    fem_refine: int = 1
    mass_scaling: float = 1.0


@dataclass(frozen=True)
class Output:
    history_every: int = 1
    frames_every: int = 0
    checkpoint_every: int = 0
    progress_every: float = 5.0
    history_dt: float = 0.0      # s; > 0: record at the first step at or after every multiple (not with history_every)
    frames_dt: float = 0.0       # s; > 0: a frame at the first step at or after every multiple (not with frames_every)


@dataclass(frozen=True)
class Scene:
    title: str
    materials: dict[str, Material]
    bodies: dict[str, Body]
    supports: dict[str, Support]
    symmetry: dict[str, Symmetry]
    loads: dict[str, Load]
    weaken: dict[str, Weaken]
    initial_velocity: dict[str, InitialVelocity]
    probes: dict[str, Probe]
    solver: Solver
    output: Output
    notches: dict[str, Notch] = field(default_factory=dict)
    rigid: dict[str, Rigid] = field(default_factory=dict)
    raw: dict = field(repr=False, compare=False, default_factory=dict)

    @property
    def spacing(self) -> float:
        return next(iter(self.bodies.values())).spacing

    @property
    def thickness(self) -> float:
        return next(iter(self.bodies.values())).thickness

    def digest(self) -> str:
        """Hash of the resolved scene (for caches)."""
        return hashlib.sha256(json.dumps(self.raw, sort_keys=True).encode()).hexdigest()[:16]
