"""Machine limits shared by every solver's resource estimate (the core: no solver's internals).

`check(estimate)` refuses a run whose memory estimate exceeds the memory available (MemAvailable, and
a cgroup limit if lower) or whose step count exceeds MAX_STEPS; `patch_scene` cuts a scene to a small
patch that still holds its stiffest local mode (for a dt estimate); `warnings(scene)` names values that
are valid but physically absurd. The estimates themselves are the solvers': `particle.pm.resources`
(particle method, DEM) and `reference_fem.resources` (FEM).
"""
from __future__ import annotations

import copy
import math
from pathlib import Path

from .scene import Scene, SceneError, parse_scene

PATCH = 16
MAX_STEPS = 1e9
# value ranges outside of which a valid number is almost certainly a unit slip (SI)
PLAUSIBLE = {"E": (1e3, 1e13, "Pa"), "density": (1.0, 1e5, "kg/m3"), "spacing": (1e-6, 10.0, "m"),
             "thickness": (1e-6, 100.0, "m"), "t_end": (1e-9, 1e3, "s"), "mass_scaling": (1.0, 1e4, "(factor)")}


def patch_scene(scene: Scene) -> Scene:
    """Every body cut to at most PATCH x PATCH particles and PATCH spacings thick (a composite body keeps
    its depth; in 2D the thickness scales mass and stiffness alike, so dt is unchanged), without
    supports, loads, probes, weaken lines, symmetry or initial velocities."""
    raw = copy.deepcopy(scene.raw)
    for key in ("supports", "loads", "probes", "weaken", "symmetry", "initial_velocity"):
        raw.pop(key, None)
    for name, b in scene.bodies.items():
        nx, ny = b.shape
        keep_depth = scene.materials[b.material].model == "composite"
        raw["bodies"][name]["size"] = [min(nx, PATCH) * b.spacing, (ny if keep_depth else min(ny, PATCH)) * b.spacing]
        raw["bodies"][name]["thickness"] = min(b.thickness, PATCH * b.spacing)    # the 3D FEM meshes it too
    return parse_scene(raw)


def available_memory_mb() -> float:
    """MemAvailable of /proc/meminfo, or the cgroup (v2) memory limit if that is lower [MB]."""
    avail = math.inf
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                avail = float(line.split()[1]) / 1024.0
    except OSError:
        pass
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if limit != "max":
            used = float(Path("/sys/fs/cgroup/memory.current").read_text())
            avail = min(avail, (float(limit) - used) / 2 ** 20)
    except (OSError, ValueError):
        pass
    return avail


def check(est: dict, allow_large: bool = False) -> None:
    """Refuse an estimate (of any solver: `size_field`, `size_label`, memory and steps) beyond the available
    memory or MAX_STEPS steps (unless `allow_large`)."""
    if allow_large:
        return
    if est["memory_estimate_mb"] > est["available_memory_mb"]:
        raise SceneError(est["size_field"], est["size_label"],
                         f"need about {est['memory_estimate_mb']:.0f} MB, {est['available_memory_mb']:.0f} MB are "
                         "available; use a coarser spacing or pass --allow-large")
    if est["steps_estimate"] is not None and est["steps_estimate"] > MAX_STEPS:
        raise SceneError("solver.t_end", f"{est['steps_estimate']:.3g} steps",
                         f"exceeds {MAX_STEPS:.0e} steps (dt = {est['dt_estimate']:.3g} s); check E, density and "
                         "spacing, or pass --allow-large")


def warnings(scene: Scene) -> list[str]:
    """Valid values far outside the physical range of their quantity (likely a unit slip)."""
    out = []

    def test(field: str, key: str, value: float) -> None:
        lo, hi, unit = PLAUSIBLE[key]
        if not lo <= value <= hi:
            out.append(f"{field} = {value:g} {unit} lies far outside the usual range [{lo:g}, {hi:g}] {unit}")
    for m in scene.materials.values():
        test(f"materials.{m.name}.E", "E", m.E)
        test(f"materials.{m.name}.density", "density", m.density)
    for b in scene.bodies.values():
        test(f"bodies.{b.name}.spacing", "spacing", b.spacing)
        test(f"bodies.{b.name}.thickness", "thickness", b.thickness)
    test("solver.t_end", "t_end", scene.solver.t_end)
    test("solver.mass_scaling", "mass_scaling", scene.solver.mass_scaling)
    for name, ld in scene.loads.items():
        ts, vs = ld.history.times, ld.history.values         # non-zero from t_k on if v_k or v_k+1 is
        start = next((t for k, t in enumerate(ts) if vs[k] != 0.0 or (k + 1 < len(vs) and vs[k + 1] != 0.0)), None)
        if start is None or start >= scene.solver.t_end:
            out.append(f"loads.{name}.history: the load is zero until t_end = {scene.solver.t_end:g} s")
    return out
