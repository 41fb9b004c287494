"""FEM reference and the scene fields: moving supports, the elastic switch, opening and reaction probes,
notches, and every field it does not implement refused by name before any computation."""
from __future__ import annotations

import json

import numpy as np
import pytest

from particle.core.run import simulate as drive
from particle.core.scene import SceneError, load_scene, parse_scene
from reference_fem.solve import build_model, simulate
from conftest import SCENES

PLATE = SCENES / "tension_plate.toml"
PLASTIC = SCENES / "steel_beam_plastic.toml"
# the T3 plate made elastic (nu = 0: uniaxial stress, so both solvers have a closed form), coarse, both ends
# pulled apart at 1 mm/s after a 0.5 ms smooth ramp, 2 ms
PULL = ["solver.elastic=true", "materials.concrete.nu=0.0", "bodies.plate.spacing=0.0125", "solver.t_end=0.002",
        "supports.top.velocity_ramp=5e-4", "supports.bottom.velocity_ramp=5e-4",
        'probes.reaction_top={kind="reaction", support="top", component="y"}',
        'probes.reaction_bottom={kind="reaction", support="bottom", component="y"}',
        'probes.stretch={kind="opening", between=[[0.05, 0.0], [0.05, 0.15]], component="normal"}',
        "output.history_every=10", "output.frames_every=0"]
E, L, AREA, V, RAMP = 2.0e10, 0.15, 0.1 * 0.01, 1.0e-3, 5e-4


@pytest.mark.validation
def test_moving_supports_pull_the_plate_like_the_particle_method():
    fem = simulate(load_scene(PLATE, [*PULL, 'solver.method="fem"']), progress=False)
    pm = drive(load_scene(PLATE, PULL), progress=False)
    stretch = 2.0 * V * (0.002 - RAMP / 2)                      # both ends at v R(t), R = t - T/2 after the ramp
    for (t, c, _, s), held in ((fem[:4], L), ((pm.t, pm.columns, None, pm.summary), L - 0.0125)):
        assert s["status"] == "complete"
        assert c["top_v"][-1] == pytest.approx(V * (0.002 - RAMP / 2), rel=1e-9)
        # uniaxial stress: F = E A stretch / (length between the held rows); the FEM holds the end faces
        # (L = 150 mm), the particle method the end particles' centres (L - D = 137.5 mm). 1 %: the ramp
        # (0.5 ms, ~10 wave transits) leaves a ringing of ~0.1 %
        force = E * AREA * stretch / held
        assert c["middle_force"][-1] == pytest.approx(force, rel=1e-2)
        assert s["energy"]["external"] == pytest.approx(0.5 * force * stretch, rel=1e-2)
        assert s["energy"]["max_rel_error"] < 1e-2
    t, c, _, s = fem
    # the FEM's reaction probes: equal and opposite, equal to the section force (a static bar)
    assert c["reaction_top"][-1] == pytest.approx(c["middle_force"][-1], rel=1e-2)
    assert c["reaction_bottom"][-1] == pytest.approx(-c["middle_force"][-1], rel=1e-2)
    assert c["stretch"][-1] == pytest.approx(stretch, rel=1e-9)
    assert s["inertia_ratio"] < 0.05


@pytest.mark.verification
@pytest.mark.slow
def test_elastic_switch_makes_every_material_elastic():
    base = ["bodies.beam.spacing=0.04", "solver.t_end=0.004", 'solver.method="fem"']
    plastic = simulate(load_scene(PLASTIC, base), progress=False)[3]
    switched = simulate(load_scene(PLASTIC, [*base, "solver.elastic=true"]), progress=False)
    elastic = simulate(load_scene(PLASTIC, [*base, 'materials.steel={model="elastic", E=2.0e11, nu=0.3, '
                                                   'density=7850.0}']), progress=False)
    assert plastic["energy"]["dissipated"] > 1e-3 * plastic["energy"]["external"]     # it yields without the switch
    assert switched[3]["energy"]["dissipated"] == 0.0
    # the switch is the elastic material with the same moduli: the same numbers
    for name in switched[1]:
        np.testing.assert_array_equal(switched[1][name], elastic[1][name])


def bar(**solver) -> dict:
    """A 0.2 x 0.05 m elastic bar (nu = 0.25) on rollers at x = 0 (one corner pinned), the right end pulled."""
    return {"materials": {"m": {"E": 2e11, "nu": 0.25, "density": 7850.0}},
            "bodies": {"b": {"size": [0.2, 0.05], "spacing": 0.0125, "thickness": 0.02, "material": "m"}},
            "supports": {"left": {"kind": "roller", "fix": "x", "select": {"edge": "left"}},
                         "corner": {"kind": "pinned", "select": {"point": [0.0, 0.0]}},
                         "right": {"kind": "roller", "fix": "x", "select": {"edge": "right"},
                                   "velocity": [0.01, 0.0], "velocity_ramp": 2e-4}},
            "probes": {"pull": {"kind": "reaction", "support": "right", "component": "x"},
                       "hold": {"kind": "reaction", "support": "left", "component": "x"},
                       "shear": {"kind": "reaction", "support": "corner", "component": "y"},
                       "stretch": {"kind": "opening", "between": [[0.0, 0.025], [0.2, 0.025]], "component": "x"},
                       "neck": {"kind": "opening", "between": [[0.1, 0.0], [0.1, 0.05]], "component": "y"},
                       "diag": {"kind": "opening", "between": [[0.0, 0.0], [0.2, 0.05]], "component": "normal"}},
            "solver": {"method": "fem", "t_end": 1e-3, **solver}, "output": {"history_every": 10}}


@pytest.mark.validation
def test_opening_and_reaction_probes_on_an_elastic_bar():
    t, c, _, s = simulate(parse_scene(bar()), progress=False)
    du = 0.01 * (1e-3 - 1e-4)                                  # v R(t) at the end of the run
    eps = du / 0.2
    force = 2e11 * 0.05 * 0.02 * eps                           # uniaxial stress (rollers let the bar contract)
    # the ramp is 10 transits of the bar; what rings on after it is < 0.5 % of the force
    assert c["pull"][-1] == pytest.approx(force, rel=5e-3)
    raw = bar()                         # the corner pin also holds x there: the left end's force is shared
    raw["probes"]["corner_x"] = {"kind": "reaction", "support": "corner", "component": "x"}
    c2 = simulate(parse_scene(raw), progress=False)[1]
    assert c2["hold"][-1] + c2["corner_x"][-1] == pytest.approx(-force, rel=5e-3)
    assert abs(c["shear"][-1]) < 1e-3 * force
    assert c["stretch"][-1] == pytest.approx(du, rel=1e-9)
    assert c["neck"][-1] == pytest.approx(-0.25 * eps * 0.05, rel=5e-3)                # -nu eps h
    e = np.array([0.2, 0.05]) / np.hypot(0.2, 0.05)
    assert c["diag"][-1] == pytest.approx(du * e[0] - 0.25 * eps * 0.05 * e[1], rel=5e-3)


@pytest.mark.validation
def test_a_notch_that_cuts_the_plate_in_two_carries_no_force():
    sc = load_scene(PLATE, [*PULL, 'solver.method="fem"', "notches.cut={from=[0.0, 0.075], to=[0.1, 0.075]}",
                            "probes.strain={kind=\"energy\", component=\"strain\"}"])
    t, c, _, s = simulate(sc, progress=False)
    assert s["status"] == "complete"
    # the two halves only follow their supports: the top reaction is the top half's own inertia,
    # m a <= m v pi / (2 T) = 0.59 N during the ramp (x 2 for the ringing a ramp can leave), against 467 N
    # through the uncut plate; after the ramp no strain energy builds up
    full = E * AREA * 2.0 * V * (0.002 - RAMP / 2) / L
    m_half = 2500.0 * 0.1 * 0.075 * 0.01
    assert np.abs(c["reaction_top"]).max() < 2.0 * m_half * V * np.pi / (2.0 * RAMP) < 3e-3 * full
    assert c["strain"][-1] < 1e-6 * 0.5 * full * 2.0 * V * (0.002 - RAMP / 2)
    # a notch half-way across: the plate still carries force, through the ligament
    half = simulate(load_scene(PLATE, [*PULL, 'solver.method="fem"', "notches.cut={from=[0.0, 0.075], to=[0.05, 0.075]}"]),
                    progress=False)[1]
    assert half["reaction_top"][-1] > 0.3 * full


def test_running_summary_then_complete(tmp_path):
    sc = parse_scene(bar(t_end=1e-5))
    simulate(sc, progress=False, out_dir=tmp_path)
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "complete"


REFUSED = [
    ("solver.kinematics", ['solver.kinematics="corotational"']),
    ("weaken.middle", []),                                     # the plate is concrete: weaken scales strengths
    ("materials.concrete.cohesion", ["materials.concrete.cohesion=2e6"]),
    ("materials.concrete.friction_angle", ["materials.concrete.friction_angle=30.0"]),
    ("materials.concrete.residual_cohesion", ["materials.concrete.residual_cohesion=1e6"]),
    ("materials.concrete.cohesion_fades", ["materials.concrete.cohesion_fades=false"]),
    ("supports.top.kind", ["weaken={}", 'supports.top={kind="fixed", select={point=[0.05, 0.15]}}']),
    ("notches.skew", ["weaken={}", "notches.skew={from=[0.0, 0.05], to=[0.1, 0.1]}"]),
    ("notches.off", ["weaken={}", "notches.off={from=[0.0, 0.0752], to=[0.05, 0.0752]}"]),
    ("notches.short", ["weaken={}", "notches.short={from=[0.0, 0.075], to=[0.052, 0.075]}"]),
]


@pytest.mark.parametrize("field, overrides", REFUSED, ids=[f for f, _ in REFUSED])
def test_unimplemented_fields_are_refused_by_name(field, overrides):
    sc = load_scene(PLATE, ['solver.method="fem"', *overrides])
    with pytest.raises(SceneError) as err:
        build_model(sc)
    assert err.value.field == field and "FEM" in str(err.value)


def test_composite_and_odd_shear_yield_are_refused_by_name():
    raw = {"materials": {"c": {"model": "concrete", "E": 3e10, "density": 2400.0, "tensile_strength": 3e6,
                               "compressive_strength": 3e7, "fracture_energy": 100.0},
                         "s": {"model": "elastoplastic", "E": 2e11, "density": 7850.0, "yield_stress": 3e8},
                         "rc": {"model": "composite", "concrete": "c", "steel": "s", "bar_area": 1e-5}},
           "bodies": {"b": {"size": [0.1, 0.05], "spacing": 0.0125, "thickness": 0.02, "material": "rc"}},
           "solver": {"method": "fem", "t_end": 1e-4}}
    with pytest.raises(SceneError) as err:
        build_model(parse_scene(raw))
    assert err.value.field == "materials.rc.model" and "FEM" in str(err.value)
    raw["bodies"]["b"]["material"] = "s"
    raw["materials"]["s"]["shear_yield_stress"] = 1e8
    with pytest.raises(SceneError) as err:
        build_model(parse_scene(raw))
    assert err.value.field == "materials.s.shear_yield_stress"
    raw["materials"]["s"]["shear_yield_stress"] = 3e8 / np.sqrt(3.0)          # von Mises: the FEM's own value
    build_model(parse_scene(raw))


def test_threads_are_refused_by_name():
    with pytest.raises(SceneError) as err:
        simulate(parse_scene(bar(t_end=1e-5)), progress=False, threads=2)
    assert err.value.field == "--threads"


def test_compressive_strength_stops_the_run_by_name():
    raw = bar(t_end=2e-4)
    raw["materials"]["m"] = {"model": "concrete", "E": 3e10, "nu": 0.2, "density": 2400.0, "tensile_strength": 5e4,
                             "compressive_strength": 1e5, "fracture_energy": 100.0}
    raw["supports"]["right"]["velocity"] = [-0.01, 0.0]
    s = simulate(parse_scene(raw), progress=False)[3]
    assert s["status"] == "aborted" and "materials.m.compressive_strength" in s["reason"]


@pytest.mark.slow
def test_sigterm_leaves_an_interrupted_summary_and_the_history(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    from conftest import ROOT
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "particle.core.cli", "run", str(PLATE), "--solver", "fem", "--quiet",
                             "--out", str(out), "--set", "solver.elastic=true", "--set", "solver.t_end=10.0",
                             "--set", "bodies.plate.spacing=0.0125"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    summary = out / "summary.json"
    deadline = time.time() + 60
    while time.time() < deadline and not (summary.is_file() and "running" in summary.read_text()):
        time.sleep(0.1)
    assert json.loads(summary.read_text())["status"] == "running"
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=60)
    saved = json.loads(summary.read_text())
    assert saved["status"] == "interrupted" and "signal" in saved["reason"]
    assert (out / "history.csv").is_file() and proc.returncode == 1
