"""Validation of the `probes` table: each probe kind with its own fields and components."""
from __future__ import annotations

import math

from . import schema as S
from .geometry import _inside, _line
from .schema import SceneError
from .types import ENERGY_TERMS, PROBE_KINDS, PROBE_NAME, RESERVED_COLUMNS, Probe, Rigid, Support

BODY_KINDS = {"contact": ("x", "y"), "displacement": ("x", "y"), "velocity": ("x", "y"), "rotation": ("z",)}


def _probe(name: str, d: dict, box, supports: dict[str, Support], rigid: dict[str, Rigid] | None = None) -> Probe:
    p = f"probes.{name}"
    if not PROBE_NAME.fullmatch(name) or name in RESERVED_COLUMNS:
        raise SceneError(p, name, "a probe name must match [A-Za-z_][A-Za-z0-9_.-]* (a history column) and "
                         f"must not be {', '.join(repr(r) for r in RESERVED_COLUMNS)}")
    S.keys(d, ("kind", "at", "component", "line", "between", "support", "body"), p)
    kind = S.choice(d, "kind", p, PROBE_KINDS)
    if kind == "contact" or "body" in d:
        return _body_probe(name, d, p, kind, rigid or {})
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
                or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not S.finite(x) for x in q)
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


def _body_probe(name: str, d: dict, p: str, kind: str, rigid: dict[str, Rigid]) -> Probe:
    """A rigid body's read-out: its contact force (on the particles) [N], displacement, velocity or rotation."""
    if kind not in BODY_KINDS:
        raise SceneError(f"{p}.body", d["body"], f"is only for kind = {' | '.join(BODY_KINDS)}")
    S.keys(d, ("kind", "component", "body"), p)
    body = S.string(d, "body", p)
    if body not in rigid:
        raise SceneError(f"{p}.body", body, f"must name a rigid body: {', '.join(rigid) or '(none defined)'}")
    comps = BODY_KINDS[kind]
    return Probe(name, kind, None, S.choice(d, "component", p, comps, comps[0] if len(comps) == 1 else S._MISSING),
                 body=body)
