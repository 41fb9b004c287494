"""T4, the RC beam under impact (paper §4.2): composite particles, elastic check, energy balance."""
import functools

import numpy as np
import pytest

from particle.analytic.series import LayeredBeam, first_peak, midspan_response, period, timoshenko_modes
from particle.core.run import simulate
from particle.core.scene import load_scene
from conftest import SCENES

T4 = SCENES / "rc_beam.toml"


@functools.lru_cache(maxsize=None)
def t4(*overrides: str):
    res = simulate(load_scene(T4, ["output.history_every=2", *overrides]), progress=False)
    assert res.summary["status"] == "complete", res.summary["reason"]
    return res


def test_composite_particles_follow_eq_11_12_and_table_1():
    # Table 1 (composite): 2.969 g/cm3, 36.8e3 N/mm2, nu 0.163, compressive 58 N/mm2; eq. 12b gives
    # 33.7 N/mm2 in tension where the table prints 31: the scene takes 31, the formula 33.7
    c = load_scene(T4).materials["composite"]
    assert c.density == pytest.approx(2969.0, rel=2e-4)
    assert c.E == pytest.approx(36.8e9, rel=2e-3)
    assert c.nu == pytest.approx(0.163, rel=3e-3)
    assert c.params["compressive_yield"] == pytest.approx(58.3e6, rel=1e-3)
    assert c.params["tensile_yield"] == 31e6
    raw = load_scene(T4).raw
    del raw["materials"]["composite"]["tensile_yield"]
    from particle.core.scene import parse_scene
    assert parse_scene(raw).materials["composite"].params["tensile_yield"] == pytest.approx(33.7e6, rel=1e-3)


@pytest.mark.validation
def test_elastic_rc_beam_against_the_transformed_section_series():
    # Timoshenko series of the layered (transformed) section, EI and mass per length with the bars;
    # span between the end particle centres, 2 (1.0 - D/2) = 1.98 m, support at the end particle as the
    # series assumes; shear stiffness kappa G_eff A with the lattice's G_eff = shear_factor G / 2,
    # i.e. the beam the lattice converges to. Tolerance: 3 % on peak and period.
    scene = load_scene(T4)
    res = t4("solver.elastic=true", "supports.end.select={point=[0.0, 0.0]}", "output.history_every=1")
    layers = tuple((b.origin[1], b.origin[1] + b.size[1], scene.materials[b.material].E,
                    scene.materials[b.material].nu, scene.materials[b.material].density) for b in scene.bodies.values())
    beam = LayeredBeam(L=1.98, h=0.24, b=0.15, E=0.0, nu=0.0, rho=0.0, layers=layers,
                       shear_scale=scene.solver.shear_factor / 2)
    t = np.linspace(0, 0.03, 30001)
    ref = midspan_response(timoshenko_modes(beam), t, [0, 2.5e-3, 5e-3], [0, 1e5, 0])
    y = -res.columns["load_point_v"]
    pk, T = first_peak(res.t, y)[0], period(res.t, y, 5e-3)
    pk_ref, T_ref = first_peak(t, ref)[0], period(t, ref, 5e-3)
    print(f"RC elastic: peak {pk * 1e3:.3f} mm vs {pk_ref * 1e3:.3f} ({pk / pk_ref - 1:+.2%}), "
          f"period {T * 1e3:.2f} vs {T_ref * 1e3:.2f} ms ({T / T_ref - 1:+.2%})")
    assert abs(pk / pk_ref - 1) < 0.03
    assert abs(T / T_ref - 1) < 0.03


@pytest.mark.verification
def test_below_cracking_and_yield_the_inelastic_run_equals_the_elastic_run():
    # P scaled to 2 %: elastic stresses stay below 1 N/mm2 everywhere (f_t = 3), so no spring leaves
    # its elastic branch and the two runs agree to round-off of the secant form (1e-9 of the peak)
    low = "loads.impact.force=1000.0"
    a, b = t4(low), t4(low, "solver.elastic=true")
    ya, yb = a.columns["load_point_v"], b.columns["load_point_v"]
    assert np.max(np.abs(ya - yb)) <= 1e-9 * np.max(np.abs(yb))
    assert a.columns["dissipated"][-1] == 0.0


@pytest.mark.verification
def test_rc_energy_balance_with_plastic_and_fracture_dissipation():
    # KE + SE + D = W within 2 % (D: steel and composite plasticity, concrete cracking, sliding)
    res = t4()
    assert res.summary["energy"]["max_rel_error"] < 0.02
    assert res.columns["dissipated"][-1] > 0
    assert np.all(np.diff(res.columns["dissipated"]) >= -1e-9 * res.columns["dissipated"][-1])
