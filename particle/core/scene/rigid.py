"""Validation of the `rigid` table: rigid bodies in one-sided contact with the particles (or the mesh).

[rigid.NAME] shape = "circle" (radius) | "plate" (width, outward normal of its contact face); position
[m] (the circle's centre, the middle of the plate's contact face); motion = "fixed" | "prescribed"
(velocity v [m/s] times the smooth ramp r(t) of duration velocity_ramp, particle/core/ramp.py) |
"free" (mass [kg], inertia [kg m2] if it may rotate, initial velocity [m/s], gravity [m/s2]);
friction = Coulomb coefficient (0: frictionless); penalty = factor on the contact stiffness (1: the
solver's stated stiffness). The body spans the full thickness of the bodies.
"""
from __future__ import annotations

from . import schema as S
from .schema import SceneError
from .types import RIGID_MOTIONS, RIGID_SHAPES, Rigid

KEYS = ("shape", "radius", "width", "normal", "position", "motion", "velocity", "velocity_ramp", "mass",
        "inertia", "gravity", "friction", "penalty")
ONLY = {"radius": ("shape", ("circle",)), "width": ("shape", ("plate",)), "normal": ("shape", ("plate",)),
        "velocity_ramp": ("motion", ("prescribed",)), "mass": ("motion", ("free",)),
        "inertia": ("motion", ("free",)), "gravity": ("motion", ("free",)),
        "velocity": ("motion", ("prescribed", "free"))}


def _rigid(name: str, d: dict) -> Rigid:
    p = f"rigid.{name}"
    S.keys(d, KEYS, p)
    shape = S.choice(d, "shape", p, RIGID_SHAPES)
    motion = S.choice(d, "motion", p, RIGID_MOTIONS, "fixed")
    chosen = {"shape": shape, "motion": motion}
    for key, (by, values) in ONLY.items():
        if key in d and chosen[by] not in values:
            raise SceneError(f"{p}.{key}", d[key], f"is only for {by} = {' | '.join(values)}")
    size = S.number(d, "radius" if shape == "circle" else "width", p, lo=0.0, lo_open=True)
    normal = (0.0, 1.0)
    if shape == "plate":
        nx, ny = S.vector(d, "normal", p, 2, (0.0, -1.0))
        length = (nx * nx + ny * ny) ** 0.5
        if length == 0.0:
            raise SceneError(f"{p}.normal", [nx, ny], "must be a non-zero vector (the outward normal of the "
                             "plate's contact face)")
        normal = (nx / length, ny / length)
    free = motion == "free"
    return Rigid(name, shape, size, S.vector(d, "position", p, 2), motion, normal=normal,
                 velocity=S.vector(d, "velocity", p, 2, (0.0, 0.0)),
                 velocity_ramp=S.number(d, "velocity_ramp", p, 0.0, lo=0.0),
                 mass=S.number(d, "mass", p, lo=0.0, lo_open=True) if free else 0.0,
                 inertia=S.number(d, "inertia", p, 0.0, lo=0.0, lo_open="inertia" in d),
                 gravity=S.vector(d, "gravity", p, 2, (0.0, 0.0)),
                 friction=S.number(d, "friction", p, 0.0, lo=0.0),
                 penalty=S.number(d, "penalty", p, 1.0, lo=0.0, lo_open=True))
