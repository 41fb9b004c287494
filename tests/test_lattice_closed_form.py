"""The discrete equations in closed form: the spectrum of two bonded particles.

Bond along x, A = D b, m = rho D^2 b, I = m D^2/6, c = 2d/n0 = 1 (the treatment gives n0 = 4), moment arm
a r0 (a = 1/2): the pair has four zero modes (two translations, the rigid rotation, the antisymmetric
particle rotation, which the mean rotation of the shear strain does not see), the axial mode
w^2 = 2 c E A / (m D) and the shear-rotation mode w^2 = c G' A (2/(m D) + a D / I) = c G' A (2 + 6a)/(m D).
"""
import numpy as np
import pytest

from particle.core.scene import parse_scene
from particle.pm.model import build_model
from conftest import block_scene

D, B, E, NU, RHO = 0.01, 0.1, 2e11, 0.3, 7850.0


def pair_spectrum(shear_factor: float = 1.0) -> np.ndarray:
    """Squared frequencies of the two-particle model, ascending [rad^2/s^2] (from the model's own kernel)."""
    m = build_model(parse_scene(block_scene(nx=2, ny=1, D=D, solver={"shear_factor": shear_factor})))
    n = m.n_dofs
    K = np.zeros((n, n))
    for k in range(n):
        U = np.zeros((m.particles.n, 3))
        U.ravel()[k] = 1e-9
        F = np.zeros_like(U)
        m.internal_forces(U, F, store=False)
        K[:, k] = -F.ravel() / 1e-9
    w2 = np.linalg.eigvals(K / m.particles.inertia.ravel()[:, None])
    return np.sort(w2.real)


def closed_form(shear_factor: float = 1.0, arm: float = 0.5) -> np.ndarray:
    G = shear_factor * E / (2 * (1 + NU))
    return np.array([0.0, 0.0, 0.0, 0.0, *sorted([2 * E / (RHO * D * D), G * (2 + 6 * arm) / (RHO * D * D)])])


def spectrum_error(shear_factor: float = 1.0) -> float:
    """Largest relative difference of the two non-zero frequencies from the closed form (zeros to 1e-9 of them)."""
    got, want = pair_spectrum(shear_factor), closed_form(shear_factor)
    assert np.all(np.abs(got[:4]) < 1e-9 * want[-1]), got
    return float(np.max(np.abs(got[4:] / want[4:] - 1)))


@pytest.mark.validation
@pytest.mark.parametrize("shear_factor", [1.0, 2.0, 4.0])
def test_two_particle_spectrum_in_closed_form(shear_factor):
    assert spectrum_error(shear_factor) < 1e-9
