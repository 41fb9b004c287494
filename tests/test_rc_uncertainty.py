"""The RC-uncertainty studies: the Saltelli design, verdicts and percentiles, the hinge read-out, the lattice
capacities of the T2 study, the Fig. 13 load scaling, the two model options and the contradictions index."""
from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from particle.core.scene import load_scene
from particle.pm.materials import concrete_stress
from studies import fig13_readings, rc_beam
from studies import rc_uncertainty as unc
from studies import t2_contradictions
from studies.engine.report import write_contradictions, write_index
from conftest import SCENES, T1


@pytest.mark.verification
def test_design_prefix_is_the_smaller_design():
    from SALib.sample import sobol
    small = sobol.sample(unc.problem(), unc.SOBOL_N, calc_second_order=False, seed=unc.SEED)
    assert np.array_equal(small, unc.design(False)[: len(small)])
    assert len(unc.design(False)) == unc.SAMPLES >= unc.SOBOL_N * (len(unc.INPUTS) + 2)
    x = unc.design(False)
    lo, hi = np.array([i.lo for i in unc.INPUTS]), np.array([i.hi for i in unc.INPUTS])
    assert np.all((x >= lo) & (x <= hi))


@pytest.mark.verification
def test_sample_overrides_resolve_to_the_sampled_scene():
    from particle.core.scene import parse_scene
    from studies.engine.cases import Case
    x = np.array([4.0, 40.0, 0.5, 0.9, 32.0, 150.0, 100.0, 2400.0])
    s = parse_scene(Case("x", unc.SCENE, unc.overrides(x)).raw())
    c = s.materials["concrete"].params
    assert c["cohesion"] == 4e6 and c["friction_angle"] == 40.0 and c["residual_cohesion"] == 2e6
    assert c["softening_modulus"] == 1.5e8 and s.materials["concrete"].density == 2400.0
    assert s.materials["composite"].params["tensile_yield"] == 3.2e7
    assert s.bodies["bottom_bars"].origin[1] == pytest.approx(0.04)        # third row
    assert s.probes["B_strain"].at[1] == pytest.approx(0.05) and s.probes["bar_0"].at[1] == pytest.approx(0.05)
    assert s.solver.t_end == unc.T_END


def test_verdicts_and_percentiles():
    assert unc.verdict(6.0, 0.3, "value", 7.2, 0.4, 6.5, 9.0) == "inconsistent"
    assert unc.verdict(6.0, 0.3, "value", 7.2, 0.4, 5.9, 9.0) == "consistent"
    assert unc.verdict(6.0, 0.3, "value", 6.4, 0.2, 8.0, 9.0) == "consistent"
    assert unc.verdict(4000, 0, "min", -12, 2300, 100, 3000) == "inconsistent"
    assert unc.verdict(4000, 0, "min", -12, 2300, 100, 5000) == "consistent"
    assert unc.verdict(12.0, 1.0, "value", math.nan, math.nan, math.nan, math.nan) == "not comparable"
    assert unc.percentile(np.array([1.0, 2.0, 3.0, np.nan]), 2.5) == pytest.approx(200 / 3)


def test_hinge_offset_is_the_bar_bond_of_largest_strain():
    probes = {f"bar_{k}": SimpleNamespace(at=(x, 0.03)) for k, x in enumerate((1.0, 0.98, 0.96))}
    hist = pd.DataFrame({"bar_0": [0.0, 1e-3], "bar_1": [0.0, 5e-3], "bar_2": [2e-3, 1e-3]})
    r = SimpleNamespace(scene=SimpleNamespace(probes=probes, spacing=0.02), history=hist)
    assert rc_beam.hinge_offset(r) == pytest.approx(0.02)
    # probes finer than the bonds: those reading the same bond (equal peaks) snap to its midpoint
    probes = {f"bar_{k}": SimpleNamespace(at=(x, 0.03)) for k, x in enumerate((1.0, 0.995, 0.99, 0.985, 0.98, 0.975))}
    hist = pd.DataFrame({"bar_0": [1e-3], "bar_1": [1e-3], "bar_2": [4e-3], "bar_3": [4e-3], "bar_4": [4e-3],
                         "bar_5": [4e-3]})
    r = SimpleNamespace(scene=SimpleNamespace(probes=probes, spacing=0.02), history=hist)
    assert rc_beam.hinge_offset(r) == pytest.approx(0.02)
    assert math.isnan(rc_beam.hinge_offset(SimpleNamespace(scene=SimpleNamespace(probes={}), history=hist)))


@pytest.mark.verification
def test_lattice_capacities_follow_the_weights():
    # beta = 4: n0 = 4 + 4 w with the diagonal weight w = (2 - sqrt 2)^2, c = 4 / n0; a particle's springs
    # across a section: c (1 + 2 w e^3) elastically, c (1 + 2 w e) at full yield, e = 1/sqrt 2
    w = (2 - math.sqrt(2)) ** 2
    c, e = 4 / (4 + 4 * w), 1 / math.sqrt(2)
    assert t2_contradictions.capacity(1) == pytest.approx((1.0, 1.0))
    assert t2_contradictions.capacity(4) == pytest.approx((c * (1 + 2 * w * e ** 3), c * (1 + 2 * w * e)))


def test_loaded_c_is_2d_over_n0_of_the_loaded_particle():
    raw = load_scene(T1, ["bodies.beam.spacing=0.04"]).raw
    assert fig13_readings.loaded_c(raw) == pytest.approx(1.0)                      # treatment on
    raw["solver"]["boundary"] = "none"
    assert fig13_readings.loaded_c(raw) == pytest.approx(4 / 3)                    # 3 neighbours, one an image
    raw["solver"]["boundary"] = "none_no_images"
    assert fig13_readings.loaded_c(raw) == pytest.approx(2.0)                      # the image not counted


def test_cohesion_kept_after_cracking():
    # a spring opened past its tensile peak, sheared: the Mohr-Coulomb limit fades with the envelope
    # unless cohesion_fades = false
    E, ft, c = 2e10, 3e6, 4.7e6
    taus = []
    for fades in (1.0, 0.0):
        par = np.array([[E, E / 2.3, ft, 3e7, 1e8, c, 1.4, c, fades, 0.0]])            # linear softening
        st = np.zeros((1, 6))
        eps = 2 * ft / E + 0.5 * ft / 1e8                                           # halfway down the softening
        taus.append(concrete_stress(0, 0, eps, 1.0, par, st, 0.0)[1])
    sn = concrete_stress(0, 0, 2 * ft / E + 0.5 * ft / 1e8, 1.0, par, np.zeros((1, 6)), 0.0)[0]
    assert taus[1] == pytest.approx(c - sn * 1.4)
    assert 0 < taus[0] < taus[1]
    scene = load_scene(SCENES / "rc_beam.toml", ["materials.concrete.cohesion_fades=false"])
    assert scene.materials["concrete"].params["cohesion_fades"] is False


def test_index_lists_the_contradictions(tmp_path):
    out = tmp_path / "study_x"
    write_contradictions(out, [("claim | one", "ours 1", "because")])
    (out / "headline.json").write_text(json.dumps({"name": "study_x", "title": "X", "headline": "h"}))
    write_index(tmp_path, ["study_x"])
    text = (tmp_path / "README.md").read_text()
    assert "## Contradictions with the paper" in text and "| claim / one | ours 1 | because | [study_x]" in text
