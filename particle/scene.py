"""Scene: the single source of truth of a run, read from TOML, validated once, SI units.

Every other module receives a `Scene` and never reads TOML or re-validates. Any field can be
overridden before validation with ``--set dotted.path=value`` (value parsed as TOML).
"""
from __future__ import annotations

import copy
import difflib
import hashlib
import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import schema as S
from .schema import SceneError

METHODS = ("pm", "dem", "fem")
WEIGHTS = ("paper", "linear", "cosine")
BOUNDARY = ("none", "ghost", "interior_n0", "none_no_images")
KINEMATICS = ("small", "corotational")
SUPPORT_KINDS = {"fixed": ("x", "y", "rot"), "pinned": ("x", "y"), "roller": None}
PROBE_KINDS = ("displacement", "velocity", "rotation", "bond_stress", "bond_strain",
               "particle_stress", "section_force", "energy", "opening", "reaction")
SOFTENING = ("linear", "exponential")
ENERGY_TERMS = ("kinetic", "strain", "dissipated", "external", "error")
EDGES = ("top", "bottom", "left", "right")
BETA_RANGE = (1.0, 25.0)        # the studies reach 25 (fixed Ar = 25 mm at D = 5 mm)
PROBE_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_.-]*")
RESERVED_COLUMNS = ("t",)       # history.csv's time column; the energy bookkeeping uses 'energy:*'
NAMED_TABLES = ("materials", "bodies", "supports", "symmetry", "loads", "weaken", "initial_velocity", "probes")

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
COMPOSITE_KEYS = ("model", "concrete", "steel", "bar_area", "E", "nu", "density", "tensile_yield",
                  "compressive_yield", "shear_yield_stress")


@dataclass(frozen=True)
class Material:
    """Isotropic material (SI): E [Pa], nu [-], density [kg/m3]; model-specific `params` [Pa, deg, J/m2];
    `softening` is the shape of the concrete tension-softening curve ("linear" | "exponential")."""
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
    duration `velocity_ramp` [s] (particle/ramp.py; 0 = constant velocity from t = 0)."""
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
class Probe:
    """A named read-out. opening: u(between[1]) - u(between[0]) at the particles (nodes) nearest the two
    points, component x, y or normal (along the unit vector from point 1 to point 2) [m]. reaction:
    the total force that the support `support` exerts on the body through its held dofs in `component`,
    over the full thickness [N] (a support pushing the body towards -y gives a negative value)."""
    name: str
    kind: str
    at: tuple[float, float] | None
    component: str
    line: tuple[str, float] | None = None
    between: tuple[tuple[float, float], tuple[float, float]] | None = None
    support: str | None = None

    @property
    def unit(self) -> str:
        return {"displacement": "m", "velocity": "m/s", "rotation": "rad", "bond_stress": "Pa",
                "bond_strain": "-", "particle_stress": "Pa", "section_force": "N",
                "energy": "J", "opening": "m", "reaction": "N"}[self.kind]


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


TOP_KEYS = ("title", "units", "materials", "bodies", "supports", "symmetry", "loads", "weaken",
            "notches", "initial_velocity", "probes", "solver", "output")


def load_scene(path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> Scene:
    """Read a TOML scene, apply ``dotted.key=value`` overrides, validate."""
    path = Path(path)
    try:
        if path.is_dir():
            raise SceneError("scene", str(path), "is a directory; give a scene file (.toml)")
        if not path.is_file():
            raise SceneError("scene", str(path), "file does not exist")
    except OSError as exc:
        raise SceneError("scene", str(path), f"cannot be read ({exc.strerror})") from None
    try:
        raw = tomllib.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise SceneError("scene", str(path), f"is not a UTF-8 text file (byte {exc.start}); a scene is TOML text") from None
    except OSError as exc:
        raise SceneError("scene", str(path), f"cannot be read ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise SceneError("scene", str(path), f"is not valid TOML ({exc})") from None
    raw_new = apply_overrides(raw, overrides)
    try:
        return parse_scene(raw_new)
    except SceneError as exc:
        raise _with_suggestion(exc, raw, raw_new) from None


def _with_suggestion(exc: SceneError, raw: dict, raw_new: dict) -> SceneError:
    """An error inside a named entry that only --set created (a typo'd name): add the nearest
    existing names (difflib)."""
    parts = exc.field.split(".")
    if len(parts) < 2 or parts[0] not in NAMED_TABLES or not isinstance(raw.get(parts[0], {}), dict):
        return exc
    old = raw.get(parts[0], {})
    if parts[1] in old or parts[1] not in raw_new.get(parts[0], {}):
        return exc
    near = difflib.get_close_matches(parts[1], list(old), n=3, cutoff=0.5)
    hint = f"did you mean {' or '.join(repr(n) for n in near)}?" if near else f"existing: {', '.join(old) or 'none'}"
    return SceneError(exc.field, exc.value, f"{exc.allowed} ('{parts[0]}.{parts[1]}' was created by --set; {hint})")


def _override_path(key: str, item: str) -> list[str]:
    """The parts of a dotted key, TOML quoting allowed (bodies."beam".x = bodies.beam.x)."""
    try:
        node = tomllib.loads(f"{key} = 0")
    except tomllib.TOMLDecodeError:
        raise SceneError("--set", item, "the key must be a dotted TOML key, e.g. bodies.beam.spacing") from None
    parts = []
    while isinstance(node, dict):
        (k, node), = node.items()
        parts.append(k)
    return parts


def apply_overrides(raw: dict, overrides: list[str] | tuple[str, ...]) -> dict:
    raw = copy.deepcopy(raw)
    for item in overrides:
        if "=" not in item:
            raise SceneError("--set", item, "must look like dotted.path=value")
        key, text = item.split("=", 1)
        key = key.strip()
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            value = text
        parts = _override_path(key, item)
        node = raw
        for i, p in enumerate(parts[:-1]):
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise SceneError(".".join(parts[: i + 1]), node, "is not a table; cannot set a key inside it")
        node[parts[-1]] = value
    return raw


def parse_scene(raw: Any) -> Scene:
    """Validate a scene dictionary; raise `SceneError` naming the first bad field."""
    S.table(raw, "scene")
    S.keys(raw, TOP_KEYS, "")
    units = S.table(raw.get("units", {"system": "SI"}), "units")
    S.keys(units, ("system",), "units")
    S.choice(units, "system", "units", ("SI",), "SI")
    materials = {n: _material(n, m) for n, m in _named(raw, "materials", required=True).items()}
    bodies = {n: _body(n, b, materials) for n, b in _named(raw, "bodies", required=True).items()}
    _check_bodies(bodies)
    for n, m in list(materials.items()):
        if m.model == "composite":
            materials[n] = _composite(n, raw["materials"][n], materials, bodies)
    box = _bounding_box(bodies)
    solver = _solver(S.table(raw.get("solver", {}), "solver"))
    symmetry = {n: _symmetry(n, s, box) for n, s in _named(raw, "symmetry").items()}
    supports = {n: _support(n, s, box, bodies) for n, s in _named(raw, "supports").items()}
    loads = {n: _load(n, l, box, bodies) for n, l in _named(raw, "loads").items()}
    weaken = {n: _weaken(n, w, box) for n, w in _named(raw, "weaken").items()}
    notches = {n: _notch(n, c, box) for n, c in _named(raw, "notches").items()}
    vel = {n: _initial_velocity(n, v, box, bodies) for n, v in _named(raw, "initial_velocity").items()}
    probes = {n: _probe(n, p, box, supports) for n, p in _named(raw, "probes").items()}
    output = _output(S.table(raw.get("output", {}), "output"))
    title = S.string(raw, "title", "", "untitled")
    return Scene(title, materials, bodies, supports, symmetry, loads, weaken, vel, probes, solver, output,
                 notches=notches, raw=raw)


def _named(raw: dict, key: str, required: bool = False) -> dict:
    d = raw.get(key)
    if d is None:
        if required:
            raise SceneError(key, None, "is required: at least one named table, e.g. [" + key + ".name]")
        return {}
    S.table(d, key)
    if required and not d:
        raise SceneError(key, d, "must hold at least one named table")
    for n, v in d.items():
        S.table(v, f"{key}.{n}")
    return d


def _material(name: str, d: dict) -> Material:
    """Concrete defaults (Mohr-Coulomb fitted through the uniaxial strengths, Chen 1982):
    cohesion c = sqrt(fc ft) / 2, friction angle phi = asin((fc - ft) / (fc + ft)); after the limit is
    reached the spring slides at it (residual_cohesion = c; a lower value models cohesion loss).
    Tension softening: either `softening_modulus` Es [Pa] (the paper's reading) or `fracture_energy`
    G_F [J/m2] (crack band), exactly one; the other is stored as 0.0 (= not given; fracture_energy = 0
    may also be written, so that an override can switch a scene back to softening_modulus)."""
    p = f"materials.{name}"
    model = S.choice(d, "model", p, (*MATERIAL_MODELS, "composite"), "elastic")
    if model == "composite":
        return Material(name, model, 1.0, 0.0, 1.0, {})          # resolved by _composite once bodies are known
    extra = MATERIAL_MODELS[model]
    S.keys(d, ("model", "E", "nu", "density", *extra, *MATERIAL_CHOICES.get(model, ()),
               *MATERIAL_TABLES.get(model, ())), p)
    E = S.number(d, "E", p, lo=0.0, lo_open=True)
    nu = S.number(d, "nu", p, 0.0, lo=0.0, hi=0.499)
    rho = S.number(d, "density", p, lo=0.0, lo_open=True)
    params = {}
    for k, default in extra.items():
        if default is None:
            params[k] = S.number(d, k, p, lo=0.0, lo_open=True)
        elif default is not DERIVED:
            params[k] = S.number(d, k, p, default, lo=0.0)
    softening = "linear"
    if model == "elastoplastic":
        params["rate_D"], params["rate_q"] = _rate(d, p)
    if model == "concrete":
        params["fracture_energy"] = S.number(d, "fracture_energy", p, 0.0, lo=0.0)
        if ("softening_modulus" in d) == (params["fracture_energy"] > 0.0):
            raise SceneError(f"{p}.softening_modulus" if "softening_modulus" in d else f"{p}.fracture_energy",
                             d.get("softening_modulus", d.get("fracture_energy")),
                             "give exactly one of softening_modulus [Pa] or fracture_energy [J/m2] (> 0)")
        params["softening_modulus"] = (S.number(d, "softening_modulus", p, lo=0.0, lo_open=True)
                                       if "softening_modulus" in d else 0.0)      # 0.0: derived from G_F
        softening = S.choice(d, "softening", p, SOFTENING, "linear")
        if params["fracture_energy"] > 0.0 and params["crack_band_length"] > 0.0:
            raise SceneError(f"{p}.crack_band_length", params["crack_band_length"], "scales softening_modulus only; "
                             "with fracture_energy the band is the lattice's (allowed: 0 or omitted)")
        if softening != "linear" and params["fracture_energy"] == 0.0:
            raise SceneError(f"{p}.softening", softening, "needs fracture_energy (softening_modulus gives a "
                             "linear curve); allowed with softening_modulus: linear")
        fc, ft = params["compressive_strength"], params["tensile_strength"]
        if ft >= fc:
            raise SceneError(f"{p}.tensile_strength", ft,
                             f"must be < compressive_strength ({fc:g}); concrete is weaker in tension")
        params["cohesion"] = S.number(d, "cohesion", p, 0.5 * math.sqrt(fc * ft), lo=0.0)
        params["friction_angle"] = S.number(d, "friction_angle", p, math.degrees(math.asin((fc - ft) / (fc + ft))),
                                            lo=0.0, hi=89.0)
        params["residual_cohesion"] = S.number(d, "residual_cohesion", p, params["cohesion"], lo=0.0,
                                               hi=params["cohesion"])
        params["cohesion_fades"] = S.boolean(d, "cohesion_fades", p, True)
    return Material(name, model, E, nu, rho, params, softening)


def _rate(d: dict, p: str) -> tuple[float, float]:
    """(D [1/s], q [-]) of the material's `rate` table, or (0.0, 0.0): no rate dependence."""
    if "rate" not in d:
        return 0.0, 0.0
    r = S.table(d["rate"], f"{p}.rate")
    kind = S.choice(r, "kind", f"{p}.rate", tuple(RATE_KINDS))
    fields = RATE_KINDS[kind]
    S.keys(r, ("kind", *(f[0] for f in fields)), f"{p}.rate")
    D, q = (S.number(r, key, f"{p}.rate", default, lo=lo, lo_open=True) for key, default, _, lo in fields)
    return D, q


def _composite(name: str, d: dict, materials: dict[str, Material], bodies: dict[str, Body]) -> Material:
    """Steel-concrete composite particles (paper eq. 11-12): area-weighted density, moduli and yield
    stresses over the cross-section (depth x width) of the body that holds the bars, of which
    `bar_area` is steel; for a one-row body that is the particle section A = D b of the paper."""
    p = f"materials.{name}"
    S.keys(d, COMPOSITE_KEYS, p)
    c_name, s_name = S.string(d, "concrete", p), S.string(d, "steel", p)
    for key, n, model in (("concrete", c_name, "concrete"), ("steel", s_name, "elastoplastic")):
        if n not in materials or materials[n].model != model:
            raise SceneError(f"{p}.{key}", n, f"must name a material with model = '{model}'")
    con, st = materials[c_name], materials[s_name]
    rate = {"kind": "cowper_symonds", "D": st.params["rate_D"], "q": st.params["rate_q"]}
    for key, value in (("hardening_modulus", st.params["hardening_modulus"]), ("rate", rate if rate["q"] else 0.0)):
        if value:
            raise SceneError(f"materials.{s_name}.{key}", value,
                             f"is not used by the composite material '{name}' (eq. 11-12 smear a perfectly "
                             "plastic steel); allowed: not given")
    users = [b for b in bodies.values() if b.material == name]
    if len({b.size[1] for b in users}) > 1:
        raise SceneError(f"{p}.bar_area", d.get("bar_area"), "the bodies of one composite material must be equally deep")
    ref = users[0] if users else next(iter(bodies.values()))
    area = ref.size[1] * ref.thickness                 # the bars are smeared over the body's depth
    a_s = S.number(d, "bar_area", p, lo=0.0, lo_open=True, hi=area)
    a_c = area - a_s

    def mix(vc: float, vs: float) -> float:
        return (vc * a_c + vs * a_s) / area
    fy = st.params["yield_stress"]
    params = {
        "tensile_yield": S.number(d, "tensile_yield", p, mix(con.params["tensile_strength"], fy), lo=0.0, lo_open=True),
        "compressive_yield": S.number(d, "compressive_yield", p, mix(con.params["compressive_strength"], fy),
                                      lo=0.0, lo_open=True),
        "shear_yield_stress": S.number(d, "shear_yield_stress", p, 0.0, lo=0.0),
        "bar_area": a_s, "section_area": area,
    }
    return Material(name, "composite",
                    S.number(d, "E", p, mix(con.E, st.E), lo=0.0, lo_open=True),
                    S.number(d, "nu", p, mix(con.nu, st.nu), lo=0.0, hi=0.499),
                    S.number(d, "density", p, mix(con.density, st.density), lo=0.0, lo_open=True), params)


def _body(name: str, d: dict, materials: dict[str, Material]) -> Body:
    p = f"bodies.{name}"
    S.keys(d, ("origin", "size", "spacing", "thickness", "material"), p)
    origin = S.vector(d, "origin", p, 2, (0.0, 0.0))
    size = S.vector(d, "size", p, 2)
    for k, v in zip("xy", size):
        if v <= 0:
            raise SceneError(f"{p}.size", list(size), "both lengths must be > 0")
    spacing = S.number(d, "spacing", p, lo=0.0, lo_open=True)
    for k, v in zip("xy", size):
        n = v / spacing
        if abs(n - round(n)) > 1e-6 * max(1.0, n) or round(n) < 1:
            raise SceneError(f"{p}.spacing", spacing,
                             f"must divide the body size {list(size)} into a whole number of particles "
                             f"({k}: {n:.6g} particles)")
    thickness = S.number(d, "thickness", p, lo=0.0, lo_open=True)
    material = S.string(d, "material", p)
    if material not in materials:
        raise SceneError(f"{p}.material", material, f"must name a material: {', '.join(materials)}")
    return Body(name, origin, size, spacing, thickness, material)


def _check_bodies(bodies: dict[str, Body]) -> None:
    """All bodies share one lattice (spacing, thickness, aligned origins) and do not overlap."""
    items = list(bodies.values())
    ref = items[0]
    for b in items[1:]:
        p = f"bodies.{b.name}"
        if not math.isclose(b.spacing, ref.spacing, rel_tol=1e-9):
            raise SceneError(f"{p}.spacing", b.spacing, f"must equal the spacing of body '{ref.name}' ({ref.spacing:g})")
        if not math.isclose(b.thickness, ref.thickness, rel_tol=1e-9):
            raise SceneError(f"{p}.thickness", b.thickness, f"must equal the thickness of body '{ref.name}'")
        for k in range(2):
            off = (b.origin[k] - ref.origin[k]) / ref.spacing
            if abs(off - round(off)) > 1e-6:
                raise SceneError(f"{p}.origin", list(b.origin), "must lie on the lattice of the first body "
                                 f"(offset a whole number of spacings from {list(ref.origin)})")
    for i, a in enumerate(items):
        for b in items[i + 1:]:
            ox = min(a.origin[0] + a.size[0], b.origin[0] + b.size[0]) - max(a.origin[0], b.origin[0])
            oy = min(a.origin[1] + a.size[1], b.origin[1] + b.size[1]) - max(a.origin[1], b.origin[1])
            if ox > 1e-9 * ref.spacing and oy > 1e-9 * ref.spacing:
                raise SceneError(f"bodies.{b.name}", list(b.origin) + list(b.size), f"overlaps body '{a.name}'")


def _bounding_box(bodies: dict[str, Body]) -> tuple[float, float, float, float]:
    xs = [b.origin[0] for b in bodies.values()] + [b.origin[0] + b.size[0] for b in bodies.values()]
    ys = [b.origin[1] for b in bodies.values()] + [b.origin[1] + b.size[1] for b in bodies.values()]
    return min(xs), min(ys), max(xs), max(ys)


def _inside(pt, box, tol) -> bool:
    return box[0] - tol <= pt[0] <= box[2] + tol and box[1] - tol <= pt[1] <= box[3] + tol


def _selection(d: Any, p: str, box, bodies: dict[str, Body]) -> Selection:
    S.table(d, p)
    S.keys(d, ("point", "box", "edge", "span", "body"), p)
    given = [k for k in ("point", "box", "edge") if k in d]
    if len(given) != 1:
        raise SceneError(p, d, "must give exactly one of point = [x, y], box = [x0, y0, x1, y1], edge = 'top'|...")
    body = S.string(d, "body", p, None)
    if body is not None and body not in bodies:
        raise SceneError(f"{p}.body", body, f"must name a body: {', '.join(bodies)}")
    tol = 1e-9 * max(box[2] - box[0], box[3] - box[1])
    kind = given[0]
    if kind == "point":
        pt = S.vector(d, "point", p, 2)
        if not _inside(pt, box, tol):
            raise SceneError(f"{p}.point", list(pt), f"must lie inside the bodies' bounding box {list(box)}")
        return Selection("point", point=pt, body=body)
    if kind == "box":
        bx = S.vector(d, "box", p, 4)
        if bx[2] < bx[0] or bx[3] < bx[1]:
            raise SceneError(f"{p}.box", list(bx), "must be [x0, y0, x1, y1] with x1 >= x0 and y1 >= y0")
        return Selection("box", box=bx, body=body)
    edge = S.choice(d, "edge", p, EDGES)
    span = S.vector(d, "span", p, 2, None)
    if span is not None and span[1] < span[0]:
        raise SceneError(f"{p}.span", list(span), "must be [from, to] with to >= from")
    return Selection("edge", edge=edge, span=span, body=body)


def _support(name: str, d: dict, box, bodies) -> Support:
    p = f"supports.{name}"
    S.keys(d, ("kind", "select", "fix", "velocity", "velocity_ramp"), p)
    kind = S.choice(d, "kind", p, tuple(SUPPORT_KINDS))
    dofs = SUPPORT_KINDS[kind]
    if kind == "roller":
        dofs = (S.choice(d, "fix", p, ("x", "y"), "y"),)
    elif "fix" in d:
        raise SceneError(f"{p}.fix", d["fix"], "is only for kind = 'roller'")
    if "select" not in d:
        raise SceneError(f"{p}.select", None, "is required")
    velocity = S.vector(d, "velocity", p, 2, (0.0, 0.0))
    for k, comp in enumerate("xy"):
        if velocity[k] != 0.0 and comp not in dofs:
            raise SceneError(f"{p}.velocity", list(velocity), f"moves the {comp} dof, which this support does not hold")
    ramp = S.number(d, "velocity_ramp", p, 0.0, lo=0.0)
    if ramp > 0.0 and velocity == (0.0, 0.0):
        raise SceneError(f"{p}.velocity_ramp", ramp, "needs a non-zero velocity; allowed without one: 0")
    return Support(name, kind, dofs, _selection(d["select"], f"{p}.select", box, bodies), velocity, ramp)


def _notch(name: str, d: dict, box) -> Notch:
    """A segment inside the bodies' bounding box, of non-zero length (that it cuts a spring is checked
    when the model is built)."""
    p = f"notches.{name}"
    S.keys(d, ("from", "to"), p)
    tol = 1e-9 * max(box[2] - box[0], box[3] - box[1])
    a, b = S.vector(d, "from", p, 2), S.vector(d, "to", p, 2)
    for key, pt in (("from", a), ("to", b)):
        if not _inside(pt, box, tol):
            raise SceneError(f"{p}.{key}", list(pt), f"must lie inside the bodies' bounding box {list(box)}")
    if math.hypot(b[0] - a[0], b[1] - a[1]) <= tol:
        raise SceneError(f"{p}.to", list(b), "must differ from 'from': a notch needs a non-zero length")
    return Notch(name, a, b)


def _weaken(name: str, d: dict, box) -> Weaken:
    p = f"weaken.{name}"
    S.keys(d, ("line", "factor"), p)
    axis, at = _line(d, p)
    k = 0 if axis == "x" else 1
    if not box[k] < at < box[k + 2]:
        raise SceneError(f"{p}.line.{axis}", at, f"must cut the bodies: strictly between {box[k]:g} and {box[k + 2]:g}")
    return Weaken(name, axis, at, S.number(d, "factor", p, lo=0.0, hi=1.0))


def _symmetry(name: str, d: dict, box) -> Symmetry:
    p = f"symmetry.{name}"
    S.keys(d, ("axis", "at"), p)
    axis = S.choice(d, "axis", p, ("x", "y"))
    at = S.number(d, "at", p)
    k = 0 if axis == "x" else 1
    tol = 1e-9 * max(box[2] - box[0], box[3] - box[1])
    if not (abs(at - box[k]) <= tol or abs(at - box[k + 2]) <= tol):
        raise SceneError(f"{p}.at", at, f"must lie on a face of the bodies: {box[k]:g} or {box[k + 2]:g}")
    return Symmetry(name, axis, at)


def _history(d: Any, p: str) -> History:
    S.table(d, p)
    kind = S.choice(d, "kind", p, ("triangle", "table", "constant", "step"))
    if kind == "triangle":
        S.keys(d, ("kind", "peak_time", "end_time"), p)
        tp = S.number(d, "peak_time", p, lo=0.0)
        te = S.number(d, "end_time", p, lo=0.0, lo_open=True)
        if te <= tp:
            raise SceneError(f"{p}.end_time", te, f"must be > peak_time ({tp:g})")
        return History((0.0, tp, te), (0.0 if tp > 0 else 1.0, 1.0, 0.0))
    if kind == "constant":
        S.keys(d, ("kind",), p)
        return History((0.0,), (1.0,))
    if kind == "step":
        S.keys(d, ("kind", "start_time"), p)
        t0 = S.number(d, "start_time", p, 0.0, lo=0.0)
        return History((t0, t0), (0.0, 1.0)) if t0 > 0 else History((0.0,), (1.0,))
    S.keys(d, ("kind", "points"), p)
    pts = d.get("points")
    if (not isinstance(pts, list) or len(pts) < 1
            or any(not isinstance(q, list) or len(q) != 2 or any(isinstance(x, bool) or not isinstance(x, (int, float))
                                                                 or not math.isfinite(x) for x in q) for q in pts)):
        raise SceneError(f"{p}.points", pts, "must be a list of [time, factor] pairs of finite numbers")
    ts = [float(q[0]) for q in pts]
    if ts[0] < 0 or any(b < a for a, b in zip(ts, ts[1:])):
        raise SceneError(f"{p}.points", pts, "times must be >= 0 and non-decreasing")
    return History(tuple(ts), tuple(float(q[1]) for q in pts))


def _unit(v: tuple[float, float], p: str) -> tuple[float, float]:
    n = math.hypot(*v)
    if n == 0:
        raise SceneError(p, list(v), "must be a non-zero vector")
    return (v[0] / n, v[1] / n)


def _load(name: str, d: dict, box, bodies) -> Load:
    p = f"loads.{name}"
    S.keys(d, ("select", "force", "direction", "history"), p)
    if "select" not in d:
        raise SceneError(f"{p}.select", None, "is required")
    if "history" not in d:
        raise SceneError(f"{p}.history", None, "is required (kind = 'triangle' | 'table' | 'constant' | 'step')")
    force = S.number(d, "force", p)
    direction = _unit(S.vector(d, "direction", p, 2, (0.0, -1.0)), f"{p}.direction")
    return Load(name, _selection(d["select"], f"{p}.select", box, bodies), force, direction,
                _history(d["history"], f"{p}.history"))


def _initial_velocity(name: str, d: dict, box, bodies) -> InitialVelocity:
    p = f"initial_velocity.{name}"
    S.keys(d, ("select", "value"), p)
    if "select" not in d:
        raise SceneError(f"{p}.select", None, "is required")
    return InitialVelocity(name, _selection(d["select"], f"{p}.select", box, bodies), S.vector(d, "value", p, 2))


def _probe(name: str, d: dict, box, supports: dict[str, Support]) -> Probe:
    p = f"probes.{name}"
    if not PROBE_NAME.fullmatch(name) or name in RESERVED_COLUMNS:
        raise SceneError(p, name, "a probe name must match [A-Za-z_][A-Za-z0-9_.-]* (a history column) and "
                         f"must not be {', '.join(repr(r) for r in RESERVED_COLUMNS)}")
    S.keys(d, ("kind", "at", "component", "line", "between", "support"), p)
    kind = S.choice(d, "kind", p, PROBE_KINDS)
    tol = 1e-9 * max(box[2] - box[0], box[3] - box[1])
    for key, kinds in (("between", ("opening",)), ("support", ("reaction",)), ("line", ("section_force",)),
                       ("at", tuple(k for k in PROBE_KINDS if k not in ("opening", "reaction", "section_force",
                                                                          "energy")))):
        if key in d and kind not in kinds:
            raise SceneError(f"{p}.{key}", d[key], f"is only for kind = {' | '.join(kinds)}")
    if kind == "opening":
        pts = d.get("between")
        if (not isinstance(pts, list) or len(pts) != 2 or any(
                not isinstance(q, list) or len(q) != 2
                or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) for x in q)
                for q in pts)):
            raise SceneError(f"{p}.between", pts, "is required: [[x1, y1], [x2, y2]] of finite numbers")
        between = tuple((float(q[0]), float(q[1])) for q in pts)
        for q in between:
            if not _inside(q, box, tol):
                raise SceneError(f"{p}.between", pts, f"both points must lie inside the bodies' bounding box {list(box)}")
        if math.dist(*between) <= tol:
            raise SceneError(f"{p}.between", pts, "the two points must differ")
        return Probe(name, kind, None, S.choice(d, "component", p, ("x", "y", "normal")), between=between)
    if kind == "reaction":
        sup = S.string(d, "support", p)
        if sup not in supports:
            raise SceneError(f"{p}.support", sup, f"must name a support: {', '.join(supports) or '(none defined)'}")
        comp = S.choice(d, "component", p, ("x", "y"))
        if comp not in supports[sup].dofs:
            raise SceneError(f"{p}.component", comp, f"support '{sup}' holds only {', '.join(supports[sup].dofs)}")
        return Probe(name, kind, None, comp, support=sup)
    if kind == "energy":
        return Probe(name, kind, None, S.choice(d, "component", p, ENERGY_TERMS))
    if kind == "section_force":
        ax, at = _line(d, p)
        k = 0 if ax == "x" else 1
        if not box[k] - tol <= at <= box[k + 2] + tol:
            raise SceneError(f"{p}.line.{ax}", at, f"must cut the bodies: between {box[k]:g} and {box[k + 2]:g}")
        comp = S.choice(d, "component", p, ("normal", "shear"), "normal")
        return Probe(name, kind, None, comp, (ax, at))
    at = S.vector(d, "at", p, 2)
    if not _inside(at, box, tol):
        raise SceneError(f"{p}.at", list(at), f"must lie inside the bodies' bounding box {list(box)}")
    comps = {"displacement": ("x", "y"), "velocity": ("x", "y"), "rotation": ("z",),
             "bond_stress": ("normal_x", "normal_y", "shear_x", "shear_y"),
             "bond_strain": ("normal_x", "normal_y", "shear_x", "shear_y"),
             "particle_stress": ("xx", "yy", "xy")}[kind]
    return Probe(name, kind, at, S.choice(d, "component", p, comps, comps[0] if len(comps) == 1 else S._MISSING))


def _line(d: dict, p: str) -> tuple[str, float]:
    """A straight line `line = {x = a}` or `{y = a}`: (axis, a)."""
    if "line" not in d:
        raise SceneError(f"{p}.line", None, "is required: {x = value} or {y = value}")
    line = S.table(d["line"], f"{p}.line")
    S.keys(line, ("x", "y"), f"{p}.line")
    if len(line) != 1:
        raise SceneError(f"{p}.line", line, "must give exactly one of x = value or y = value")
    axis = next(iter(line))
    return axis, S.number(line, axis, f"{p}.line")


def _solver(d: dict) -> Solver:
    p = "solver"
    S.keys(d, Solver.__dataclass_fields__, p)
    dt = S.number(d, "dt", p, None, lo=0.0, lo_open=True)
    return Solver(
        method=S.choice(d, "method", p, METHODS, "pm"),
        beta=S.number(d, "beta", p, 1.0, lo=BETA_RANGE[0], hi=BETA_RANGE[1]),
        weight=S.choice(d, "weight", p, WEIGHTS, "paper"),
        radius_factor=S.number(d, "radius_factor", p, 1.0, lo=1.0, hi=2.0),
        boundary=S.choice(d, "boundary", p, BOUNDARY, "ghost"),
        shear_factor=S.number(d, "shear_factor", p, 1.0, lo=0.0, hi=4.0),
        kinematics=S.choice(d, "kinematics", p, KINEMATICS, "small"),
        elastic=S.boolean(d, "elastic", p, False),
        safety=S.number(d, "safety", p, 0.8, lo=0.0, hi=1.0, lo_open=True),
        t_end=S.number(d, "t_end", p, lo=0.0, lo_open=True),
        dt=dt,
        fem_element=S.choice(d, "fem_element", p, ("quad2", "quad1", "hex2", "hex1"), "quad2"),
        fem_refine=S.number(d, "fem_refine", p, 1, lo=1, hi=16, integer=True),
        mass_scaling=S.number(d, "mass_scaling", p, 1.0, lo=1.0),
    )


def _output(d: dict) -> Output:
    p = "output"
    S.keys(d, Output.__dataclass_fields__, p)
    return Output(
        history_every=S.number(d, "history_every", p, 1, lo=1, integer=True),
        frames_every=S.number(d, "frames_every", p, 0, lo=0, integer=True),
        checkpoint_every=S.number(d, "checkpoint_every", p, 0, lo=0, integer=True),
        progress_every=S.number(d, "progress_every", p, 5.0, lo=0.0),
    )
