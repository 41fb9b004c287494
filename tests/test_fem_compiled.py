"""The compiled FEM step (`reference_fem.compiled`) against the Python step, its reference: the motion,
the material state and every recorded probe of the state equal bit for bit, the energies (BLAS dot
products in the Python step) within 1e-12 of their scale; on T1 elastic, T1 plastic (after yielding),
in 3D, with hardening, the crack band of the B4 beam (Q1, Q2, each softening law, its moving load
support, past cracking), mixed with Python steps, and through an abort. The step's path is chosen from
the model before the loop and written to the summary's choices (Cowper-Symonds rate dependence keeps the
Python step; T3, tension_plate.toml, weakens its springs, which the FEM refuses)."""
import numpy as np
import pytest

from particle.core.driver import Unstable, drive
from particle.core.scene import load_scene
from reference_fem import compiled, operators
from reference_fem.probes import probe_map
from reference_fem.solve import FemStepper, build_model
from conftest import ROOT

SCENES = ROOT / "studies" / "scenes"
ELASTIC, PLASTIC, B4 = (SCENES / f for f in ("steel_beam_elastic.toml", "steel_beam_plastic.toml",
                                              "notched_beam_b4.toml"))
FEM = ['solver.method="fem"', "bodies.beam.spacing=0.04", "output.history_every=1"]
B4_T_END = 6e-4               # s: B4 at 0.1 m/s: 6 Q1 elements past d = 0.5 by 0.37 ms (h = 6.25 mm, measured)


def setup(scene_file, over=()):
    scene = load_scene(scene_file, [*FEM, *over])
    model = build_model(scene)
    tol = 1e-9 * max(max(b.size) for b in scene.bodies.values())
    pm = probe_map(model.fm, scene.probes, model.B, model.w, operators.element_gradients(model.fm), tol,
                   model.supports)
    return scene, model, pm


def both(scene_file, over=()):
    """The Python and the compiled stepper driven over the same scene (records every step)."""
    scene, model, pm = setup(scene_file, over)
    out = []
    for fast in (False, True):
        st = FemStepper(model, pm, fast)
        out.append((st, drive(st, model.steps, scene, None, st.sample, len(pm.names), progress=False)))
    return pm, out


def assert_same(pm, a, b):
    (sa, ra), (sb, rb) = a, b
    assert ra.status == rb.status == "complete" and np.array_equal(ra.t, rb.t)
    energy = np.array([n.startswith(("kinetic", "strain", "dissipated", "external")) for n in pm.names])
    assert np.array_equal(ra.samples[:, ~energy], rb.samples[:, ~energy])
    scale = np.abs(ra.samples[:, energy]).max()
    assert np.abs(ra.samples[:, energy] - rb.samples[:, energy]).max() <= 1e-12 * scale
    for k in ("u", "v", "vh", "sigma", "f_app_prev"):
        assert np.array_equal(getattr(sa, k), getattr(sb, k)), k
    if sa.st is not None:
        assert np.array_equal(sa.st.eps_p, sb.st.eps_p) and np.array_equal(sa.st.ebar, sb.st.ebar)
        if sa.st.damage is not None:
            assert np.array_equal(sa.st.damage, sb.st.damage) and np.array_equal(sa.st.eps_prev, sb.st.eps_prev)
            assert sa.st.kappa.keys() == sb.st.kappa.keys()
            assert all(np.array_equal(sa.st.kappa[k], sb.st.kappa[k]) for k in sa.st.kappa)
    for k in sa.series:
        assert len(sa.series[k]) == len(sb.series[k])
        assert np.allclose(sa.series[k], sb.series[k], rtol=0, atol=1e-12 * max(np.abs(sa.series[k]).max(), 1e-300))


@pytest.mark.verification
@pytest.mark.parametrize("scene_file, over", [
    (ELASTIC, ('solver.fem_element="quad1"', "solver.t_end=0.004")),
    (ELASTIC, ('solver.fem_element="quad2"', "solver.t_end=0.001")),
    (PLASTIC, ('solver.fem_element="quad1"', "solver.t_end=0.006")),
], ids=["T1-elastic-quad1", "T1-elastic-quad2", "T1-plastic-quad1"])
def test_compiled_step_equals_the_python_step(scene_file, over):
    pm, (a, b) = both(scene_file, over)
    assert_same(pm, a, b)
    if scene_file == PLASTIC:
        assert (a[0].st.ebar > 0).sum() >= 5                       # the beam has yielded
        assert a[1].samples[-1, pm.names.index("dissipated")] > 0


@pytest.mark.verification
@pytest.mark.parametrize("over", [
    ('solver.fem_element="hex1"', "solver.t_end=0.003", "materials.steel.yield_stress=1.5e8"),
    ('solver.fem_element="quad1"', "solver.t_end=0.004", "materials.steel.hardening_modulus=2e10"),
    ('solver.fem_element="hex1"', "solver.t_end=0.003", "materials.steel.yield_stress=1.5e8",
     "materials.steel.hardening_modulus=2e10"),
], ids=["3D-perfect", "plane-stress-hardening", "3D-hardening"])
def test_compiled_return_maps_equal_the_python_ones(over):
    """Radial return (3D), and linear isotropic hardening in plane stress and 3D, after yielding."""
    pm, (a, b) = both(PLASTIC, over)
    assert_same(pm, a, b)
    assert (a[0].st.ebar > 0).sum() >= 5


B4_FAST = ("bodies.beam.spacing=0.00625", "supports.load.velocity=[0.0, -0.1]", "supports.load.velocity_ramp=1e-4",
           'probes.dissipated={kind = "energy", component = "dissipated"}')


@pytest.mark.verification
@pytest.mark.parametrize("over", [
    ('solver.fem_element="quad1"', 'materials.concrete.softening="linear"'),
    ('solver.fem_element="quad1"', 'materials.concrete.softening="exponential"'),
    ('solver.fem_element="quad2"', 'materials.concrete.softening="bilinear"', "bodies.beam.spacing=0.0125"),
    ('solver.fem_element="quad2"', 'materials.concrete.softening="cornelissen"', "bodies.beam.spacing=0.0125"),
], ids=["B4-quad1-linear", "B4-quad1-exponential", "B4-quad2-bilinear", "B4-quad2-cornelissen"])
def test_compiled_crack_band_equals_the_python_one(over):
    """B4 at 20 x the scene's loading rate, past cracking: the notch-tip pairs and single elements soften
    (the load support moves: its ramp compiled too); kappa, damage and the motion equal bit for bit."""
    over = (*B4_FAST, f"solver.t_end={B4_T_END}", *over)
    pm, (a, b) = both(B4, over)
    assert_same(pm, a, b)
    scene, model, _ = setup(B4, over)
    assert compiled.python_reason(scene, model) == ""
    d = a[0].st.damage.reshape(-1, model.fm.n_qp)[:, 0]
    assert (d > 0.5).sum() >= 2                                       # a notch-tip pair or more well softened
    assert a[1].samples[-1, pm.names.index("dissipated")] > 0


@pytest.mark.verification
@pytest.mark.parametrize("scene_file, over", [
    (PLASTIC, ('solver.fem_element="quad1"', "solver.t_end=0.004")),
    (B4, (*B4_FAST, 'solver.fem_element="quad1"', f"solver.t_end={B4_T_END}")),
], ids=["T1-plastic", "B4-crack-band"])
def test_compiled_runs_mix_with_python_steps_and_keep_their_records(scene_file, over):
    """Frames and the last step take the Python step, runs between them the compiled one: any mix
    gives the Python stepper's records and state bit for bit (energies to 1e-12)."""
    scene, model, pm = setup(scene_file, over)
    ref, mix = FemStepper(model, pm, False), FemStepper(model, pm, True)
    rows_ref, rows_mix = [], []
    plan = [("step", 1), ("steps", 7), ("recorded", 40), ("step", 1), ("recorded", 3), ("steps", 200),
            ("recorded", model.steps - 252)]
    for kind, k in plan:
        for j in range(k):
            s = ref.step(kind != "steps" and (kind == "step" or j % 3 == 0))
            if s is not None:
                rows_ref.append(ref.sample(s))
        if kind == "step":
            rows_mix.append(mix.sample(mix.step(True)))
        elif kind == "steps":
            mix.steps(k)
        else:
            assert mix.recorded(k, np.arange(0, k, 3, dtype=np.int64), lambda s, r: rows_mix.extend(r))
    assert ref.n == mix.n == model.steps
    a, b = np.array(rows_ref), np.array(rows_mix)
    energy = np.array([n in ("kinetic", "strain", "dissipated", "external") for n in pm.names])
    assert np.array_equal(a[:, ~energy], b[:, ~energy])
    assert np.abs(a[:, energy] - b[:, energy]).max() <= 1e-12 * np.abs(a[:, energy]).max()
    assert np.array_equal(ref.u, mix.u) and np.array_equal(ref.st.ebar, mix.st.ebar)
    if scene_file == PLASTIC:
        assert ref.st.ebar.max() > 0
    else:
        assert np.array_equal(ref.st.damage, mix.st.damage) and ref.st.damage.max() > 0.5
        assert all(np.array_equal(ref.st.kappa[k], mix.st.kappa[k]) for k in ref.st.kappa)


@pytest.mark.verification
def test_compiled_abort_matches_the_python_abort():
    """A time step past the stability limit: both paths stop at the same step with the same message,
    the records before it kept."""
    scene, model, pm = setup(ELASTIC, ('solver.fem_element="quad1"', "solver.t_end=0.004"))
    model.dt *= 1.5                                            # unstable: 1.35 x the limit 2 / omega_max
    out = []
    for fast in (False, True):
        st = FemStepper(model, pm, fast)
        rows = []
        with pytest.raises(Unstable) as err:
            if fast:
                st.recorded(model.steps, np.arange(model.steps, dtype=np.int64), lambda s, r: rows.extend(r))
            else:
                for _ in range(model.steps):
                    rows.append(st.sample(st.step(True)))
        out.append((str(err.value), st.n, len(rows), len(st.series["kinetic"])))
    assert out[0] == out[1] and 0 < out[0][1] < model.steps


@pytest.mark.verification
def test_the_path_is_chosen_from_the_model_and_written_to_the_summary(tmp_path):
    from particle.core.run import simulate
    cases = {ELASTIC: (), PLASTIC: (), B4: (),
             PLASTIC.with_name("rate"): ('materials.steel.rate={kind = "cowper_symonds", D = 40.0, q = 5.0}',)}
    reasons = {}
    for f, over in cases.items():
        scene = load_scene(PLASTIC if f.name == "rate" else f, ['solver.method="fem"', *over])
        reasons[f.stem] = compiled.python_reason(scene, build_model(scene))
    assert reasons["steel_beam_elastic"] == reasons["steel_beam_plastic"] == reasons["notched_beam_b4"] == ""
    assert "Cowper-Symonds" in reasons["rate"]
    res = simulate(load_scene(ELASTIC, [*FEM, "solver.t_end=1e-4"]), progress=False)
    assert res.summary["choices"]["step"] == "compiled"
    res = simulate(load_scene(B4, ['solver.method="fem"', "solver.t_end=1e-5"]), progress=False)
    assert res.summary["choices"]["step"] == "compiled"
    rate = ('materials.steel.rate={kind = "cowper_symonds", D = 40.0, q = 5.0}', "solver.t_end=1e-4")
    res = simulate(load_scene(PLASTIC, [*FEM, *rate]), progress=False)
    assert res.summary["choices"]["step"].startswith("python: ") and "Cowper-Symonds" in res.summary["choices"]["step"]
