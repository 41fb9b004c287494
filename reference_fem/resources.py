"""Resources of an FEM run, estimated before the mesh is built (refused by `particle.core.resources.check`).

- elements: exact, sum over bodies of (nx r)(ny r) (x nz layers in 3D), r = solver.fem_refine.
- nodes: the Lagrange nodes of each body's tensor mesh, (p nx r + 1)(p ny r + 1) (x (p nz + 1)), p the
  element order; bodies sharing an edge share nodes, so the sum is an upper bound.
- quadrature points: elements x g^dim (g Gauss points per direction of the element, `mesh.ELEMENTS`).
- memory: BASE_MB plus BYTES_PER_NNZ per entry of the strain operator B (quadrature points x strain
  components x local nodes x dim), which with its transpose, the stiffness for omega_max and the
  quadrature-point state sets the set-up peak. Fitted to the peak VmHWM of fresh runs on T1/T2:
  137 / 157 MB at 3200 / 12800 quad1 points, 161 / 235 MB at 7200 / 28800 quad2 points.
- dt: safety x 2 / omega_max of a patch of at most PATCH x PATCH particle cells of every body
  (`particle.core.resources.patch_scene`) meshed alike.
- run time: steps x (quadrature points x the seconds of one stress update + B entries x the seconds of
  one entry of B u and B^T sigma), fitted on the same runs (one thread, CPU time): 5e-7 s per point
  elastic, 1e-6 s J2 or crack band, 6e-9 s per entry.
"""
from __future__ import annotations

import math

from particle.core.resources import available_memory_mb, patch_scene
from particle.core.scene import Scene, SceneError
from .mesh import ELEMENTS
from .plasticity import NCOMP
from .solve import build_model

BASE_MB = 130.0
BYTES_PER_NNZ = 70.0
SECONDS_PER_QP = {"elastic": 5e-7, "inelastic": 1e-6}
SECONDS_PER_NNZ = 6e-9


def counts(scene: Scene) -> dict:
    """Elements, nodes (upper bound), dofs, quadrature points and B entries of the scene's FEM mesh."""
    dim, order, _, _, g = ELEMENTS[scene.solver.fem_element]
    r = scene.solver.fem_refine
    h = scene.spacing / r
    nz = max(1, round(scene.thickness / h)) if dim == 3 else 1
    elements = nodes = 0
    for b in scene.bodies.values():
        nx, ny = (n * r for n in b.shape)
        elements += nx * ny * nz
        nodes += (order * nx + 1) * (order * ny + 1) * ((order * nz + 1) if dim == 3 else 1)
    qp = elements * g ** dim
    return {"elements": elements, "nodes": nodes, "dofs": dim * nodes, "quadrature_points": qp,
            "B_entries": qp * NCOMP[dim] * (order + 1) ** dim * dim}


def estimate(scene: Scene) -> dict:
    """Counts, peak memory [MB], dt [s], steps and run time [s] of the FEM run of a scene, without meshing it."""
    c = counts(scene)
    memory = BASE_MB + c["B_entries"] * BYTES_PER_NNZ / 2 ** 20
    dt = scene.solver.dt
    if dt is None:
        try:
            dt = build_model(patch_scene(scene)).dt
        except SceneError:
            dt = None
    steps = math.ceil(scene.solver.t_end / dt - 1e-9) if dt else None
    kind = "elastic" if scene.solver.elastic or all(
        scene.materials[b.material].model == "elastic" for b in scene.bodies.values()) else "inelastic"
    per_step = c["quadrature_points"] * SECONDS_PER_QP[kind] + c["B_entries"] * SECONDS_PER_NNZ
    run = steps * per_step if steps else None
    return c | {"size_field": f"bodies.{next(iter(scene.bodies))}.spacing", "size_label": f"{c['dofs']} FEM dofs",
                "memory_estimate_mb": round(memory, 1), "dt_estimate": dt, "steps_estimate": steps,
                "run_time_estimate_s": run, "available_memory_mb": round(available_memory_mb(), 1)}
