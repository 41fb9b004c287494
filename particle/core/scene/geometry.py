"""Validation of the geometric tables: selections (point, box, edge span), supports, notches, weaken lines,
symmetry planes, each checked against the bodies' bounding box."""
from __future__ import annotations

import math
from typing import Any

from . import schema as S
from .schema import SceneError
from .types import EDGES, SUPPORT_KINDS, Body, Notch, Selection, Support, Symmetry, Weaken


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
