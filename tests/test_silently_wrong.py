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
@pytest.mark.parametrize("method", ["pm", "fem"])
def test_two_supports_on_the_same_particles_share_the_reaction(method):
    """A second roller on the end span of T1: the two reactions sum to the one of the single support
    (each reported the full reaction: 1038 + 1038 N against a 2024 N load)."""
    sets = ["solver.t_end=5e-4", "output.frames_every=0", "output.history_every=50", f'solver.method="{method}"',
            'probes.r_end={kind="reaction", support="end", component="y"}']
    one = simulate(load_scene(T1, sets), progress=False)
    twin = 'supports.twin={kind="roller", fix="y", select={edge="left", span=[0.08, 0.12]}}'
    two = simulate(load_scene(T1, [*sets, twin, 'probes.r_twin={kind="reaction", support="twin", component="y"}']),
                   progress=False)
    ref = one.columns["r_end"]
    assert np.abs(ref).max() > 100.0
    np.testing.assert_allclose(two.columns["r_end"] + two.columns["r_twin"], ref, rtol=1e-9, atol=1e-9 * abs(ref).max())
    np.testing.assert_allclose(two.columns["r_end"], 0.5 * ref, rtol=1e-9, atol=1e-9 * abs(ref).max())


@pytest.mark.verification
@pytest.mark.parametrize("ncomp", [3, 6])
@pytest.mark.parametrize("q", [0.03, 0.01, 0.001])
def test_fem_cowper_symonds_with_a_small_q_yields(ncomp, q):
    """The return map of a strain step far past yield (3e-3, sigma_y = 300 MPa, D = 40.4 /s, dt = 1 us) ends
    on the flow surface, and as q -> 0 the increment tends to its rate limit dt D (R = 1 + (de/(dt D))^(1/q)
    jumps there); with q = 0.03 it stayed elastic (5.9e8 Pa against a flow stress of 3e8)."""
    import warnings

    from reference_fem.plasticity import j2_hardening, von_mises
    dt, D = 1e-6, 40.4
    eps = np.zeros((1, ncomp))
    eps[0, 0] = 3e-3
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sig, _, de, flow = j2_hardening(eps, np.zeros((1, ncomp)), np.zeros(1), 2e11, 0.3, 3e8, 0.0, D, 1 / q, dt)
    assert von_mises(sig)[0] == pytest.approx(flow[0], rel=1e-9)
    assert 0.95 < de[0] / (dt * D) < 1.0
