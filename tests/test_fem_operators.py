"""Precomputed FEM operators, selections, loads, time step rules and helpers."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import skfem as fe
from skfem.models.elasticity import lame_parameters, linear_elasticity

from particle.analytic.residual import residual_displacement
from particle.core.scene import Probe, SceneError, load_scene, parse_scene
from reference_fem import boundary, operators
from reference_fem.mesh import build_mesh
from reference_fem.plasticity import elastic_matrix
from reference_fem.probes import State, build_probes
from reference_fem.solve import build_model, simulate

SCENE = Path(__file__).resolve().parents[1] / "studies" / "scenes" / "steel_beam_elastic.toml"
COARSE = ["bodies.beam.spacing=0.04"]


def scene(*overrides):
    return load_scene(SCENE, [*COARSE, *overrides])


def block(element):
    """A 0.16 x 0.08 m block of 4 x 2 elements, no loads."""
    return build_mesh(parse_scene({
        "materials": {"s": {"E": 2.0e11, "nu": 0.3, "density": 7850.0}},
        "bodies": {"b": {"size": [0.16, 0.08], "spacing": 0.04, "thickness": 0.1, "material": "s"}},
        "solver": {"t_end": 1.0, "fem_element": element}}))


def stiffness(fm):
    B, w = operators.strain_operator(fm), operators.qp_weights(fm)
    D = elastic_matrix(2.0e11, 0.3, fm.dim)
    return operators.stiffness(B, np.broadcast_to(D, (len(w),) + D.shape), w)


@pytest.mark.verification
@pytest.mark.parametrize("element", ["quad2", "hex2"])
def test_operator_stiffness_equals_skfem_assembly(element):
    fm = block(element)
    vb = fm.basis.with_element(fe.ElementVector(fm.basis.elem))
    assert np.array_equal(vb.doflocs[:, ::fm.dim], fm.nodes.T)          # DOF dim * node + direction
    lam, mu = lame_parameters(2.0e11, 0.3)
    if fm.dim == 2:
        lam = 2 * lam * mu / (lam + 2 * mu)                             # plane stress
    K_ref = fe.asm(linear_elasticity(lam, mu), vb) * (fm.thickness if fm.dim == 2 else 1.0)
    # same quadrature, same basis: only round-off may differ
    assert abs(stiffness(fm) - K_ref).max() <= 1e-12 * abs(K_ref).max()


@pytest.mark.parametrize("element", ["quad2", "quad1", "hex2", "hex1"])
def test_patch_test_rigid_modes_and_mass(element):
    fm = block(element)
    B = operators.strain_operator(fm)
    grad = np.arange(1, fm.dim ** 2 + 1).reshape(fm.dim, fm.dim) * 1e-3
    eps = (B @ (fm.nodes @ grad.T).ravel()).reshape(len(operators.qp_weights(fm)), -1)
    sym = 0.5 * (grad + grad.T)
    want = [sym[0, 0], sym[1, 1], 2 * sym[0, 1]] if fm.dim == 2 else \
        [sym[0, 0], sym[1, 1], sym[2, 2], 2 * sym[0, 1], 2 * sym[1, 2], 2 * sym[0, 2]]
    # linear fields are in every element space, also with the assumed-strain remedies: round-off only
    np.testing.assert_allclose(eps, np.broadcast_to(want, eps.shape), atol=1e-12)
    Be = operators.element_strain_matrices(fm)[0]
    D = elastic_matrix(2.0e11, 0.3, fm.dim)
    ke = np.einsum("qci,cd,qdj,q->ij", Be, D, Be, fm.basis.dx[0])
    ev = np.linalg.eigvalsh(ke)
    # no spurious zero-energy (hourglass) modes: exactly the rigid-body modes
    assert np.sum(ev < 1e-9 * ev.max()) == (3 if fm.dim == 2 else 6)
    m = operators.lumped_mass(fm, np.full(fm.n_elements, 7850.0))
    assert m.min() > 0
    # row-sum lumping conserves the total mass
    assert np.isclose(m.sum() / fm.dim, 7850.0 * 0.16 * 0.08 * 0.1, rtol=1e-12)


@pytest.mark.parametrize("element", ["quad2", "quad1", "hex2"])
def test_edge_load_consistent_over_partial_facet(element):
    sc = scene(f'solver.fem_element="{element}"')
    fm = build_mesh(sc)
    (f, hist), = boundary.load_vectors(fm, sc)
    f = f.reshape(-1, fm.dim)
    x = fm.nodes
    assert np.all(np.isclose(x[f[:, 1] != 0, 1], 0.2))
    # a uniform traction over [1.58, 1.60] (half of the last 40 mm facet): total and first moment exact
    assert np.isclose(f[:, 1].sum(), -5.0e5, rtol=1e-13)
    assert np.isclose((f[:, 1] * x[:, 0]).sum() / f[:, 1].sum(), 1.59, rtol=1e-13)
    if fm.dim == 3:
        assert abs((f[:, 1] * x[:, 2]).sum()) <= 1e-12 * 5e5


def test_supports_and_symmetry_semantics():
    for element, per_point in (("quad2", 1), ("hex2", 5)):
        fm = build_mesh(scene(f'solver.fem_element="{element}"'))
        fixed = boundary.fixed_dofs(fm, scene(f'solver.fem_element="{element}"')).reshape(-1, fm.dim)
        at_plane = np.isclose(fm.nodes[:, 0], 1.6)
        assert np.all(fixed[at_plane, 0]) and not np.any(fixed[~at_plane & ~fixed[:, 1], 0])
        roller = np.flatnonzero(fixed[:, 1])
        # the shipped end support: the left face over y in [0.08, 0.12], the nodes 0.08, 0.10, 0.12 (Q2, h = 0.04)
        assert len(roller) == 3 * per_point and np.allclose(fm.nodes[roller, 0], 0.0)
        assert np.allclose(np.unique(fm.nodes[roller, 1]), [0.08, 0.10, 0.12])
        sc = scene(f'solver.fem_element="{element}"', 'supports.end.select={edge="bottom", span=[0.0, 0.04]}')
        nodes = boundary.select_nodes(fm, sc.supports["end"].select, sc)
        assert np.allclose(fm.nodes[nodes, 1], 0.0) and fm.nodes[nodes, 0].max() == pytest.approx(0.04)
        assert len(np.unique(fm.nodes[nodes, 0])) == fm.order + 1                 # one element: 0, 0.02, 0.04


def test_time_step_rules():
    model = build_model(scene())
    limit = 2.0 / model.omega_max
    assert model.dt <= 0.8 * limit * (1 + 1e-12)
    with pytest.raises(SceneError) as err:
        build_model(scene("solver.safety=0.95"))
    assert err.value.field == "solver.safety"
    with pytest.raises(SceneError) as err:
        build_model(scene(f"solver.dt={0.95 * limit}"))
    assert err.value.field == "solver.dt"
    asked, t_end = 0.85 * limit, scene().solver.t_end        # the rule of every solver: ceil(t_end/dt) steps
    given = build_model(scene(f"solver.dt={asked}"))
    assert given.steps == math.ceil(t_end / asked - 1e-9) and given.dt == pytest.approx(t_end / given.steps)
    assert given.dt <= asked


def test_non_finite_run_aborts_with_message():
    t, cols, units, summary = simulate(scene("loads.impact.force=1e308", "solver.t_end=1e-4"), progress=False)
    assert summary["status"] == "aborted"
    assert "step" in summary["reason"] and "t =" in summary["reason"] and "energy" in summary["reason"]
    assert all(np.isfinite(c).all() for c in cols.values())


def test_residual_displacement_of_a_free_vibration():
    t = np.linspace(0.0, 0.1, 20001)
    w = 2 * np.pi / 0.0225
    y = 0.012 + 0.004 * np.cos(w * t + 0.3) + 0.0002 * np.sin(17.3 * w * t)
    # the mean over whole periods removes the fundamental; the ripple leaves < 0.1 % of the set
    assert residual_displacement(t, y, t_last_yield=0.02) == pytest.approx(0.012, rel=1e-3)


@pytest.mark.parametrize("element", ["quad2", "quad1", "hex2"])
def test_section_force_and_rotation_probes_on_a_uniform_state(element):
    fm = block(element)
    B, w = operators.strain_operator(fm), operators.qp_weights(fm)
    theta = 1e-3
    grad = np.diag(np.linspace(1e-4, 3e-4, fm.dim))
    grad[0, 1], grad[1, 0] = 2e-4 - theta, 2e-4 + theta      # shear strain 4e-4 plus a rigid rotation theta
    u = (fm.nodes @ grad.T).ravel()
    eps = (B @ u).reshape(len(w), -1)
    sigma = eps @ elastic_matrix(2.0e11, 0.3, fm.dim)
    probes = {"n": Probe("n", "section_force", None, "normal", ("x", 0.09)),
              "s": Probe("s", "section_force", None, "shear", ("x", 0.08)),
              "r": Probe("r", "rotation", (0.05, 0.03), "z")}
    ev = build_probes(fm, probes, B, w, operators.element_gradients(fm), 1e-12)
    state = State(u, u, eps, sigma, {})
    area = 0.08 * 0.1
    # a uniform stress state is in equilibrium: the weak resultant equals sigma * area to round-off
    assert ev["n"](state) == pytest.approx(sigma[0, 0] * area, rel=1e-10)
    assert ev["s"](state) == pytest.approx(sigma[0, 2 if fm.dim == 2 else 3] * area, rel=1e-10)
    assert ev["r"](state) == pytest.approx(theta, rel=1e-10)
