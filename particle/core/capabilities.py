"""Capability tables: what each solver implements, keyed by what a scene (and the command line) can ask.

`asked(scene, threads, resume)` lists what a run asks for, as (key, field, value): a material model
(`materials.model=concrete`), a material parameter given explicitly (`materials.concrete.cohesion`),
a support kind or motion, loads, symmetry axes, notches, weaken lines, initial
velocities, a probe kind (and a probe of a rigid body), a rigid body's shape and motion and its options away
from their defaults, every solver and output field set away from its default, `--threads` other
than 1 and `--resume`. `KEYS` is the whole vocabulary, derived from the scene schema (`particle/core/scene/`).

A solver's `Capabilities` gives every key a status: `honoured`; `refused` (checked before any
computation: `SceneError(field, value, "is not implemented by <solver> ...")`); `conditional` (honoured
or refused by the solver's own `conditions` check, which names the field); or `not applicable` (a
discretisation parameter of another solver, e.g. the lattice's beta for the FEM: accepted so that one
scene serves every solver, and without effect; the capability test asserts that it changes nothing).
A key a table does not declare is refused.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, Callable, Mapping

from .scene import (MATERIAL_MODELS, MATERIAL_TABLES, PROBE_KINDS, RIGID_MOTIONS, RIGID_SHAPES, SOFTENING, SUPPORT_KINDS,
                    Output, Scene, Solver)
from .scene.schema import SceneError

HONOURED, REFUSED, CONDITIONAL, NOT_APPLICABLE = "honoured", "refused", "conditional", "not applicable"
STATUSES = (HONOURED, REFUSED, CONDITIONAL, NOT_APPLICABLE)
MODELS = (*MATERIAL_MODELS, "composite")
SOLVER_FIELDS = tuple(f.name for f in fields(Solver) if f.name != "method")
OUTPUT_FIELDS = tuple(f.name for f in fields(Output))
RIGID_OPTIONS = {"velocity_ramp": 0.0, "inertia": 0.0, "gravity": (0.0, 0.0), "friction": 0.0, "penalty": 1.0}  # defaults

KEYS: tuple[str, ...] = (
    *(f"materials.model={m}" for m in MODELS),
    *(f"materials.{m}.{p}" for m, ps in MATERIAL_MODELS.items() for p in ps),
    *(f"materials.concrete.softening={k}" for k in SOFTENING),
    *(f"materials.{m}.{p}" for m, ps in MATERIAL_TABLES.items() for p in ps),
    *(f"supports.kind={k}" for k in SUPPORT_KINDS), "supports.velocity", "supports.velocity_ramp",
    "loads", "initial_velocity",
    "symmetry.axis=x", "symmetry.axis=y", "notches", "weaken",
    *(f"probes.kind={k}" for k in PROBE_KINDS), "probes.body",
    *(f"rigid.shape={k}" for k in RIGID_SHAPES), *(f"rigid.motion={k}" for k in RIGID_MOTIONS),
    *(f"rigid.{k}" for k in RIGID_OPTIONS),
    *(f"solver.{f}" for f in SOLVER_FIELDS), *(f"output.{f}" for f in OUTPUT_FIELDS),
    "--threads", "--resume",
)


def asked(scene: Scene, threads: int = 1, resume: bool = False) -> list[tuple[str, str, Any]]:
    """What the run asks of its solver: (capability key, scene field, value), in scene order."""
    out: list[tuple[str, str, Any]] = []
    raw = scene.raw.get("materials", {})
    for name in dict.fromkeys(b.material for b in scene.bodies.values()):
        m, p = scene.materials[name], f"materials.{name}"
        out.append((f"materials.model={m.model}", f"{p}.model", m.model))
        for key in MATERIAL_MODELS.get(m.model, {}):
            if key in raw.get(name, {}):
                out.append((f"materials.{m.model}.{key}", f"{p}.{key}", raw[name][key]))
        for key in MATERIAL_TABLES.get(m.model, ()):
            if key in raw.get(name, {}):
                out.append((f"materials.{m.model}.{key}", f"{p}.{key}", raw[name][key]))
        if m.model == "concrete" and "softening" in raw.get(name, {}):
            out.append((f"materials.concrete.softening={m.softening}", f"{p}.softening", m.softening))
    for name, s in scene.supports.items():
        out.append((f"supports.kind={s.kind}", f"supports.{name}.kind", s.kind))
        if any(s.velocity):
            out.append(("supports.velocity", f"supports.{name}.velocity", list(s.velocity)))
        if s.velocity_ramp:
            out.append(("supports.velocity_ramp", f"supports.{name}.velocity_ramp", s.velocity_ramp))
    out += [("loads", f"loads.{n}", "") for n in scene.loads]
    out += [("initial_velocity", f"initial_velocity.{n}", "") for n in scene.initial_velocity]
    out += [(f"symmetry.axis={s.axis}", f"symmetry.{n}.axis", s.axis) for n, s in scene.symmetry.items()]
    out += [("notches", f"notches.{n}", "") for n in scene.notches]
    out += [("weaken", f"weaken.{n}", w.factor) for n, w in scene.weaken.items()]
    out += [(f"probes.kind={p.kind}", f"probes.{n}.kind", p.kind) for n, p in scene.probes.items()]
    out += [("probes.body", f"probes.{n}.body", p.body) for n, p in scene.probes.items() if p.body is not None]
    for name, r in scene.rigid.items():             # its options first, then the body (its shape and motion)
        out += [(f"rigid.{k}", f"rigid.{name}.{k}", getattr(r, k)) for k, v in RIGID_OPTIONS.items()
                if getattr(r, k) != v]
        out += [(f"rigid.shape={r.shape}", f"rigid.{name}", r.shape), (f"rigid.motion={r.motion}", f"rigid.{name}", r.motion)]
    default_solver, default_output = Solver(), Output()
    for f in SOLVER_FIELDS:
        v = getattr(scene.solver, f)
        if v != getattr(default_solver, f):
            out.append((f"solver.{f}", f"solver.{f}", v))
    for f in OUTPUT_FIELDS:
        v = getattr(scene.output, f)
        if v != getattr(default_output, f):
            out.append((f"output.{f}", f"output.{f}", v))
    if threads != 1:
        out.append(("--threads", "--threads", threads))
    if resume:
        out.append(("--resume", "--resume", True))
    return out


@dataclass(frozen=True)
class Capabilities:
    """A solver's table: key -> (status, note); `conditions(scene, threads, resume)` checks the
    `conditional` rows (raising a SceneError that names the field)."""
    solver: str
    label: str
    table: Mapping[str, tuple[str, str]]
    conditions: Callable[[Scene, int, bool], None] | None = None

    def __post_init__(self):
        bad = {k: s for k, (s, _) in self.table.items() if s not in STATUSES or k not in KEYS}
        if bad:
            raise ValueError(f"capability table of {self.solver}: unknown keys or statuses {bad}")

    @property
    def refusal(self) -> str:
        return f"is not implemented by {self.label} (solver {self.solver})"

    def status(self, key: str) -> str:
        return self.table.get(key, (REFUSED, ""))[0]

    def check(self, scene: Scene, threads: int = 1, resume: bool = False) -> None:
        """Refuse, by field and solver, the first thing the run asks that this solver does not implement."""
        for key, field, value in asked(scene, threads, resume):
            status, note = self.table.get(key, (REFUSED, "not declared in its capability table"))
            if status == REFUSED:
                allowed = {"--threads": "allowed: 1", "--resume": "start the run again without --resume"}.get(
                    key, "allowed: leave it out")
                section, _, name = key.partition(".")
                if section in ("solver", "output"):
                    allowed = f"allowed: {getattr(Solver() if section == 'solver' else Output(), name)!r} (the default)"
                raise SceneError(field, value, f"{self.refusal}{': ' + note if note else ''}; {allowed}")
        if self.conditions is not None:
            self.conditions(scene, threads, resume)

    def markdown(self) -> str:
        """The table as Markdown (key, status, note), in the order of KEYS."""
        rows = [f"| `{k}` | {self.status(k)} | {self.table.get(k, ('', 'not declared'))[1]} |" for k in KEYS]
        return "\n".join([f"| {self.solver}: scene field | status | note |", "|---|---|---|", *rows])
