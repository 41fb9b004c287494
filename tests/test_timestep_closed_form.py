"""The stable time step in closed form (`particle.pm.timestep`, `particle.pm.bloch`) against ARPACK.

The reference is ARPACK (`eigsh`, to 1e-12, its own start vector) on the force kernel's operator: the
closed form never reads the kernel, so the two are independent computations of omega_max. The dt a
model uses must never exceed safety x 2 / omega_max and must lie within the stated margin of it:
on a regular lattice omega_bulk / omega_max - 1 <= MARGIN (Ar / D)^2 / n^2 (n = the fewest particles
across the block, Ar the influence radius: the curvature of the dispersion surface at its maximum grows
with the stencil's reach squared; measured on n x n blocks, n = 8 and 16: 1.08 to 1.41 / n^2 for Ar / D
= 1 to 2, 3.47 / n^2 at Ar / D = 2.6, beta 4 with radius_factor 1.3); elsewhere (eigenvalue run) 1e-6.
"""
from __future__ import annotations

import numpy as np
import pytest

from particle.core.scene import load_scene, parse_scene
from particle.pm import timestep
from particle.pm.model import build_model
from particle.pm.timestep import stable_dt
from conftest import SCENES, block_scene

pytestmark = pytest.mark.verification
MARGIN = 1.5            # omega_bulk / omega_max - 1 <= MARGIN (Ar / D)^2 / n^2 on a regular lattice, n across
RUN_MARGIN = 1e-6       # the eigenvalue run (ARPACK to 1e-8) against ARPACK to 1e-12


def operator(model):
    """x -> (C M^-1)^1/2 K_w (C M^-1)^1/2 x over the free dofs (held ones zero), from the force kernel."""
    c3 = np.repeat(model.bonds.c, 3)
    sq = np.sqrt(c3 / model.particles.inertia.ravel())
    sq[model.fixed] = 0.0
    groups = model.elastic_copy_groups()

    def matvec(x):
        U = (np.ravel(x) * sq).reshape(-1, 3)
        F = np.zeros_like(U)
        model.internal_forces(U, F, groups, corotational=False, store=False)
        return -(sq / c3) * F.ravel()
    return matvec


def arpack_omega(model) -> float:
    """omega_max by ARPACK to 1e-12 (dense below 120 dofs) on the force kernel, another start vector."""
    from scipy.sparse.linalg import LinearOperator, eigsh
    n, matvec = model.n_dofs, operator(model)
    if n <= 120:
        K = np.column_stack([matvec(e) for e in np.eye(n)])
        return float(np.sqrt(np.linalg.eigvalsh(0.5 * (K + K.T))[-1]))
    op = LinearOperator((n, n), matvec=matvec, dtype=float)
    v0 = np.random.default_rng(12345).standard_normal(n)
    return float(np.sqrt(eigsh(op, k=1, which="LA", tol=1e-12, v0=v0, ncv=min(n, 60),
                               return_eigenvectors=False)[0]))


def check(model, n_across: int) -> tuple[str, float]:
    """Assert the stated bounds of the model's dt; return (path, omega_used / omega_true - 1)."""
    dt, dt_crit = stable_dt(model)
    true = arpack_omega(model)
    safety = model.scene.solver.safety
    excess = 2.0 / dt_crit / true - 1.0
    assert dt <= safety * 2.0 / true * (1 + 1e-12)
    regular = not timestep.irregular(model)
    reach = model.bonds.radius / model.particles.spacing
    assert -1e-9 <= excess <= (MARGIN * reach ** 2 / n_across ** 2 if regular else RUN_MARGIN)
    return ("closed form" if regular else "run"), excess


@pytest.mark.parametrize("path", sorted(SCENES.glob("*.toml")), ids=lambda p: p.stem)
def test_every_shipped_scene_dt_within_its_margin_below_the_arpack_limit(path):
    # the shipped spacings are the coarse ones (600 to 900 particles); the RC beams (several materials:
    # rc_beam and its drop-weight variant) take the eigenvalue run, the others (ghost boundary, one material; weaken lines scale strengths
    # only) the closed form, 0.15 to 0.2 % above ARPACK's omega_max
    model = build_model(load_scene(path))
    D = model.particles.spacing
    across = int(round(np.ptp(model.particles.x[:, 1]) / D)) + 1
    kind, excess = check(model, across)
    assert kind == ("run" if path.stem.startswith("rc_beam") else "closed form")
    assert "stable_time_step" in model.choices


def _random_scene(rng: np.random.Generator) -> tuple[dict, int]:
    nx, ny = int(rng.integers(3, 26)), int(rng.integers(3, 14))
    D = 0.01
    solver = {"beta": float(rng.choice([1.0, 1.5, 2.0, 3.0, 4.0])),
              "weight": str(rng.choice(["paper", "linear", "cosine"])),
              "boundary": str(rng.choice(["ghost", "none", "interior_n0", "none_no_images"])),
              "mass_scaling": float(rng.choice([1.0, 3.0])), "safety": float(rng.uniform(0.5, 0.95)),
              "shear_factor": float(rng.choice([1.0, 2.0])), "radius_factor": float(rng.choice([1.0, 1.0, 1.3])),
              "method": str(rng.choice(["pm", "pm", "pm", "dem"]))}
    extra = {}
    if rng.random() < 0.5:
        extra["symmetry"] = {"s": {"axis": "x", "at": nx * D}}
    if rng.random() < 0.5:
        extra["supports"] = {"p": {"kind": "pinned", "select": {"edge": "bottom", "span": [0.0, 2 * D]}}}
    if rng.random() < 0.3 and nx > 4:
        extra["notches"] = {"n": {"from": [(nx // 2) * D, 0.0], "to": [(nx // 2) * D, (ny // 2) * D + 1e-4]}}
    scene = block_scene(nx=nx, ny=ny, D=D, solver=solver, **extra)
    if rng.random() < 0.3:                          # a second material on top: the mass and E, G vary
        scene["materials"]["n"] = {"model": "elastic", "E": 3e10, "nu": 0.2, "density": 2400.0}
        scene["bodies"]["c"] = {"origin": [0.0, ny * D], "size": [nx * D, 3 * D], "spacing": D, "thickness": 0.1,
                                "material": "n"}
    return scene, min(nx, ny)


def test_random_scenes_dt_never_above_the_arpack_limit_and_within_the_margin():
    rng = np.random.default_rng(2027)
    kinds = set()
    for _ in range(20):
        scene, across = _random_scene(rng)
        model = build_model(parse_scene(scene))
        # the bond-list kernel: its forces are the generated kernel's to round-off (test_generated_kernels.py),
        # and it compiles once per law, where a generated kernel compiles once per stencil (these scenes draw
        # eight: 78 s of the CI run on a cold cache went to compiling them)
        model.use_kernel("bond_list")
        kinds.add(check(model, across)[0])
    assert kinds == {"closed form", "run"}           # both paths exercised


def test_closed_form_approaches_arpack_as_the_lattice_grows():
    # the bulk value bounds every finite lattice from above, its excess falls as 1 / n^2
    excess = []
    for n in (6, 12, 24):
        m = build_model(parse_scene(block_scene(nx=n, ny=n, solver={"beta": 4.0, "weight": "cosine"})))
        assert not timestep.irregular(m)
        excess.append(timestep.omega_max(m) / arpack_omega(m) - 1.0)
    assert 0.0 < excess[2] < excess[1] < excess[0] < MARGIN * 4 / 36
    assert excess[0] / excess[2] > 10.0               # 1 / n^2: 16 between n = 6 and 24


@pytest.mark.parametrize("mutation", ["no shear springs", "no n0/2d factor"])
def test_a_wrong_closed_form_is_caught(mutation, monkeypatch):
    # mutations of the closed form's inputs: the shear springs forgotten (G = 0: omega 15 % low, a dt
    # the scheme cannot run) or the factor c = 2d/n0 forgotten (c = 1; at beta = 4 n0 is 17.9: omega 16 %
    # high, outside the margin); `check` fails on either
    m = build_model(parse_scene(block_scene(nx=16, ny=16, solver={"beta": 4.0})))
    real = timestep.bloch_max
    if mutation == "no shear springs":
        wrong = lambda o, w, D, A, E, G, c, mass, inertia: real(o, w, D, A, E, 0.0, c, mass, inertia)
    else:
        wrong = lambda o, w, D, A, E, G, c, mass, inertia: real(o, w, D, A, E, G, 1.0, mass, inertia)
    check(m, 16)
    monkeypatch.setattr(timestep, "bloch_max", wrong)
    with pytest.raises(AssertionError):
        check(m, 16)


def test_rigorous_bounds_cap_the_run_where_c_varies():
    # boundary "none": c grows at the surfaces; both bounds lie above ARPACK's value (rigorous), the
    # Gershgorin bound of the symmetric form within 25 %, the bulk bound with the largest c above it
    m = build_model(parse_scene(block_scene(nx=20, ny=12, solver={"beta": 4.0, "boundary": "none"})))
    assert timestep.irregular(m).startswith("c = 2d/n0 varies")
    true2 = arpack_omega(m) ** 2
    assert true2 <= timestep.gershgorin_bound(m) <= 1.25 ** 2 * true2
    assert true2 <= timestep.bulk_bound(m)


@pytest.mark.parametrize("extra", [{}, {"symmetry": {"s": {"axis": "x", "at": 0.1}}}], ids=["free", "half model"])
def test_gershgorin_bound_is_the_row_sum_of_the_kernels_matrix(extra):
    # the bound from the bond blocks against the row sums of the matrix the force kernel applies (columns
    # of unit vectors): equal without mirror bonds; with them at most the triangle inequality's excess
    # (a real and a mirror bond between the same two particles add their entries before |.|; 0 measured here)
    scene = block_scene(nx=10, ny=6, solver={"beta": 3.0, "boundary": "none"},
                        supports={"p": {"kind": "pinned", "select": {"edge": "bottom", "span": [0.0, 0.02]}}}, **extra)
    m = build_model(parse_scene(scene))
    matvec = operator(m)
    S = np.column_stack([matvec(e) for e in np.eye(m.n_dofs)])
    rows = float(np.abs(S).sum(axis=1).max())
    bound = timestep.gershgorin_bound(m)
    assert rows * (1 - 1e-12) <= bound <= rows * (1 + (1e-12 if not extra else 0.1))
