"""Validation of the `loads` and `initial_velocity` tables: forces along a unit direction times a
piecewise-linear history."""
from __future__ import annotations

import math
from typing import Any

from . import schema as S
from .geometry import _selection
from .schema import SceneError
from .types import History, InitialVelocity, Load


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
                                                                 or not S.finite(x) for x in q) for q in pts)):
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
