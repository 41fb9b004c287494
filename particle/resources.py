"""Resources of a particle run, estimated before anything large is allocated.

- particles: exact, from the bodies (sum of nx * ny).
- bonds: particles x (stencil offsets within Ar) / 2, the interior count (DEM: the 4 contacts); the
  boundary makes the real count a little smaller, so the estimate is an upper bound.
- dt: safety * 2 / omega_max of a patch of at most PATCH x PATCH particles of every body (same
  materials, spacing and solver; omega_max is set by the stiffest local mode, which a patch holds).
- memory: BASE_MB plus bytes per particle and per bond of the set-up peak (fitted to the peak VmHWM
  of fresh `particle run`s: 205 MB at 5.1e4 particles, 314 MB at 2.0e5, T1 lattice; the benchmark's
  888 MB at 1e6) plus the state of each spring law (its state columns from the law registry).
- run time: steps x (bonds x seconds per bond update of the law + dofs x seconds per dof), rates of the bond kernel on one thread (reports/performance; machine-dependent).

`check(estimate)` refuses a run whose memory exceeds the memory available (MemAvailable, and a
cgroup limit if lower) or whose step count exceeds MAX_STEPS; `warnings(scene)` names values that
are valid but physically absurd.
"""
from __future__ import annotations

import copy
import math
from pathlib import Path

from .scene import Scene, SceneError, parse_scene

PATCH = 16
MAX_STEPS = 1e9
BASE_MB = 170.0                       # interpreter, numpy, scipy, numba and the compiled kernels
BYTES_PER_PARTICLE = 300.0            # set-up peak: lattice, KD-tree, n0, leapfrog arrays
BYTES_PER_BOND = 220.0                # set-up peak: pair lists, Bonds table, kernel copies, stresses
SECONDS_PER_BOND = {"elastic": 1.3e-8, "elastoplastic": 3.2e-8, "composite": 3.2e-8, "concrete": 7.5e-8}
SECONDS_PER_DOF = 4.0e-9              # leapfrog update and energy sum, per dof
# value ranges outside of which a valid number is almost certainly a unit slip (SI)
PLAUSIBLE = {"E": (1e3, 1e13, "Pa"), "density": (1.0, 1e5, "kg/m3"), "spacing": (1e-6, 10.0, "m"),
             "thickness": (1e-6, 100.0, "m"), "t_end": (1e-9, 1e3, "s")}


def _bonds_per_particle(scene: Scene) -> float:
    from .bonds import _stencil
    from .weights import WEIGHTS, influence_radius
    sol, D = scene.solver, scene.spacing
    if sol.method == "dem":
        return 2.0
    radius = influence_radius(sol.beta, D, sol.radius_factor)
    off, _ = _stencil(D, radius, WEIGHTS[sol.weight], D, radius)
    return len(off) / 2.0


def patch_scene(scene: Scene) -> Scene:
    """Every body cut to at most PATCH x PATCH particles (a composite body keeps its depth), without
    supports, loads, probes, weaken lines, symmetry or initial velocities."""
    raw = copy.deepcopy(scene.raw)
    for key in ("supports", "loads", "probes", "weaken", "symmetry", "initial_velocity"):
        raw.pop(key, None)
    for name, b in scene.bodies.items():
        nx, ny = b.shape
        keep_depth = scene.materials[b.material].model == "composite"
        raw["bodies"][name]["size"] = [min(nx, PATCH) * b.spacing, (ny if keep_depth else min(ny, PATCH)) * b.spacing]
    return parse_scene(raw)


def estimate(scene: Scene) -> dict:
    """Particles, bonds, peak memory [MB], dt [s], steps and run time [s] of a PM / DEM run, without
    building the model (a patch model gives dt)."""
    from .laws import law_of
    from .model import build_model
    from .timestep import omega_max
    particles = sum(b.shape[0] * b.shape[1] for b in scene.bodies.values())
    bonds = particles * _bonds_per_particle(scene)
    law_of_body = ["elastic" if scene.solver.elastic else scene.materials[b.material].model
                   for b in scene.bodies.values()]
    share = [b.shape[0] * b.shape[1] / particles for b in scene.bodies.values()]
    columns = [0 if scene.solver.elastic else law_of(scene.materials[b.material]).n_state for b in scene.bodies.values()]
    state = sum(s * n for s, n in zip(share, columns)) * 8.0
    memory = BASE_MB + (particles * BYTES_PER_PARTICLE + bonds * (BYTES_PER_BOND + state)) / 2 ** 20
    dt = scene.solver.dt
    if dt is None:
        try:
            w = omega_max(build_model(patch_scene(scene)))
        except SceneError:                # a patch the scene's own checks would refuse: no estimate
            w = 0.0
        dt = scene.solver.safety * 2.0 / w if w > 0 else None
    steps = math.ceil(scene.solver.t_end / dt - 1e-9) if dt else None
    per_step = (bonds * sum(s * SECONDS_PER_BOND[law] for s, law in zip(share, law_of_body))
                + 3 * particles * SECONDS_PER_DOF)
    return {"size_field": f"bodies.{next(iter(scene.bodies))}.spacing", "size_label": f"{particles} particles",
            "particles": particles, "bonds_estimate": int(bonds), "memory_estimate_mb": round(memory, 1),
            "dt_estimate": dt, "steps_estimate": steps, "run_time_estimate_s": steps * per_step if steps else None,
            "available_memory_mb": round(available_memory_mb(), 1)}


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
    for name, ld in scene.loads.items():
        ts, vs = ld.history.times, ld.history.values         # non-zero from t_k on if v_k or v_k+1 is
        start = next((t for k, t in enumerate(ts) if vs[k] != 0.0 or (k + 1 < len(vs) and vs[k + 1] != 0.0)), None)
        if start is None or start >= scene.solver.t_end:
            out.append(f"loads.{name}.history: the load is zero until t_end = {scene.solver.t_end:g} s")
    return out
