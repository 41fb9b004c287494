"""Every scene field x every solver, generated from the schema: `particle.core.capabilities.KEYS` (derived
from `particle/core/scene/`: material models and their parameters, support kinds, probe kinds, every
solver and output field, ...) times `particle.core.solvers.REGISTRY`. Each pair is run on a tiny scene
(8 x 4 particles, a few tens of steps) as a base and a variant that asks for the field, and must be,
as the solver's capability table declares:

- honoured: the variant runs and its result differs from the base (a probe kind: its column is
  finite and not zero; an output field: its files or progress lines appear; --threads: equal to
  round-off; --resume: a resumed run equals the uninterrupted one);
- refused: refused before any computation (the registry's check), naming the field and the solver;
- conditional: one or the other;
- not applicable: the run is identical to the base (another solver's discretisation parameter).
"""
from __future__ import annotations

import copy
import io
import json
from contextlib import redirect_stderr

import numpy as np
import pytest

from particle.core import solvers
from particle.core.capabilities import CONDITIONAL, HONOURED, KEYS, NOT_APPLICABLE, REFUSED, asked
from particle.core.run import simulate
from particle.core.scene import SOFTENING, SceneError, parse_scene

T_END = 2e-5
STEEL = {"model": "elastoplastic", "E": 2e11, "nu": 0.3, "density": 7850.0, "yield_stress": 2e7}
CONCRETE = {"model": "concrete", "E": 3e10, "nu": 0.2, "density": 2400.0, "compressive_strength": 3e7,
            "tensile_strength": 1e5, "softening_modulus": 2e9}


def base_scene(method: str) -> dict:
    return {"title": "capability", "materials": {"m": dict(STEEL)},
            "bodies": {"b": {"origin": [0.0, 0.0], "size": [0.08, 0.04], "spacing": 0.01, "thickness": 0.1,
                             "material": "m"}},
            "supports": {"s": {"kind": "pinned", "select": {"edge": "left"}}},
            "loads": {"p": {"force": 2e5, "direction": [0.0, -1.0], "select": {"edge": "right"},
                            "history": {"kind": "constant"}}},
            "probes": {"u": {"kind": "displacement", "at": [0.08, 0.04], "component": "y"},
                       "ke": {"kind": "energy", "component": "kinetic"}},
            "solver": {"method": method, "t_end": T_END}, "output": {"history_every": 1}}


def setter(path: str, value):
    """A mutation that sets raw[path] (dotted) = value; value None deletes the key."""
    def apply(raw: dict) -> None:
        *head, last = path.split(".")
        d = raw
        for k in head:
            d = d.setdefault(k, {})
        if value is None:
            d.pop(last, None)
        else:
            d[last] = copy.deepcopy(value)
    return apply


def chain(*fs):
    def apply(raw: dict) -> None:
        for f in fs:
            f(raw)
    return apply


def concrete(**changes):
    m = {**CONCRETE, **changes}
    return chain(setter("materials.m", {k: v for k, v in m.items() if v is not None}),
                 setter("loads.p.force", 2e4))


BY_ENERGY = chain(concrete(softening_modulus=None, fracture_energy=10.0))
PROBES = {"displacement": {"at": [0.04, 0.02], "component": "y"}, "velocity": {"at": [0.04, 0.02], "component": "y"},
          "rotation": {"at": [0.08, 0.04]}, "bond_stress": {"at": [0.04, 0.0], "component": "normal_x"},
          "bond_strain": {"at": [0.04, 0.0], "component": "normal_x"},
          "particle_stress": {"at": [0.04, 0.02], "component": "xx"},
          "section_force": {"line": {"x": 0.04}, "component": "shear"}, "energy": {"component": "strain"},
          "opening": {"between": [[0.0, 0.04], [0.08, 0.04]], "component": "y"},
          "reaction": {"support": "s", "component": "y"}}
BETA4 = setter("solver.beta", 4.0)
MOVING = setter("supports.s.velocity", [0.0, -0.1])
RIGID = {"shape": "circle", "radius": 0.01, "position": [0.045, 0.05], "motion": "free", "mass": 1.0,
         "velocity": [0.0, -1.0]}                           # touching the top at the middle, falling
WITH_RIGID = setter("rigid.r", RIGID)
FRICTION = chain(WITH_RIGID, setter("rigid.r.friction", 0.5))
PRESCRIBED = setter("rigid.r", {"shape": "plate", "width": 0.02, "position": [0.04, 0.04], "motion": "prescribed",
                                "velocity": [0.0, -1.0]})
PUSH = chain(setter("loads.p.direction", [-1.0, 0.0]), setter("loads.p.force", 4e4))   # compression, no crack

# key -> (base, variant), each a mutation of base_scene (None: base_scene itself); the variant asks for the
# key, the base does not (or asks for it differently)
VARIATIONS = {
    "materials.model=elastic": (None, setter("materials.m", {"model": "elastic", "E": 2e11, "nu": 0.3,
                                                             "density": 7850.0})),
    "materials.model=elastoplastic": (setter("materials.m", {"model": "elastic", "E": 2e11, "nu": 0.3,
                                                             "density": 7850.0}), None),
    "materials.model=concrete": (None, concrete()),
    "materials.model=composite": (None, chain(
        setter("materials", {"c": CONCRETE, "st": STEEL,
                             "m": {"model": "composite", "concrete": "c", "steel": "st", "bar_area": 1e-4}}),
        setter("loads.p.force", 2e4))),
    "materials.elastoplastic.yield_stress": (None, setter("materials.m.yield_stress", 4e7)),
    "materials.elastoplastic.shear_yield_stress": (None, setter("materials.m.shear_yield_stress", 1e6)),
    "materials.elastoplastic.hardening_modulus": (None, setter("materials.m.hardening_modulus", 2e10)),
    "materials.elastoplastic.rate": (None, setter("materials.m.rate", {"kind": "cowper_symonds", "D": 40.4, "q": 5.0})),
    "materials.concrete.compressive_strength": (chain(concrete(tensile_strength=5e6), PUSH),
                                                chain(concrete(tensile_strength=5e6, compressive_strength=6e6), PUSH)),
    "materials.concrete.tensile_strength": (concrete(), concrete(tensile_strength=3e5)),
    "materials.concrete.softening_modulus": (BY_ENERGY, concrete()),
    "materials.concrete.fracture_energy": (concrete(), BY_ENERGY),
    "materials.concrete.cohesion": (concrete(), concrete(cohesion=1e4)),
    "materials.concrete.friction_angle": (concrete(), concrete(friction_angle=5.0)),
    "materials.concrete.residual_cohesion": (concrete(), concrete(residual_cohesion=1e4)),
    "materials.concrete.cohesion_fades": (concrete(), concrete(cohesion_fades=False)),
    "materials.concrete.crack_band_length": (concrete(), concrete(crack_band_length=0.05)),
    **{f"materials.concrete.softening={k}": (chain(BY_ENERGY, setter("materials.m.softening",         # against
                                                                     "exponential" if k == "linear" else "linear")),
                                             chain(BY_ENERGY, setter("materials.m.softening", k))) for k in SOFTENING},
    "supports.kind=fixed": (setter("supports.s", {"kind": "roller", "fix": "y", "select": {"edge": "left"}}),
                            setter("supports.s.kind", "fixed")),
    "supports.kind=pinned": (setter("supports.s", {"kind": "roller", "fix": "y", "select": {"edge": "left"}}), None),
    "supports.kind=roller": (None, setter("supports.s", {"kind": "roller", "fix": "y", "select": {"edge": "left"}})),
    "supports.velocity": (None, MOVING),
    "supports.velocity_ramp": (MOVING, chain(MOVING, setter("supports.s.velocity_ramp", 1e-5))),
    "loads": (chain(setter("loads", None), setter("initial_velocity.v", {"select": {"edge": "right"},
                                                                          "value": [0.0, -0.1]})),
              setter("initial_velocity.v", {"select": {"edge": "right"}, "value": [0.0, -0.1]})),
    "initial_velocity": (None, setter("initial_velocity.v", {"select": {"box": [0.0, 0.0, 0.08, 0.04]},
                                                             "value": [0.0, -0.1]})),
    "symmetry.axis=x": (None, setter("symmetry.r", {"axis": "x", "at": 0.08})),
    "symmetry.axis=y": (None, setter("symmetry.b", {"axis": "y", "at": 0.0})),
    "notches": (None, setter("notches.n", {"from": [0.04, 0.0], "to": [0.04, 0.02]})),
    "weaken": (None, setter("weaken.w", {"line": {"x": 0.045}, "factor": 0.1})),
    **{f"probes.kind={k}": (None, setter("probes.extra", {"kind": k, **spec})) for k, spec in PROBES.items()},
    "probes.kind=contact": (None, chain(WITH_RIGID, setter("probes.extra", {"kind": "contact", "body": "r",
                                                                             "component": "y"}))),
    "probes.body": (WITH_RIGID, chain(WITH_RIGID, setter("probes.extra", {"kind": "velocity", "body": "r",
                                                                         "component": "y"}))),
    "rigid.shape=circle": (None, WITH_RIGID),
    "rigid.shape=plate": (WITH_RIGID, setter("rigid.r", {**{k: v for k, v in RIGID.items() if k != "radius"},
                                                         "shape": "plate", "width": 0.02, "position": [0.04, 0.04]})),
    "rigid.motion=free": (None, WITH_RIGID),
    "rigid.motion=fixed": (None, setter("rigid.r", {"shape": "circle", "radius": 0.01, "position": [0.075, -0.01]})),
    "rigid.motion=prescribed": (None, PRESCRIBED),
    "rigid.velocity_ramp": (PRESCRIBED, chain(PRESCRIBED, setter("rigid.r.velocity_ramp", 1e-5))),
    "rigid.inertia": (FRICTION, chain(FRICTION, setter("rigid.r.inertia", 1e-6))),
    "rigid.gravity": (WITH_RIGID, chain(WITH_RIGID, setter("rigid.r.gravity", [0.0, -9.81]))),
    "rigid.friction": (WITH_RIGID, FRICTION),
    "rigid.penalty": (WITH_RIGID, chain(WITH_RIGID, setter("rigid.r.penalty", 2.0))),
    "solver.beta": (None, BETA4),
    "solver.weight": (BETA4, chain(BETA4, setter("solver.weight", "linear"))),
    "solver.radius_factor": (BETA4, chain(BETA4, setter("solver.radius_factor", 1.5))),
    "solver.boundary": (None, setter("solver.boundary", "none")),
    "solver.shear_factor": (None, setter("solver.shear_factor", 2.0)),
    "solver.kinematics": (None, setter("solver.kinematics", "corotational")),
    "solver.elastic": (None, setter("solver.elastic", True)),
    "solver.safety": (None, setter("solver.safety", 0.5)),
    "solver.t_end": (None, setter("solver.t_end", 1.5 * T_END)),
    "solver.dt": (None, setter("solver.dt", 1e-7)),
    "solver.fem_element": (None, setter("solver.fem_element", "quad1")),
    "solver.fem_refine": (None, setter("solver.fem_refine", 2)),
    "solver.mass_scaling": (None, setter("solver.mass_scaling", 2.0)),
    "output.history_every": (None, setter("output.history_every", 3)),
    "output.frames_every": (None, setter("output.frames_every", 5)),
    "output.checkpoint_every": (None, setter("output.checkpoint_every", 5)),
    "output.progress_every": (None, setter("output.progress_every", 1e-9)),
    "output.history_dt": (None, setter("output.history_dt", T_END / 7)),
    "output.frames_dt": (None, setter("output.frames_dt", T_END / 4)),
    "--threads": (None, None),
    "--resume": (None, setter("output.checkpoint_every", 5)),
}
OPTIONS = {"--threads": {"threads": 2}, "--resume": {"resume": True}}
CASES = [(m, k) for m in solvers.REGISTRY for k in KEYS]


def scene_of(method: str, mutate) -> dict:
    raw = base_scene(method)
    if mutate is not None:
        mutate(raw)
    return raw


def run(raw: dict, out, **options):
    err = io.StringIO()
    with redirect_stderr(err):
        res = simulate(parse_scene(raw), out, progress=bool(options.pop("progress", False)), **options)
    return res, err.getvalue()


_BASES: dict[str, object] = {}


def base_run(raw: dict):
    """The base runs, each made once (many keys share one)."""
    key = json.dumps(raw, sort_keys=True)
    if key not in _BASES:
        _BASES[key] = run(raw, None)[0]
    return _BASES[key]


def same(a, b) -> bool:
    return (len(a.t) == len(b.t) and np.array_equal(a.t, b.t) and a.columns.keys() == b.columns.keys()
            and all(np.array_equal(a.columns[k], b.columns[k]) for k in a.columns))


def test_the_command_line_prints_a_solver_table(capsys):
    from particle.core.cli import main
    assert main(["capabilities", "--solver", "fem"]) == 0
    out = capsys.readouterr().out
    assert "| `solver.kinematics` | refused | small strain only |" in out and out.count("\n| `") == len(KEYS)


def test_every_schema_key_has_a_variation():
    """A field added to the schema without a case here fails: the table below is generated from KEYS."""
    assert set(VARIATIONS) == set(KEYS)


@pytest.mark.slow
@pytest.mark.parametrize("method, key", CASES, ids=[f"{m}-{k}" for m, k in CASES])
def test_every_field_on_every_solver_is_honoured_or_refused(method, key, tmp_path):
    caps = solvers.get(method).capabilities
    status = caps.status(key)
    make_base, make_variant = VARIATIONS[key]
    options = OPTIONS.get(key, {})
    raw_base = scene_of(method, make_base)
    raw_var = scene_of(method, make_variant)
    variant = parse_scene(raw_var)
    fields = {f for k, f, _ in asked(variant, options.get("threads", 1), options.get("resume", False)) if k == key}
    assert fields, f"the variant does not ask for {key}"
    try:
        solvers.check(variant, options.get("threads", 1), options.get("resume", False))
    except SceneError as exc:
        assert status in (REFUSED, CONDITIONAL), f"{key} is declared {status} but refused: {exc}"
        assert exc.field in fields and f"solver {method}" in str(exc)
        return
    assert status != REFUSED, f"{key} is declared refused on {method} but the check let it through"
    base = base_run(raw_base)
    if key == "--resume":
        full, _ = run(raw_var, tmp_path / "full")
        first, _ = run(raw_var, tmp_path / "cut")
        again, _ = run(raw_var, tmp_path / "cut", resume=True)
        assert again.summary["status"] == "complete" and same(again, full)
        return
    var, err = run(raw_var, tmp_path / "var", progress=key == "output.progress_every",
                   **{k: v for k, v in options.items() if k != "resume"})
    assert var.summary["status"] in ("complete", "aborted")
    if status == NOT_APPLICABLE:
        assert same(base, var), f"{key} is declared not applicable on {method} but changes the run"
        return
    if key == "--threads":
        assert all(np.allclose(var.columns[k], base.columns[k], rtol=1e-10, atol=1e-14) for k in base.columns)
    elif key.startswith("probes.kind="):
        col = var.columns["extra"]
        assert np.all(np.isfinite(col)) and np.any(col != 0.0)
    elif key == "output.frames_every":
        assert (tmp_path / "var" / "frames.pvd").is_file()
    elif key == "output.frames_dt":                     # t = 0, T/4, T/2, 3T/4 (first steps at or after) and the last
        assert len(list((tmp_path / "var" / "frames").glob("*.vtu"))) == 5
    elif key == "output.checkpoint_every":
        assert (tmp_path / "var" / "checkpoint.npz").is_file()
    elif key == "output.progress_every":
        assert f"[{method}] step " in err
    elif key == "output.history_dt":                    # t = 0, T/7, ..., 6T/7 (first steps at or after) and the last
        assert len(var.t) == 8 and np.all(np.diff(var.t) > 0)
        assert np.all((var.t[1:-1] >= np.arange(1, 7) * T_END / 7 * (1 - 1e-9))
                      & (var.t[1:-1] < np.arange(1, 7) * T_END / 7 + var.summary["dt"]))
    else:
        assert not same(base, var), f"{key} is declared {HONOURED} on {method} but does not change the run"
