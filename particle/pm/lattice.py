"""Particles on the square lattice of the scene's bodies: positions, masses, inertias."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from particle.core.scene import Scene
from . import perturb


@dataclass(frozen=True)
class Particles:
    """N particles: centres x (N, 2) [m], lattice indices ij (N, 2), material / body ids, D, b.

    Mass m = s rho D^2 b (s = solver.mass_scaling, 1 by default), rotary inertia I = m D^2 / 6 (a square of side D); `inertia` is (N, 3)
    = [m, m, I] so that a = F / inertia for the dofs (u, v, theta).
    """
    x: np.ndarray
    ij: np.ndarray
    material: np.ndarray
    body: np.ndarray
    material_names: tuple[str, ...]
    body_names: tuple[str, ...]
    spacing: float
    thickness: float
    origin: tuple[float, float]
    inertia: np.ndarray

    @property
    def n(self) -> int:
        return len(self.x)


def build_particles(scene: Scene) -> Particles:
    """Fill every body with particle centres origin + (i + 1/2, j + 1/2) D, row by row."""
    D, b = scene.spacing, scene.thickness
    bodies = list(scene.bodies.values())
    mats = tuple(scene.materials)
    o = bodies[0].origin
    xs, ijs, mid, bid = [], [], [], []
    for k, body in enumerate(bodies):
        nx, ny = body.shape
        i0 = round((body.origin[0] - o[0]) / D)
        j0 = round((body.origin[1] - o[1]) / D)
        jj, ii = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
        ij = np.column_stack([ii.ravel() + i0, jj.ravel() + j0])
        ijs.append(ij)
        xs.append(np.column_stack([o[0] + (ij[:, 0] + 0.5) * D, o[1] + (ij[:, 1] + 0.5) * D]))
        mid.append(np.full(len(ij), mats.index(body.material), np.int32))
        bid.append(np.full(len(ij), k, np.int32))
    x, ij = np.concatenate(xs), np.concatenate(ijs)
    order = np.lexsort((ij[:, 0], ij[:, 1]))
    x, ij = x[order], ij[order]
    material, body = np.concatenate(mid)[order], np.concatenate(bid)[order]
    rho = scene.solver.mass_scaling * np.array([scene.materials[m].density for m in mats])[material]
    m = rho * D * D * b * perturb.factor("mass")          # test hook, identity by default
    inertia = np.column_stack([m, m, m * D * D / 6.0])
    return Particles(x, ij, material, body, mats, tuple(scene.bodies), D, b, o, inertia)
