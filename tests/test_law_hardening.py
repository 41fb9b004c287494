"""The steel law with linear isotropic hardening and Cowper-Symonds rate dependence, in the particle
springs and the FEM's J2, against the closed form of a bar under constant strain rate; a wrong law
(hardening off, q or D wrong) fails the same check. Also: the registry refuses an unknown law by name."""
import math

import numpy as np
import pytest

from particle.core.scene import load_scene
from particle.pm import kernels
from particle.pm.laws import LAWS, UnknownLaw, get, law_of
from reference_fem.plasticity import j2_hardening
from conftest import SCENES

E, NU, SY, H, D, Q = 2.0e11, 0.3, 3.0e8, 2.0e9, 40.4, 5.0
G = E / (2 * (1 + NU))
RATE = 100.0                          # 1/s
TOL = 1e-9                            # the exact discrete solution of a constant-rate path: round-off


def closed_form(eps, K, y0, Hk, R):
    """Monotone loading at constant rate: K eps up to the yield y0 R, then R (y0 + Hk eps) / (1 + R Hk / K)
    (from s = R (y0 + Hk e_p), e_p = eps - s / K)."""
    return np.where(K * eps <= y0 * R, K * eps, R * (y0 + Hk * eps) / (1.0 + R * Hk / K))


def spring_curve(row, component: int, rate: float, dt: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Strain and stress of one spring of the hardening law driven at a constant rate (component 0 =
    normal strain, 1 = shear strain)."""
    law = get("elastoplastic_hardening")
    par, st = np.array([row], float), np.zeros((1, law.n_state))
    x = rate * dt * np.arange(1, n + 1)
    out = np.array([law.stress(0, 0, (v if component == 0 else 0.0), (v if component == 1 else 0.0), par, st, dt)
                    [component] for v in x])
    return x, out


def _row(h=H, d=D, q=Q):
    return [E, G, SY, SY, SY / math.sqrt(3.0), h, h / 3.0, d, 1.0 / q if q else 0.0]


def _pm_error(row, component, rate, hk_true, q_true=Q, d_true=D, rated=True):
    dt = 2e-6
    x, s = spring_curve(row, component, rate, dt, 400)
    K, y0, scale = (E, SY, 1.0) if component == 0 else (G, SY / math.sqrt(3.0), 1.0 / math.sqrt(3.0))
    R = 1.0 + (rate * scale / d_true) ** (1.0 / q_true) if rated else 1.0
    ref = closed_form(x, K, y0, hk_true, R)
    return np.max(np.abs(s - ref)) / np.max(np.abs(ref))


@pytest.mark.validation
@pytest.mark.parametrize("component", [0, 1])
def test_pm_spring_under_constant_strain_rate_matches_the_closed_form_and_a_wrong_law_does_not(component):
    hk = H if component == 0 else H / 3.0
    assert _pm_error(_row(q=0.0), component, RATE, hk, rated=False) < TOL                 # hardening only
    assert _pm_error(_row(), component, RATE, hk) < TOL                                    # hardening and rate
    assert _pm_error(_row(h=0.0), component, RATE, 0.0) < TOL                              # rate only
    for wrong in (_row(h=0.0), _row(q=4.0), _row(d=2 * D), _row(q=0.0)):                  # mutations
        assert _pm_error(wrong, component, RATE, hk) > 1e-3


def fem_bar(h, d, q, rate, dt, n):
    """Uniaxial stress in plane stress (sigma_yy = sigma_xy = 0) at a constant strain rate along x:
    eps_yy found by the secant method at every step; returns eps_xx and sigma_xx."""
    eps_p, ebar = np.zeros((1, 3)), np.zeros(1)
    inv_q = 1.0 / q if q else 0.0
    eyy, x_out, s_out = 0.0, [], []
    for k in range(1, n + 1):
        exx = rate * dt * k

        def syy(e):
            return j2_hardening(np.array([[exx, e, 0.0]]), eps_p, ebar, E, NU, SY, h, d, inv_q, dt)[0][0, 1]
        a, b = eyy, eyy - 1e-6
        fa, fb = syy(a), syy(b)
        for _ in range(60):
            if fb == fa or abs(fb) <= 1e-10 * SY:
                break
            a, b, fa = b, b - fb * (b - a) / (fb - fa), fb
            fb = syy(b)
        eyy = b
        sig, eps_p, de, _ = j2_hardening(np.array([[exx, eyy, 0.0]]), eps_p, ebar, E, NU, SY, h, d, inv_q, dt)
        ebar = ebar + de
        x_out.append(exx)
        s_out.append(sig[0, 0])
    return np.array(x_out), np.array(s_out)


@pytest.mark.validation
def test_fem_j2_hardening_bar_matches_the_closed_form_and_without_hardening_does_not():
    x, s = fem_bar(H, D, 0.0, RATE, 4e-6, 50)
    ref = closed_form(x, E, SY, H, 1.0)
    assert np.max(np.abs(s - ref)) / SY < 1e-8
    _, wrong = fem_bar(0.0, D, 0.0, RATE, 4e-6, 50)
    assert np.max(np.abs(wrong - ref)) / SY > 1e-3


@pytest.mark.validation
def test_fem_j2_cowper_symonds_bar_reaches_the_closed_form_overstress_and_a_wrong_q_or_D_does_not():
    # perfectly plastic with rate dependence: the stress settles at sy (1 + (rate / D)^(1/q)) once the
    # plastic strain rate equals the imposed one (backward Euler: the discrete fixed point is exact)
    steady = SY * (1.0 + (RATE / D) ** (1.0 / Q))
    errors = {}
    for name, d, q in (("right", D, Q), ("q wrong", D, 4.0), ("D wrong", 2 * D, Q)):
        x, s = fem_bar(0.0, d, q, RATE, 4e-6, 50)
        errors[name] = abs(s[-1] - steady) / steady
    assert x[-1] > 5 * SY * 1.3 / E and errors["right"] < 1e-8
    assert errors["q wrong"] > 1e-3 and errors["D wrong"] > 1e-3


def test_an_unregistered_law_is_refused_by_name_before_compiling():
    with pytest.raises(UnknownLaw, match="'viscous_goo' is not registered; registered: .*elastoplastic_hardening"):
        kernels.bond_kernel("viscous_goo")


def test_the_hardening_law_is_selected_only_when_a_scene_asks_for_it():
    plain = load_scene(SCENES / "steel_beam_plastic.toml")
    assert law_of(plain.materials["steel"]).name == "elastoplastic"
    for extra in (["materials.steel.hardening_modulus=2e9"], ['materials.steel.rate={kind="cowper_symonds"}']):
        m = load_scene(SCENES / "steel_beam_plastic.toml", extra).materials["steel"]
        assert law_of(m).name == "elastoplastic_hardening"
    m = load_scene(SCENES / "steel_beam_plastic.toml", ['materials.steel.rate={kind="cowper_symonds"}']).materials["steel"]
    assert (m.params["rate_D"], m.params["rate_q"]) == (40.4, 5.0)
    assert set(LAWS) >= {"elastic", "elastoplastic", "composite", "concrete"}


@pytest.mark.parametrize("override, field", [
    ("materials.steel.hardening_modulus=-1e9", "materials.steel.hardening_modulus"),
    ('materials.steel.rate={kind="johnson_cook"}', "materials.steel.rate.kind"),
    ('materials.steel.rate={kind="cowper_symonds", q=0}', "materials.steel.rate.q"),
    ('materials.steel.rate={kind="cowper_symonds", D=-4}', "materials.steel.rate.D"),
    ('materials.steel.rate={kind="cowper_symonds", C=4}', "materials.steel.rate"),
    ("materials.steel.rate=3", "materials.steel.rate"),
])
def test_bad_hardening_and_rate_fields_are_refused_by_name(override, field):
    from particle.core.scene.schema import SceneError
    with pytest.raises(SceneError) as exc:
        load_scene(SCENES / "steel_beam_plastic.toml", [override])
    assert exc.value.field.startswith(field)


RATE_SCENE = ["bodies.beam.spacing=0.04", "materials.steel.hardening_modulus=2e9",
              'materials.steel.rate={kind="cowper_symonds"}']


@pytest.mark.verification
def test_rate_law_compiled_steps_equal_the_python_step_loop_and_the_energy_balance_closes(monkeypatch):
    # the rate reads dt: the compiled runs of steps and the Python step (dt through internal_forces) agree bit
    # for bit; the dissipation booked per spring keeps KE + SE + D - W small while the beam yields
    from particle.core.run import simulate
    from particle.pm import integrate
    scene = load_scene(SCENES / "steel_beam_plastic.toml", [*RATE_SCENE, "solver.t_end=0.01"])
    fast = simulate(scene, progress=False)
    monkeypatch.setattr(integrate.Stepper, "steps", lambda self, n: [self.step(False) for _ in range(n)])
    plain = simulate(scene, progress=False)
    for name in plain.columns:
        assert np.array_equal(fast.columns[name], plain.columns[name]), name
    s = fast.summary
    assert s["counts"]["laws"] == {"elastoplastic_hardening": s["counts"]["bonds"]}
    assert s["energy"]["dissipated"] > 0.1 * s["energy"]["external"] and s["energy"]["max_rel_error"] < 5e-3


def test_a_composite_refuses_a_steel_with_hardening_by_name():
    from particle.core.scene.schema import SceneError
    with pytest.raises(SceneError) as exc:
        load_scene(SCENES / "rc_beam.toml", ["materials.rebar.hardening_modulus=2e9"])
    assert exc.value.field == "materials.rebar.hardening_modulus" and "composite" in str(exc.value)
