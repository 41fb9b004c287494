"""The generated per-stencil kernels (particle/pm/stencil_gen.py) against the bond-list kernel: forces,
energies, stresses and spring state after one call on every shipped scene where they apply and on random
scenes (laws without and with state); whole runs of T1, T2 (plastic) and T3 against the bond-list path;
the exact variant against the structured kernel bit for bit; which kernel a model picks and why; the
cache key of a generated module."""
import shutil

import numpy as np
import pytest
from particle.pm.model import BOND_FIELDS, idle_step_args

from particle.core.scene import load_scene, parse_scene
from particle.pm import stencil_gen
from particle.pm.model import build_model
from conftest import SCENES, block_scene
from test_grid import compare_one_call, one_call, rel, run_of_steps

SHIPPED = sorted(p.name for p in SCENES.glob("*.toml"))


def _field(model, seed: int = 1) -> np.ndarray:
    x = model.particles.x
    U = np.column_stack([2e-4 * np.sin(7.0 * x[:, 0]) * x[:, 1], 1e-4 * np.cos(5.0 * x[:, 0] + 3.0 * x[:, 1]),
                         1e-4 * np.sin(11.0 * x[:, 1])])
    return U + np.random.default_rng(seed).standard_normal(U.shape) * 1e-6


def _compare_with_bond_list(model, U: np.ndarray) -> None:
    assert model.kernel == "generated", model.generated_reason
    compare_one_call(model, U, "generated")
    for g in model.groups:              # a law with state: the field reached its inelastic branches
        assert g.law.n_state == 0 or np.count_nonzero(np.any(g.st != 0.0, axis=1)) > g.n // 20, g.law.name


def _applies(scene_file: str) -> bool:
    return build_model(load_scene(SCENES / scene_file)).kernel == "generated"


@pytest.mark.verification
@pytest.mark.parametrize("scene_file", SHIPPED)
def test_generated_kernel_gives_the_bond_list_forces_energies_and_stresses_on_every_shipped_scene(scene_file):
    model = build_model(load_scene(SCENES / scene_file))
    if model.kernel != "generated":             # several bond groups, laws not generated: say why
        assert model.choices["kernel_generated_refusal"]
        pytest.skip(f"generated kernel does not apply: {model.choices['kernel_generated_refusal']}")
    assert model.choices["kernel"] == "generated" and model.choices["kernel_generated_refusal"] is None
    inelastic = any(g.law.n_state for g in model.groups)
    _compare_with_bond_list(model, _field(model) * (STRETCH if inelastic else 1.0))


def test_the_generated_kernel_applies_to_the_elastic_and_the_plastic_shipped_scenes():
    # T1 (steel_beam_elastic) and T3 (the striker) are elastic on one parameter row; T2 elasto-plastic
    assert _applies("steel_beam_elastic.toml") and _applies("steel_beam_striker.toml")
    assert _applies("steel_beam_plastic.toml")


STRETCH = 10.0              # the field's scale on laws with state: strains up to ~1e-2, past the yield strain
RANDOM = 4                  # random scenes: each new stencil and weight compiles its own module (10-45 s)
PLASTIC_ROUNDS = 100        # T2: 1000 steps (the first yield comes before; `test_whole_runs...` checks it)
HARDENING = ("materials.steel.hardening_modulus=2e9", "materials.steel.yield_stress=2e8")  # T2 hardening (yields
# within PLASTIC_ROUNDS); with Cowper-Symonds rate dependence see `test_..._rate_dependent_law...`
RATE = ('materials.steel.rate.kind="cowper_symonds"', "materials.steel.rate.D=40.4", "materials.steel.rate.q=5")
CONCRETE_ROUNDS = 800       # T3: 8000 steps (the middle section cracks before; checked likewise)
PLASTIC = {"model": "elastoplastic", "E": 2e11, "nu": 0.3, "density": 7850.0, "yield_stress": 1e8}   # yield strain 5e-4
CONCRETE = {"model": "concrete", "E": 2e10, "nu": 0.2, "density": 2500.0, "tensile_strength": 2e6,   # T3's, with
            "compressive_strength": 2e7, "fracture_energy": 100.0, "softening": "bilinear", "cohesion": 4e6,
            "friction_angle": 30.0, "residual_cohesion": 1e6}   # cracking at 1e-4, a Mohr-Coulomb shear limit


def _random_scene(seed: int, material: dict | None = None) -> dict:
    """A block of random size and stencil, with random symmetry planes, boundary treatment, weight and notch;
    `material` in place of the elastic one, with a weaken line across the block (two parameter rows)."""
    rng = np.random.default_rng(seed)
    nx, ny = (int(v) for v in rng.integers(5, 40, 2))
    solver = {"beta": float(rng.choice([1.0, 2.0, 4.0, 5.0, 8.0])), "weight": str(rng.choice(["paper", "linear", "cosine"])),
              "boundary": str(rng.choice(["none", "ghost", "interior_n0", "none_no_images"])), "shear_factor": float(rng.choice([1.0, 2.0]))}
    extra = {}
    planes = {}
    if rng.random() < 0.5:
        planes["sx"] = {"axis": "x", "at": 0.0}
    if rng.random() < 0.5:
        planes["sy"] = {"axis": "y", "at": 0.0}
    if planes:
        extra["symmetry"] = planes
    if rng.random() < 0.4 and nx > 6:
        x = 0.01 * (nx // 2) + 0.005                # between two columns of particles, from the bottom edge
        extra["notches"] = {"n": {"from": [x, 0.0], "to": [x, 0.01 * (ny // 3 + 1)]}}
    scene = block_scene(nx=nx, ny=ny, solver=solver, **extra)
    if material is not None:
        scene["materials"]["m"] = dict(material)
        scene["weaken"] = {"w": {"line": {"y": 0.01 * (ny // 2) + 0.005}, "factor": 0.7}}
    return scene


@pytest.mark.slow          # each stencil and weight compiles its own module (10-60 s on a loaded machine)
@pytest.mark.verification
@pytest.mark.parametrize("seed", range(RANDOM))
def test_generated_kernel_gives_the_bond_list_forces_on_random_scenes(seed):
    model = build_model(parse_scene(_random_scene(seed)))
    _compare_with_bond_list(model, _field(model, seed) * (1 + seed))


@pytest.mark.slow          # each stencil compiles its own module of the law (10-60 s on a loaded machine)
@pytest.mark.verification
@pytest.mark.parametrize("seed, material", [(0, PLASTIC), (1, PLASTIC), (2, CONCRETE)])
def test_generated_kernel_with_state_gives_the_bond_list_forces_and_state_on_random_scenes(seed, material):
    model = build_model(parse_scene(_random_scene(seed, material)))
    assert len(model.groups[0].par) == 2              # the weaken line's rows: the slot code picks the row
    _compare_with_bond_list(model, _field(model, seed) * STRETCH)


@pytest.mark.slow          # compiles the exact variants (8-15 s each on a loaded machine)
@pytest.mark.verification
@pytest.mark.parametrize("seed", range(3))
def test_exact_generated_kernel_equals_the_structured_kernel_bit_for_bit(seed):
    # without fastmath the generated loop does the structured gather form's operations in its order
    model = build_model(parse_scene(_random_scene(seed)))
    U = _field(model, seed)
    model.use_kernel("structured")
    assert model.kernel == "structured" and model.choices["kernel_generated_refusal"] == "structured requested"
    ref = one_call(model, U)
    g, gg = model.groups[0], model.grid_groups[0]
    run = stencil_gen.kernel(stencil_gen.key_of(model.grid, "elastic", ()))
    F = np.zeros_like(U)
    args = (True, *stencil_gen.layout_args(model.grid, gg), *(gg.image_bonds[f] for f in BOND_FIELDS))
    g.sn[:] = 0.0
    g.tau[:] = 0.0
    out = run(0, 0, U, *idle_step_args(F, 0.0), *args, model.area, g.par, g.st, g.sn, g.tau)
    assert np.array_equal(F, ref[0]) and out[3] == ref[1][0]
    assert np.array_equal(g.sn, ref[2][0]) and np.array_equal(g.tau, ref[3][0])


@pytest.mark.verification
@pytest.mark.parametrize("scene_file, overrides, rounds, past", [
    ("steel_beam_elastic.toml", (), 30, None), ("steel_beam_striker.toml", (), 30, None),
    ("tension_plate.toml", ("solver.elastic=true",), 30, None),
    ("steel_beam_plastic.toml", (), PLASTIC_ROUNDS, ("dissipated", 0.0)),          # past first yield
    ("steel_beam_plastic.toml", HARDENING, PLASTIC_ROUNDS, ("dissipated", 0.0)),   # linear hardening
    ("tension_plate.toml", (), CONCRETE_ROUNDS, ("max_tensile_strain", 1e-4))])    # past ft / E: cracked
def test_whole_runs_of_t1_t2_and_t3_agree_with_the_bond_list_path(scene_file, overrides, rounds, past):
    # rounds x 10 steps, a record with stored stresses every 10 (compiled runs and the Python step); T3's
    # elastic analysis and T1 run the generated kernel without state, T2 (perfectly plastic, and with
    # linear hardening) and T3 the one with state
    out = {}
    for kind in ("auto", "bond_list"):
        *values, ran, state = run_of_steps(load_scene(SCENES / scene_file, list(overrides)), kind, rounds)
        out[ran] = values, state
    ((Ug, eg, wg, sg), stg), ((Ub, eb, wb, sb), stb) = out["generated"], out["bond_list"]
    assert np.abs(Ub).max() > 0 and np.abs(sb).max() > 0
    assert rel(Ug, Ub) <= 1e-11 and rel(sg, sb) <= 1e-11
    assert eg == pytest.approx(eb, rel=1e-11) and wg == pytest.approx(wb, rel=1e-11)
    assert stg.keys() == stb.keys()
    for name in stb:
        assert rel(stg[name], stb[name]) <= 1e-11, name
    if past is not None:                            # the run reached the law's inelastic branch
        assert stb[past[0]].max() > past[1], past


@pytest.mark.verification
def test_generated_kernel_with_a_rate_dependent_law_gives_the_bond_list_state_over_two_steps():
    # the hardening law with Cowper-Symonds rate dependence reads dt (the strain rate over the step): two
    # force calls with dt > 0 from the virgin state, the second one yielding at the rate from the first.
    # (A whole run cannot be compared to 1e-11 with it: the factor 1 + (rate / D)^(1/q) has an infinite
    # slope at rate 0, so round-off in the strain of a spring at rest, 1e-25, becomes 1e-5 in its yield
    # stress; the structured kernel and the bond list differ by 1.6 % in U after 1000 steps of T2 so.)
    model = build_model(load_scene(SCENES / "steel_beam_plastic.toml", [*HARDENING, *RATE]))
    assert model.kernel == "generated" and model.groups[0].law.name == "elastoplastic_hardening"
    U = _field(model) * STRETCH
    dt = 1e-6
    out = {}
    for kind in ("generated", "bond_list"):
        model.use_kernel(kind)
        g = model.groups[0]
        g.st[...] = 0.0
        model.internal_forces(0.5 * U, np.zeros_like(U), dt=dt)
        F = np.zeros_like(U)
        energy = model.internal_forces(U, F, dt=dt)
        out[model.kernel] = F, energy, g.st.copy(), g.sn.copy()
    (Fg, eg, stg, sng), (Fb, eb, stb, snb) = out["generated"], out["bond_list"]
    assert np.count_nonzero(stb[:, 0]) > 0 and np.any(stb[:, 4] != 0.0)     # yielded; the last strain kept
    assert rel(Fg, Fb) <= 1e-12 and rel(stg, stb) <= 1e-12 and rel(sng, snb) <= 1e-12
    assert eg == pytest.approx(eb, rel=1e-12)


def test_the_model_records_which_kernel_runs_and_why_the_generated_one_does_not():
    model = build_model(parse_scene(block_scene(nx=90, ny=60)))
    assert model.choices["kernel"] == "generated"
    model.set_threads(1)
    assert model.kernel == "generated"
    assert "threads" in stencil_gen.refusal(model.grid, model.groups[0], False, True)    # set_threads(2): serial only
    two = block_scene(nx=8, ny=6, solver={"kinematics": "corotational"})
    model = build_model(parse_scene(two))
    assert model.kernel == "structured" and "corotational" in model.choices["kernel_generated_refusal"]
    plastic = block_scene(nx=8, ny=6)
    plastic["materials"]["m"].update(model="elastoplastic", yield_stress=3e8)
    model = build_model(parse_scene(plastic))
    assert model.kernel == "generated" and model.choices["kernel_generated_refusal"] is None
    model.use_kernel("structured")                  # the two-pass form, on request
    assert model.kernel == "structured" and model.choices["kernel_generated_refusal"] == "structured requested"
    model.use_kernel("bond_list")
    assert model.choices["kernel"] == "bond_list"
    plastic["solver"]["kinematics"] = "corotational"  # a law with state the generated kernel refuses: the bond list
    model = build_model(parse_scene(plastic))
    reason = model.choices["kernel_fallback_reason"]
    assert model.kernel == "bond_list" and "has state" in reason and "corotational" in reason


def test_a_model_of_several_groups_with_state_keeps_the_bond_list_and_says_why():
    # RC: concrete and composite groups step in one compiled loop of bond-list groups (multistep)
    model = build_model(load_scene(SCENES / "rc_beam.toml"))
    assert model.kernel == "bond_list" and "several bond groups" in model.choices["kernel_generated_refusal"]


@pytest.mark.skipif(__import__("numba").config.NUMBA_NUM_THREADS < 2, reason="numba has one thread here")
def test_threads_move_a_model_with_state_to_the_bond_list_and_back():
    from studies.bench.kernels import block
    model = build_model(parse_scene(block(90 * 60, "elastoplastic")))
    assert model.kernel == "generated"
    model.set_threads(2)
    try:
        assert model.kernel == "bond_list" and "threads" in model.choices["kernel_fallback_reason"]
    finally:
        model.set_threads(1)
    assert model.kernel == "generated"


def test_a_group_of_several_parameter_rows_runs_the_structured_kernel_and_says_why():
    scene = block_scene(nx=8, ny=6)
    scene["materials"]["soft"] = {"model": "elastic", "E": 1e11, "nu": 0.3, "density": 7850.0}
    scene["bodies"]["top"] = {"origin": [0.0, 0.06], "size": [0.08, 0.03], "spacing": 0.01, "thickness": 0.1,
                              "material": "soft"}
    model = build_model(parse_scene(scene))
    assert model.kernel == "structured" and "parameter rows" in model.choices["kernel_generated_refusal"]


def test_the_cache_key_sees_every_source_the_generated_kernel_is_built_from(tmp_path, monkeypatch):
    model = build_model(parse_scene(block_scene(nx=8, ny=6)))
    key = stencil_gen.key_of(model.grid, "elastic")
    base = stencil_gen.digest(key)
    assert stencil_gen.digest(stencil_gen.key_of(model.grid, "elastic", ("contract",))) != base
    copy = tmp_path / "pm"
    shutil.copytree(stencil_gen.HERE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(stencil_gen, "HERE", copy)
    assert stencil_gen.digest(key) == base
    for name in stencil_gen.SOURCES:            # an edit in any inlined or called module: a new module
        text = (copy / name).read_text()
        (copy / name).write_text(text + "\n# edited\n")
        assert stencil_gen.digest(key) != base, name
        (copy / name).write_text(text)
    assert {"kernels.py", "grid_kernel.py", "stencil_gen.py"} <= set(stencil_gen.SOURCES)


def test_the_law_stamp_enters_the_cache_key(monkeypatch):
    from particle.pm.laws import Law, LAWS
    model = build_model(parse_scene(block_scene(nx=8, ny=6)))
    key = stencil_gen.key_of(model.grid, "elastic")
    base = stencil_gen.digest(key)
    monkeypatch.setattr(Law, "stamp", property(lambda self: "another law source"))
    assert stencil_gen.digest(key) != base and LAWS["elastic"].stamp == "another law source"


def test_a_law_with_state_on_a_wide_stencil_keeps_the_bond_list_and_says_why():
    # its generated module would compile for minutes (stencil_gen.STATEFUL_MAX_OFFSETS); an elastic law keeps it
    from particle.pm.stencil_gen import STATEFUL_MAX_OFFSETS
    wide = {"beta": 16.0, "boundary": "ghost"}
    scene = block_scene(nx=30, ny=12, solver=wide)
    scene["materials"]["m"] = dict(CONCRETE)
    model = build_model(parse_scene(scene))
    assert model.choices["kernel"] == "bond_list"
    reason = model.choices["kernel_fallback_reason"]
    assert f"44 stencil offsets: a law with state is inlined once per offset, and above {STATEFUL_MAX_OFFSETS}" in reason
    assert build_model(parse_scene(block_scene(nx=30, ny=12, solver=wide))).choices["kernel"] == "generated"
