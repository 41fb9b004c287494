"""Issue 28, silently wrong results: each now gives the right result or is refused by name (items 2, 5, 7,
8; item 4 in test_one_line_errors (the study cache), 6 and 9 there too)."""
from __future__ import annotations

import numpy as np
import pytest

from particle.core.cli import main
from particle.core.run import simulate
from particle.core.scene import load_scene
from conftest import SCENES, T1
from test_one_line_errors import one_line

PLATE = SCENES / "tension_plate.toml"


@pytest.mark.verification
@pytest.mark.parametrize("factor", [0.0, 0.001])
def test_a_moving_support_that_takes_its_work_back_is_not_a_false_instability(factor):
    """The weakened plate, its top half pulled at constant velocity: the external work returns towards 0
    while the energies stay; the check scaled to max(W, E0) aborted at step 67 (2e-9 J error)."""
    res = simulate(load_scene(PLATE, [f"weaken.middle.factor={factor}", "bodies.plate.spacing=0.0125",
                                      "solver.t_end=0.0006", "output.frames_every=0"]), progress=False)
    assert res.summary["status"] == "complete", res.summary["reason"]
    assert res.summary["energy"]["max_rel_error"] < 0.1


CONFLICTS = {
    "rest_and_moving": ['supports.push={kind="roller", fix="y", select={edge="left", span=[0.08, 0.12]}, '
                        'velocity=[0.0, -0.1]}'],
    "two_velocities": ['supports.a={kind="roller", fix="y", select={edge="top", span=[0.2, 0.4]}, velocity=[0.0, -0.1]}',
                       'supports.b={kind="roller", fix="y", select={edge="top", span=[0.2, 0.4]}, velocity=[0.0, -0.2]}'],
    "across_symmetry": ['supports.m={kind="roller", fix="x", select={edge="right", span=[0.0, 0.2]}, '
                        'velocity=[0.1, 0.0]}'],
}


@pytest.mark.parametrize("method", ["pm", "fem"])
@pytest.mark.parametrize("case", sorted(CONFLICTS))
def test_conflicting_supports_are_refused_by_name_in_both_solvers(capsys, method, case):
    sets = [x for s in CONFLICTS[case] for x in ("--set", s)]
    assert main(["info", str(T1), "--solver", method, *sets]) == 2
    one_line(capsys, "supports.")


@pytest.mark.parametrize("method", ["pm", "fem"])
def test_an_opening_whose_points_share_a_particle_is_refused(tmp_path, capsys, method):
    probe = 'probes.o={kind="opening", between=[[0.511, 0.093], [0.512, 0.093]], component="x"}'
    assert main(["run", str(T1), "--solver", method, "--set", probe, "--out", str(tmp_path / "run"), "--quiet",
                 "--set", "solver.t_end=1e-5"]) == 2
    one_line(capsys, "probes.o.between", "would read 0")
    assert list((tmp_path / "run").iterdir()) == []


@pytest.mark.verification
def test_two_supports_on_the_same_particles_share_the_reaction():
    """A second pinned support on the end span of T1: the two reactions sum to the one of the single support
    (each reported the full reaction: 1038 + 1038 N against a 2024 N load)."""
    sets = ["solver.t_end=5e-4", "output.frames_every=0", "output.history_every=50",
            'probes.r_end={kind="reaction", support="end", component="y"}']
    one = simulate(load_scene(T1, sets), progress=False)
    twin = 'supports.twin={kind="roller", fix="y", select={edge="left", span=[0.08, 0.12]}}'
    two = simulate(load_scene(T1, [*sets, twin, 'probes.r_twin={kind="reaction", support="twin", component="y"}']),
                   progress=False)
    ref = one.columns["r_end"]
    assert np.abs(ref).max() > 100.0
    np.testing.assert_allclose(two.columns["r_end"] + two.columns["r_twin"], ref, rtol=1e-9, atol=1e-9 * abs(ref).max())
    np.testing.assert_allclose(two.columns["r_end"], 0.5 * ref, rtol=1e-9, atol=1e-9 * abs(ref).max())
