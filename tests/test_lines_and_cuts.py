"""Lines and cuts: one half-open rule for the bonds a section, weaken line or notch cuts (a line that cuts
no bond is refused by name), and an opened cut of factor 0 carries no shear."""
from __future__ import annotations

import tomllib

import numpy as np
import pytest

from particle.core.run import simulate
from particle.core.scene import SceneError, load_scene, parse_scene
from particle.pm.model import build_model
from particle.pm.probes import ProbeSet, _terms
from conftest import SCENES, T1

PLATE = SCENES / "tension_plate.toml"

# --- lines cut the bonds that cross them (one half-open rule) ----------------------------------------

def section_terms(scene, name="quarter_moment_section") -> list:
    """The probe's (source, bond, weight) terms."""
    model = build_model(scene)
    return [(src, int(i), float(w)) for src, idx, ws in _terms(model, scene.probes[name]) for i, w in zip(idx, ws)]


@pytest.mark.verification
def test_section_line_through_particle_centres_cuts_the_bonds_before_it():
    """x = 0.81 runs through a column of centres (D = 20 mm): it cuts the bonds from the column before
    (the section at the face x = 0.80), exactly as the line x = 0.80 does; before, it read 0."""
    at_centre = load_scene(T1, ["probes.quarter_moment_section.line={x=0.81}"])
    at_face = load_scene(T1, ["probes.quarter_moment_section.line={x=0.80}"])
    a, b = section_terms(at_centre), section_terms(at_face)
    assert len(a) == 2 * 10 and a == b          # 10 rows of horizontal bonds, sn and tau terms each


@pytest.mark.verification
def test_weaken_line_through_centres_weakens_the_crossing_springs():
    """Tension plate (D = 5 mm): y = 0.0775 runs through a row of centres; it weakens the springs from
    the row below, the same ones as y = 0.075 (before: none, without a message)."""
    pars = []
    for y in (0.075, 0.0775):
        model = build_model(load_scene(PLATE, [f"weaken.middle.line={{y={y}}}", "weaken.middle.factor=0.5"]))
        pars.append(np.concatenate([g.bond_par()[:, 2] for g in model.groups]))
    full = build_model(load_scene(PLATE, ["weaken.middle.factor=1.0"]))
    ft = np.concatenate([g.bond_par()[:, 2] for g in full.groups])
    assert np.array_equal(pars[0], pars[1])
    assert np.count_nonzero(pars[1] < ft) == 20      # 20 columns of vertical springs


@pytest.mark.parametrize("override, field", [
    ("probes.quarter_moment_section.line={x=0.0}", "probes.quarter_moment_section.line.x"),
    ("probes.quarter_moment_section.line={x=0.01}", "probes.quarter_moment_section.line.x"),
    ("probes.quarter_moment_section.line={y=0.0}", "probes.quarter_moment_section.line.y")])
def test_line_that_cuts_no_bond_is_refused_with_the_nearest_valid_lines(override, field):
    scene = load_scene(T1, [override])
    with pytest.raises(SceneError) as exc:
        ProbeSet(build_model(scene), scene.probes)
    assert exc.value.field == field and "nearest positions that do: 0.03" in str(exc.value)


def test_weaken_line_that_cuts_no_bond_is_refused():
    scene = load_scene(PLATE, ["weaken.middle.line={y=0.0025}"])      # the centres of the bottom row
    with pytest.raises(SceneError, match="nearest positions that do: 0.0075") as exc:
        build_model(scene)
    assert exc.value.field == "weaken.middle.line.y"


@pytest.mark.validation
@pytest.mark.slow
def test_quarter_span_shear_section_against_the_fem(tmp_path):
    """T1 to 2 ms: the PM section force through the centre column x = 0.81 (cut at the face 0.80) and on
    the face 0.82, against the FEM (quad2, h = 20 mm) section on the element boundaries 0.80 and 0.82.
    Measured: PM 78.3 / 87.4 kN, FEM 79.7 / 88.2 kN (-1.8 %, -0.9 %). Before, the PM line at 0.81
    read 0."""
    def peak(line, solver):
        scene = load_scene(T1, [f"probes.quarter_moment_section.line={{x={line}}}", "solver.t_end=0.002",
                                "output.frames_every=0", f'solver.method="{solver}"'])
        res = simulate(scene, None, progress=False)
        return np.max(np.abs(res.columns["quarter_moment_section"]))
    for pm_line, fem_line in ((0.81, 0.80), (0.82, 0.82)):
        pm, fem = peak(pm_line, "pm"), peak(fem_line, "fem")
        assert abs(pm / fem - 1) < 0.03, (pm_line, pm, fem)


# --- an opened cut of factor 0 carries no shear ---------------------------------------------------

@pytest.mark.validation
def test_cut_of_factor_zero_carries_no_shear_at_zero_normal_force():
    """Mohr-Coulomb with cohesion 0 and sigma = 0: |tau| <= 0. The rc_beam concrete, a weaken line of
    factor 0: open the cut in tension, then slide it at zero opening. Before: c = 0/0 = NaN, the limit
    never tripped and the cut sheared elastically (535 N before the fix)."""
    raw = tomllib.loads(PLATE.read_text())
    raw["weaken"]["middle"]["factor"] = 0.0
    model = build_model(parse_scene(raw))
    x = model.particles.x
    above = x[:, 1] > 0.075
    for ux, uy in ((0.0, 1e-4), (1e-4, 0.0)):           # open 0.1 mm, then close and slide 0.1 mm
        U = np.zeros((model.particles.n, 3))
        U[above, 0], U[above, 1] = ux, uy
        F = np.zeros_like(U)
        model.internal_forces(U, F)
    for g in model.groups:
        y_i = x[g.arrays["i"], 1]
        y_j = y_i + g.arrays["r0"] * g.arrays["ey"]
        cut = (np.minimum(y_i, y_j) < 0.075) & (np.maximum(y_i, y_j) > 0.075)
        assert cut.any()
        assert np.all(np.isfinite(g.par)) and np.all(np.isfinite(g.tau))
        assert np.all(g.tau[cut] == 0.0) and np.all(g.sn[cut] == 0.0)
