"""Patch tests of the particle model: rigid motions, uniform strain, symmetry, update order."""
import numpy as np
import pytest

from particle.core.scene import parse_scene
from particle.pm import kernels
from particle.pm.model import build_model
from particle.pm.probes import particle_stress
from conftest import block_scene

E_STEEL, G_STEEL = 2e11, 2e11 / 2.6


def forces(model, U, corotational=None):
    F = np.zeros_like(U)
    model.internal_forces(U, F, corotational=corotational)
    return F


def model_of(**solver):
    return build_model(parse_scene(block_scene(solver=solver)))


@pytest.mark.parametrize("beta", [1.0, 2.0, 4.0])
@pytest.mark.parametrize("boundary", ["none", "ghost"])
def test_rigid_translation_and_small_rotation_give_no_force(beta, boundary):
    m = model_of(beta=beta, boundary=boundary)
    x = m.particles.x
    U = np.zeros((m.particles.n, 3))
    U[:, 0], U[:, 1] = 1e-3, -2e-3
    assert np.max(np.abs(forces(m, U))) < 1e-12 * E_STEEL * m.area * 1e-3
    phi = 1e-6                                   # infinitesimal rotation: u = phi z x (x - c), theta = phi
    c = x.mean(axis=0)
    U = np.column_stack([-phi * (x[:, 1] - c[1]), phi * (x[:, 0] - c[0]), np.full(len(x), phi)])
    assert np.max(np.abs(forces(m, U))) < 1e-9 * E_STEEL * m.area * phi


def test_corotational_rigid_rotation_by_90_degrees_gives_no_force():
    m = model_of(kinematics="corotational", beta=4.0)
    x = m.particles.x
    c = x.mean(axis=0)
    phi = np.pi / 2
    R = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
    U = np.column_stack([(x - c) @ R.T + c - x, np.full(len(x), phi)])
    F = forces(m, U)
    assert np.max(np.abs(F)) < 1e-6 * E_STEEL * m.area * 1e-6      # round-off of atan2 and sqrt only


def interior(m, margin=3):
    ij = m.particles.ij
    n = ij.max(axis=0)
    return np.all((ij >= margin) & (ij <= n - margin), axis=1)


def test_uniform_strain_gives_E_eps_in_the_interior_beta1():
    # beta = 1 lattice: sigma_xx = E eps_xx exactly (no Poisson coupling on the square lattice)
    m = model_of(beta=1.0)
    x = m.particles.x
    eps = 1e-4
    U = np.column_stack([eps * x[:, 0], np.zeros(len(x)), np.zeros(len(x))])
    forces(m, U)
    sig = particle_stress(m, *m.bond_stress())
    inner = interior(m)
    assert np.allclose(sig[inner, 0], E_STEEL * eps, rtol=1e-12)
    assert np.allclose(sig[inner, 1], 0.0, atol=1e-12 * E_STEEL * eps)
    F = forces(m, U)
    assert np.max(np.abs(F[inner])) < 1e-9 * E_STEEL * m.area * eps     # equilibrium inside


@pytest.mark.parametrize("shear_factor", [1.0, 2.0])
def test_pure_shear_gives_effective_modulus_shear_factor_G_over_2(shear_factor):
    # with gamma = (du . t)/r0 - (theta_i + theta_j)/2 the printed tangential term gives G/2
    m = model_of(beta=1.0, shear_factor=shear_factor)
    x = m.particles.x
    g = 1e-4
    U = np.column_stack([0.5 * g * x[:, 1], 0.5 * g * x[:, 0], np.zeros(len(x))])
    forces(m, U)
    sig = particle_stress(m, *m.bond_stress())
    inner = interior(m)
    assert np.allclose(sig[inner, 2], shear_factor * G_STEEL / 2 * g, rtol=1e-12)


def stiffness(m):
    """Columns of K by probing the (linear) kernel with unit displacements."""
    n = m.n_dofs
    K = np.zeros((n, n))
    for k in range(n):
        U = np.zeros(n)
        U[k] = 1.0
        K[:, k] = -forces(m, U.reshape(-1, 3)).ravel()
    return K


@pytest.mark.parametrize("beta", [1.0, 4.0])
def test_stiffness_symmetric_with_treatment_and_with_mirror_planes(beta):
    scene = block_scene(nx=5, ny=4, solver={"beta": beta},
                        symmetry={"s": {"axis": "x", "at": 0.05}})
    m = build_model(parse_scene(scene))
    K = stiffness(m)
    assert np.max(np.abs(K - K.T)) < 1e-12 * np.max(np.abs(K))
    assert np.min(np.linalg.eigvalsh(0.5 * (K + K.T))) > -1e-9 * np.max(np.abs(K))


def test_ghost_and_interior_n0_agree_to_round_off():
    a = model_of(beta=4.0, boundary="ghost")
    b = model_of(beta=4.0, boundary="interior_n0")
    assert np.allclose(a.bonds.n0, b.bonds.n0, rtol=1e-14, atol=0)
    U = np.random.default_rng(1).standard_normal((a.particles.n, 3)) * 1e-6
    assert np.allclose(forces(a, U), forces(b, U), rtol=1e-12, atol=1e-12 * np.max(np.abs(forces(b, U))))


def test_beta2_with_eq1_equals_beta1():
    # on the square lattice the diagonal neighbours sit exactly at Ar for beta = 2 and get w = 0
    a, b = model_of(beta=1.0), model_of(beta=2.0)
    assert a.bonds.n == b.bonds.n and np.array_equal(a.bonds.w, b.bonds.w)
    assert b.bonds.n0_interior == 4.0
    c = model_of(beta=4.0)
    assert c.bonds.n0_interior == pytest.approx(4 + 4 * (2 - np.sqrt(2)) ** 2, rel=1e-12)   # 5.37


@pytest.mark.parametrize("beta", [1.0, 4.0])
def test_compiled_kernel_equals_plain_numpy_reference(beta):
    m = model_of(beta=beta, boundary="none")
    U = np.random.default_rng(2).standard_normal((m.particles.n, 3)) * 1e-5
    F = forces(m, U)
    g = m.groups[0]
    ref = kernels.forces_numpy(U, g.arrays, m.area, g.bond_par()[:, 0], g.bond_par()[:, 1])
    assert np.max(np.abs(F - ref)) <= 1e-12 * np.max(np.abs(ref))


@pytest.mark.parametrize("solver", [{"beta": 4.0}, {"kinematics": "corotational"}])
def test_two_threads_equal_the_serial_kernel_to_round_off(solver):
    # chunks in parallel, cross-chunk j-forces scattered afterwards: only the summation order differs
    scene = block_scene(nx=40, ny=30, solver=solver, symmetry={"s": {"axis": "x", "at": 0.4}})
    m = build_model(parse_scene(scene))
    U = np.random.default_rng(3).standard_normal((m.particles.n, 3)) * 1e-5
    serial = forces(m, U)
    m.parallel_min_bonds = 0                     # thread even this small scene
    m.set_threads(2)
    try:
        threaded = forces(m, U)
    finally:
        m.set_threads(1)
    assert np.max(np.abs(threaded - serial)) <= 1e-12 * np.max(np.abs(serial))


def test_chunk_layout_gives_each_chunk_its_own_particles():
    # race freedom of the threaded kernel: chunk t writes F[i] only for particles it owns, and F[j]
    # directly only for its "own" bonds; every bond sits in exactly one chunk
    m = build_model(parse_scene(block_scene(nx=40, ny=30, solver={"beta": 4.0},
                                            symmetry={"s": {"axis": "x", "at": 0.4}})))
    g = m.groups[0]
    starts, mids, _ = g.chunks
    i, j = g.arrays["i"], g.arrays["j"]
    assert starts[0] == 0 and starts[-1] == g.n and np.all(np.diff(starts) > 0)
    assert np.array_equal(np.sort(g.index), np.arange(m.bonds.n))
    owner = np.full(m.particles.n, -1)
    for t in range(len(mids)):
        mine = np.unique(i[starts[t]:starts[t + 1]])
        assert np.all(owner[mine] == -1)
        owner[mine] = t
    for t in range(len(mids)):
        assert np.all(owner[j[starts[t]:mids[t]]] == t) and np.all(owner[j[mids[t]:starts[t + 1]]] != t)


def test_central_difference_update_order_on_an_oscillator():
    # one dof, F = -k u, u0 = 0, v0 = 1: leapfrog's exact discrete solution is u_n = A sin(w~ n dt) with
    # sin(w~ dt/2) = w dt/2 and A = dt / sin(w~ dt) = 1 / (w sqrt(1 - (w dt/2)^2)); it holds to round-off
    k, mass, dt, n = 4.0, 1.0, 0.05, 400
    w = np.sqrt(k / mass)
    U, V, F = np.zeros((1, 1)), np.ones((1, 1)), np.zeros((1, 1))
    inv_free, m = np.full((1, 1), 1 / mass), np.full((1, 1), mass)
    us, kes = [], []
    for step in range(n):
        F[0, 0] = -k * U[0, 0]
        us.append(U[0, 0])
        kes.append(kernels.advance(U, V, F, inv_free, m, dt, step == 0))
    t = dt * np.arange(n)
    wt = 2 / dt * np.arcsin(w * dt / 2)
    amp = 1.0 / (w * np.sqrt(1 - (w * dt / 2) ** 2))
    assert np.allclose(us, amp * np.sin(wt * t), atol=1e-12)
    assert np.max(np.abs(np.array(us) - np.sin(w * t) / w)) < 0.01      # O(dt^2) against the continuous solution
    assert kes[0] == pytest.approx(0.5, rel=1e-15)                      # v_0 is kept at t = 0
