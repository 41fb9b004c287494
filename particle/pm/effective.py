"""Effective elastic moduli of the lattice by homogenisation (plane stress, SI).

A uniform displacement gradient H (strain eps = sym H, spin w = skw H) is imposed on an interior
particle and its stencil of neighbours (a periodic patch: every particle sees the same bonds); the
particle rotation theta follows from its moment equilibrium. The bond forces f_k come from the
model's own compiled bond kernel with the elastic springs of the material's initial moduli, and the
stress is the virial of one particle's share of its bonds over its volume V = D^2 b:

    sigma = 1/(2V) sum_k (r0_k e_k) (x) f_k          (symmetric part)

Three strain states (eps_xx, eps_yy, gamma_xy) give C11, C12, C22, C66, and along the lattice axes
(the square lattice is cubic, not isotropic)

    E = C11 - C12^2 / C22,   nu = C12 / C22,   G = C66.

Closed form on the beta = 1 lattice (four contact neighbours, w = 1, n0 = 4): E = E, nu = 0,
G = shear_factor G / 2.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from particle.core.scene import Material, Scene
from . import kernels
from .bonds import DIM, _stencil
from .materials import ELASTIC, pair_params
from .weights import WEIGHTS, influence_radius

TOLERANCE = 0.05          # a scene's nu or G further than this (relative) from the lattice's: a warning


@dataclass(frozen=True)
class Moduli:
    E: float      # Pa
    nu: float
    G: float      # Pa

    def as_dict(self) -> dict[str, float]:
        return {"E": self.E, "nu": self.nu, "G": self.G}


def stencil(scene: Scene) -> tuple[np.ndarray, np.ndarray, float]:
    """Lattice offsets of an interior particle's bonds, their weights, and the factor c = 2d / n0
    (PM: eq. 1 within Ar; DEM: the four contact neighbours, w = 1, c = 1)."""
    sol, D = scene.solver, scene.spacing
    if sol.method == "dem":
        off, w = _stencil(D, D * (1.0 + 1e-9), lambda r, c, a: np.ones_like(r), D, D)
        return off, w, 1.0
    ar = influence_radius(sol.beta, D, sol.radius_factor)
    off, w = _stencil(D, ar * (1.0 + 1e-9), WEIGHTS[sol.weight], D, ar)
    return off, w, 2.0 * DIM / float(w.sum())


def lattice_moduli(scene: Scene, material: Material) -> Moduli:
    """E, nu, G of a patch of `material` under the scene's solver settings (see the module docstring)."""
    D, b = scene.spacing, scene.thickness
    off, w, c = stencil(scene)
    E, G = pair_params(material, material, scene.solver.shear_factor)[1][:2]
    gradients = [np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([[0.0, 0.0], [0.0, 1.0]]),
                 np.array([[0.0, 1.0], [0.0, 0.0]])]          # eps_xx, eps_yy, gamma_xy (simple shear, spin -1/2)
    C = np.zeros((3, 3))
    for k, H in enumerate(gradients):
        spin = 0.5 * (H[1, 0] - H[0, 1])
        m0, s0 = _particle_response(off, w, c, D, b, E, G, H, spin)
        m1, _ = _particle_response(off, w, c, D, b, E, G, H, spin + 1.0)
        theta = spin - m0 / (m1 - m0) if m1 != m0 else spin          # moment equilibrium (linear in theta)
        _, s = _particle_response(off, w, c, D, b, E, G, H, theta)
        C[:, k] = s
    c11, c22, c12, c66 = C[0, 0], C[1, 1], 0.5 * (C[1, 0] + C[0, 1]), C[2, 2]
    return Moduli(float(c11 - c12 * c12 / c22), float(c12 / c22), float(c66))


def _particle_response(off, w, c, D, b, E, G, H, theta) -> tuple[float, np.ndarray]:
    """Moment on the centre particle and its virial stress (xx, yy, xy) under the gradient H with all
    particle rotations theta. Bond k joins particle 2k (the centre, at 0) to 2k + 1 (at off_k D)."""
    n = len(off)
    r = off * D
    r0 = np.hypot(r[:, 0], r[:, 1])
    U = np.zeros((2 * n, 3))
    U[1::2, :2] = r @ H.T
    U[:, 2] = theta
    F = np.zeros_like(U)
    k = np.full(n, c) * w
    args = (np.array([0, n], np.uint64), np.array([n], np.uint64), np.zeros(1, np.uint64), np.zeros((0, 3)),
            np.arange(0, 2 * n, 2, dtype=np.uint32), np.arange(1, 2 * n, 2, dtype=np.uint32),
            r[:, 0] / r0, r[:, 1] / r0, r0, np.ones(n, np.int8), np.ones(n, np.int8), np.ones(n, np.int8),
            k, k, np.zeros(n, np.uint32))
    run = kernels.bond_kernel(ELASTIC, False, False)
    empty, index = np.zeros(0), np.zeros(0, np.int64)
    run(0, 0, U, F, F, F, F, 0.0, index, np.zeros((0, 0)), np.zeros((0, 0)), index, empty, empty, 0.0, 0.0,
        index, np.zeros((0, 0)), index, index, False,
        *args, D * b, np.array([[E, G]]), np.zeros((n, 0)), np.zeros(n), np.zeros(n))
    f = F[0::2, :2]
    S = (r.T @ f) / (2.0 * D * D * b)
    return float(F[0::2, 2].sum()), np.array([S[0, 0], S[1, 1], 0.5 * (S[0, 1] + S[1, 0])])


def effective_moduli(scene: Scene) -> dict[str, dict[str, float]]:
    """Per material of the scene's bodies: the lattice's {'E', 'nu', 'G'} [Pa, -, Pa]."""
    used = dict.fromkeys(body.material for body in scene.bodies.values())
    return {name: lattice_moduli(scene, scene.materials[name]).as_dict() for name in used}


def moduli_warnings(scene: Scene, moduli: dict[str, dict[str, float]]) -> list[str]:
    """A line per material whose scene nu or G differs from the lattice's by more than TOLERANCE."""
    out = []
    for name, eff in moduli.items():
        m = scene.materials[name]
        for key, want in (("nu", m.nu), ("G", m.G)):
            got = eff[key]
            if abs(got - want) > TOLERANCE * max(abs(got), abs(want)):
                out.append(f"materials.{name}: the lattice delivers {key} = {got:.4g} where the scene sets "
                           f"{want:.4g} (beta = {scene.solver.beta:g}, shear_factor = {scene.solver.shear_factor:g}, "
                           f"method = {scene.solver.method}); see `effective_moduli`")
    return out
