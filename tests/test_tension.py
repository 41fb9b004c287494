"""T3, uniaxial tension with softening (paper §4.1): DEM and particle-method variants."""
import functools

import numpy as np
import pytest

from particle.core.run import simulate
from particle.core.scene import load_scene
from particle.pm.model import build_model
from conftest import SCENES

T3 = SCENES / "tension_plate.toml"
FT, E, ES, AREA = 0.9 * 2e6, 2e10, 1e8, 0.1 * 0.01     # weakened strength, moduli, plate section


@functools.lru_cache(maxsize=None)
def t3(D: float, *overrides: str, v: float = 1e-2, opening: float = 0.3e-3):
    """End velocity v each (10 mm/s: shown below to give the 1 mm/s curve), up to a total opening."""
    scene = load_scene(T3, [f"bodies.plate.spacing={D}", f"supports.top.velocity=[0.0, {v}]",
                            f"supports.bottom.velocity=[0.0, {-v}]", f"solver.t_end={opening / (2 * v)}",
                            "output.history_every=20", *overrides])
    res = simulate(scene, progress=False)
    assert res.summary["status"] == "complete", res.summary["reason"]
    return res


def band_energy(D: float, Es: float = ES) -> float:
    """Closed form: one row of springs of length D softens to zero, 1/2 ft eps_u D per unit area."""
    return 0.5 * FT * (FT / E + FT / Es) * D * AREA


def curve(res):
    return 2 * 1e-2 * res.t, res.columns["middle_force"]


@pytest.mark.validation
@pytest.mark.parametrize("D", [0.0125, 0.005])
def test_dem_peak_load_is_the_weakened_row_strength(D):
    # the weakened springs reach 0.9 ft first; peak load = 0.9 ft x section = 1800 N (within 3 %)
    res = t3(D, 'solver.method="dem"')
    assert res.columns["middle_force"].max() == pytest.approx(FT * AREA, rel=0.03)


@pytest.mark.validation
def test_dem_dissipated_energy_scales_with_particle_size():
    # the known pathology: the crack localises in one spring row, so G_F grows with D; each run must
    # dissipate the closed-form band energy (2 % allows the last not-quite-open springs and damping-free ringing)
    energies = {D: t3(D, 'solver.method="dem"').columns["dissipated"][-1] for D in (0.0125, 0.005)}
    for D, e in energies.items():
        assert e == pytest.approx(band_energy(D), rel=0.02)
    assert energies[0.0125] / energies[0.005] == pytest.approx(2.5, rel=0.03)


@pytest.mark.verification
def test_pm_beta2_with_eq1_is_the_dem_on_the_square_lattice():
    # eq. 1 of the paper gives the diagonals zero weight at beta = 2, and with the boundary
    # treatment c = 2d/n0 = 1, so PM and DEM springs coincide and so do the runs
    a, b = t3(0.0125), t3(0.0125, 'solver.method="dem"')
    assert np.array_equal(a.columns["middle_force"], b.columns["middle_force"])


@pytest.mark.validation
def test_crack_band_dissipation_is_independent_of_particle_size():
    # Bazant & Oh: softening slope scaled so that 1/2 ft^2 (1/E + 1/Es) h is fixed (h = 12.5 mm); within 10 %
    cb = ["materials.concrete.crack_band_length=0.0125", 'solver.method="dem"']
    e96, e600 = (t3(D, *cb, opening=0.4e-3).columns["dissipated"][-1] for D in (0.0125, 0.005))
    print(f"crack band: dissipated {e96 * 1e3:.1f} mJ (96) and {e600 * 1e3:.1f} mJ (600)")
    assert e600 == pytest.approx(e96, rel=0.10)
    assert e96 == pytest.approx(band_energy(0.0125), rel=0.02)


@pytest.mark.verification
def test_loading_rate_10mm_per_s_gives_the_1mm_per_s_curve():
    # quasi-static check: peak load, the softening branch (past 0.02 mm) and the dissipated energy agree
    # within 1 % at 1 and 10 mm/s; the grips' sudden start rings the elastic branch by a few % at 10 mm/s
    slow, fast = t3(0.0125, v=1e-3), t3(0.0125, v=1e-2)
    d_s, f_s = 2 * 1e-3 * slow.t, slow.columns["middle_force"]
    d_f, f_f = curve(fast)
    assert f_f.max() == pytest.approx(f_s.max(), rel=0.01)
    soft = d_f > 0.02e-3
    assert np.max(np.abs(np.interp(d_f[soft], d_s, f_s) - f_f[soft])) < 0.01 * f_s.max()
    assert fast.columns["dissipated"][-1] == pytest.approx(slow.columns["dissipated"][-1], rel=0.01)


@pytest.mark.stability
@pytest.mark.parametrize("D, overrides", [
    (0.005, ('solver.method="dem"',)), (0.005, ("solver.beta=4",)),
    pytest.param(0.0025, ('solver.method="dem"',), marks=pytest.mark.slow),
    pytest.param(0.0025, ("solver.beta=4",), marks=pytest.mark.slow)])
def test_after_separation_the_load_vanishes_and_kinetic_energy_stays_bounded(D, overrides):
    # full separation at 0.6 mm total opening (600 and 2400 particles): the section force must fall to
    # ~0 and stay there, and the kinetic energy released by the crack must not grow (undamped: it may
    # ring, not grow)
    res = t3(D, *overrides, opening=0.6e-3)
    d, f = curve(res)
    late = d > 0.4e-3
    assert np.all(np.isfinite(f))
    assert np.max(np.abs(f[late])) < 0.01 * f.max()
    ke = res.columns["kinetic"]
    half = len(ke) // 2
    assert ke[-len(ke) // 4:].max() <= 1.05 * ke[half:].max()


def test_elastic_scene_allocates_no_inelastic_state():
    # "simulate only the effects a scene calls for": an elastic scene has one elastic group, no state
    m = build_model(load_scene(SCENES / "steel_beam_elastic.toml"))
    assert [g.law.name for g in m.groups] == ["elastic"]
    assert all(g.st.shape[1] == 0 for g in m.groups)
    m = build_model(load_scene(T3))
    assert [g.law.name for g in m.groups] == ["concrete"] and m.groups[0].st.shape[1] == 6
