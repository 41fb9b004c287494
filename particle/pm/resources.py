"""Resources of a particle-method (or DEM) run, estimated before anything large is allocated
(refused by `particle.core.resources.check`).

- particles: exact, from the bodies (sum of nx * ny).
- bonds: particles x (stencil offsets within Ar) / 2, the interior count (DEM: the 4 contacts); the
  boundary makes the real count a little smaller, so the estimate is an upper bound.
- dt: safety * 2 / omega_max of a patch of at most PATCH x PATCH particles of every body (same
  materials, spacing and solver; omega_max is set by the stiffest local mode, which a patch holds).
- memory: BASE_MB plus bytes per particle and per bond of the set-up peak (fitted to the peak VmHWM
  of fresh `particle run`s: 205 MB at 5.1e4 particles, 314 MB at 2.0e5, T1 lattice; the benchmark's
  888 MB at 1e6) plus the state of each spring law (its state columns from the law registry).
- run time: steps x (bonds x seconds per bond update of the law + dofs x seconds per dof), rates of the bond kernel on one thread (reports/performance; machine-dependent).
"""
from __future__ import annotations

import math

from particle.core.resources import available_memory_mb, patch_scene
from particle.core.scene import Scene, SceneError

BASE_MB = 170.0                       # interpreter, numpy, scipy, numba and the compiled kernels
BYTES_PER_PARTICLE = 300.0            # set-up peak: lattice, KD-tree, n0, leapfrog arrays
BYTES_PER_BOND = 220.0                # set-up peak: pair lists, Bonds table, kernel copies, stresses
SECONDS_PER_BOND = {"elastic": 1.3e-8, "elastoplastic": 3.2e-8, "composite": 3.2e-8, "concrete": 7.5e-8}
SECONDS_PER_DOF = 4.0e-9              # leapfrog update and energy sum, per dof


def _bonds_per_particle(scene: Scene) -> float:
    from .bonds import _stencil
    from .weights import WEIGHTS, influence_radius
    sol, D = scene.solver, scene.spacing
    if sol.method == "dem":
        return 2.0
    radius = influence_radius(sol.beta, D, sol.radius_factor)
    off, _ = _stencil(D, radius, WEIGHTS[sol.weight], D, radius)
    return len(off) / 2.0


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
