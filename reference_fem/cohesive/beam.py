"""The scene read as a notched beam in bending: box, crack line, point supports, load point, CMOD points,
bulk and cohesive material (SI). Every field the cohesive reference does not honour is refused by name.

Honoured: one body (box, thickness, material); one vertical notch (its line x = x_n is the crack line:
the notch faces are free, the rest of the line is the cohesive ligament); supports 'pinned' (x, y) and
'roller' (its fixed component), each at one point; the one support with a velocity is the load point (a
force along the velocity's direction, magnitude from the Newton solution, no displacement held); the
probe `cmod` (kind opening, component x); E, nu, tensile_strength, fracture_energy, softening.
Not applicable (a quasi-static model with no time, mass or particles): density, velocity magnitudes and
ramps, the solver and output tables, the other probes.
"""
from __future__ import annotations

from dataclasses import dataclass

from particle.core.scene import Scene, SceneError, Selection

from .laws import LAWS


@dataclass(frozen=True)
class Point:
    """A support or the load point: position [m] and held (or loaded) component(s) 0 = x, 1 = y."""
    name: str
    at: tuple[float, float]
    dofs: tuple[int, ...]


@dataclass(frozen=True)
class Beam:
    origin: tuple[float, float]
    size: tuple[float, float]
    thickness: float
    x_n: float                               # the crack line x = x_n
    notches: tuple[tuple[float, float], ...]  # (y_lo, y_hi) of each free stretch of the line
    supports: tuple[Point, ...]
    load: Point
    load_sign: float                         # +1 / -1: the load pushes along +/- its component
    cmod: tuple[tuple[float, float], tuple[float, float]]
    E: float
    nu: float
    f_t: float
    G_F: float
    law: str

    @property
    def ligament(self) -> float:
        """Length of the cohesive part of the crack line [m]."""
        return self.size[1] - sum(hi - lo for lo, hi in self.notches)


def _point(sel: Selection, field: str, scene: Scene) -> tuple[float, float]:
    body = next(iter(scene.bodies.values()))
    (x0, y0), (lx, ly) = body.origin, body.size
    if sel.kind == "point":
        return sel.point
    if sel.kind == "edge" and sel.span is not None and sel.span[0] == sel.span[1]:
        s = sel.span[0]
        return {"bottom": (s, y0), "top": (s, y0 + ly), "left": (x0, s), "right": (x0 + lx, s)}[sel.edge]
    raise SceneError(f"{field}.select", sel.kind, "the cohesive reference holds a support at one node: give "
                     "a point or an edge with a zero-length span (span = [s, s])")


def read_beam(scene: Scene, law: str | None = None, probe: str = "cmod") -> Beam:
    """The beam of the scene; `law` overrides the material's softening (one of LAWS)."""
    if len(scene.bodies) != 1:
        raise SceneError("bodies", sorted(scene.bodies), "the cohesive reference takes exactly one body")
    for table in ("symmetry", "loads", "weaken", "initial_velocity"):
        if getattr(scene, table):
            raise SceneError(table, sorted(getattr(scene, table)), "is not implemented by the cohesive reference "
                             "(quasi-static, loaded through the moving support only)")
    body = next(iter(scene.bodies.values()))
    mat = scene.materials[body.material]
    where = f"materials.{mat.name}"
    if mat.model != "concrete":
        raise SceneError(f"{where}.model", mat.model, "the cohesive reference needs model = 'concrete'")
    if mat.params.get("fracture_energy", 0.0) <= 0.0:
        raise SceneError(f"{where}.softening_modulus", mat.params.get("softening_modulus"),
                         "the cohesive reference needs fracture_energy [J/m2] (a softening modulus has no "
                         "crack opening)")
    name = law or mat.softening
    if name not in LAWS:
        raise SceneError("--law" if law else f"{where}.softening", name, f"must be one of {', '.join(LAWS)}")
    if len(scene.notches) != 1:
        raise SceneError("notches", sorted(scene.notches), "the cohesive reference takes exactly one notch "
                         "(its line is the crack line)")
    nname, notch = next(iter(scene.notches.items()))
    if notch.start[0] != notch.end[0]:
        raise SceneError(f"notches.{nname}", {"from": list(notch.start), "to": list(notch.end)},
                         "the cohesive reference takes a vertical notch (from and to at the same x)")
    x_n = notch.start[0]
    (x0, y0), (lx, ly) = body.origin, body.size
    if not x0 < x_n < x0 + lx:
        raise SceneError(f"notches.{nname}.from", list(notch.start), "must lie inside the body")
    y_lo, y_hi = sorted((max(y0, min(notch.start[1], notch.end[1])), min(y0 + ly, max(notch.start[1], notch.end[1]))))
    supports, loads = [], []
    for sname, s in scene.supports.items():
        field = f"supports.{sname}"
        if s.kind not in ("pinned", "roller"):
            raise SceneError(f"{field}.kind", s.kind, "the cohesive reference takes 'pinned' or 'roller' (a "
                             "point does not hold a rotation)")
        at = _point(s.select, field, scene)
        if abs(at[0] - x_n) <= 1e-12 * lx and s.velocity == (0.0, 0.0):
            raise SceneError(f"{field}.select", list(at), "a support on the crack line is not implemented")
        dofs = tuple("xy".index(c) for c in s.dofs)
        if s.velocity != (0.0, 0.0):
            moving = [c for c in (0, 1) if s.velocity[c] != 0.0]
            if len(moving) != 1 or moving[0] not in dofs:
                raise SceneError(f"{field}.velocity", list(s.velocity), "the load point moves along one held "
                                 "component")
            loads.append((Point(sname, at, (moving[0],)), 1.0 if s.velocity[moving[0]] > 0 else -1.0))
        else:
            supports.append(Point(sname, at, dofs))
    if len(loads) != 1:
        raise SceneError("supports", [p.name for p, _ in loads], "the cohesive reference needs exactly one "
                         "support with a velocity (the load point)")
    if probe not in scene.probes or scene.probes[probe].kind != "opening" or scene.probes[probe].component != "x":
        raise SceneError(f"probes.{probe}", probe in scene.probes and scene.probes[probe].kind,
                         "the cohesive reference needs an opening probe with component 'x' (the CMOD)")
    (ax, _), (bx, _) = scene.probes[probe].between
    if not ax <= x_n <= bx or ax == bx:
        raise SceneError(f"probes.{probe}.between", [list(p) for p in scene.probes[probe].between],
                         f"the first point must lie left of the crack line x = {x_n:.6g} m, the second right of it")
    return Beam(body.origin, body.size, body.thickness, x_n, ((y_lo, y_hi),), tuple(supports), loads[0][0],
                loads[0][1], scene.probes[probe].between, mat.E, mat.nu, mat.params["tensile_strength"],
                mat.params["fracture_energy"], name)
