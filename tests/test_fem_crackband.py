"""FEM crack band (reference_fem/damage.py): fracture energy per crack area, snap-back refusal, the
paper's local softening-modulus reading."""
from __future__ import annotations

import numpy as np
import pytest

from particle.core.scene import Material, SceneError, parse_scene
from reference_fem import damage
from reference_fem.plasticity import elastic_matrix
from reference_fem.solve import build_model, simulate

E, FT, GF = 30e9, 3e6, 25.0             # 2 E G_F / ft^2 = 0.17 m, far above every element here
W, L, B = 0.04, 0.08, 0.01              # bar width, length, thickness [m]


def concrete(ft: float, softening: str = "linear", nu: float = 0.0, **extra) -> dict:
    law = extra or {"fracture_energy": GF}
    return {"model": "concrete", "E": E, "nu": nu, "density": 2400.0, "tensile_strength": ft,
            "compressive_strength": 40e6, **law, **({"softening": softening} if "fracture_energy" in law else {})}


def bar(D: float, softening: str = "linear", element: str = "quad1", v: float = 0.05, opening: float = 2.6 * GF / FT,
        **law) -> dict:
    """A bar pulled along y: bottom on rollers (one corner pinned), top rollers moving at v (ramped). The bottom
    row of elements (one element, h = D, tall) is 20 % weaker, so the crack forms there and only there."""
    return {"materials": {"c": concrete(FT, softening, **law), "weak": concrete(0.8 * FT, softening, **law)},
            "bodies": {"band": {"origin": [0, 0], "size": [W, D], "spacing": D, "thickness": B, "material": "weak"},
                       "rest": {"origin": [0, D], "size": [W, L - D], "spacing": D, "thickness": B, "material": "c"}},
            "supports": {"bottom": {"kind": "roller", "fix": "y", "select": {"edge": "bottom"}},
                         "corner": {"kind": "pinned", "select": {"point": [0.0, 0.0]}},
                         "top": {"kind": "roller", "fix": "y", "select": {"edge": "top"}, "velocity": [0.0, v],
                                 "velocity_ramp": 2e-4}},
            "probes": {"force": {"kind": "reaction", "support": "top", "component": "y"}},
            "solver": {"method": "fem", "fem_element": element, "t_end": opening / v + 2e-4},
            "output": {"history_every": 5}}


@pytest.mark.validation
@pytest.mark.slow
@pytest.mark.parametrize("softening, element, v, opening, sizes", [
    ("linear", "quad1", 0.02, 2.6 * GF / FT, (0.02, 0.01, 0.005)),   # full opening 2 G_F / (0.8 ft) = 2.5 G_F / ft
    ("exponential", "quad1", 0.05, 13.0 * GF / FT, (0.02, 0.01, 0.005)),  # stress left: exp(-13 * 0.8) = 3e-5 ft
    ("bilinear", "quad1", 0.02, 7.0 * GF / FT, (0.02, 0.01, 0.005)),    # closes at 5 G_F / (0.8 ft) = 6.25 G_F / ft
    ("cornelissen", "quad1", 0.02, 7.0 * GF / FT, (0.02, 0.01, 0.005)),  # closes at 5.14 G_F / (0.8 ft) = 6.4 G_F / ft
])
def test_dissipation_is_fracture_energy_times_crack_area_at_three_mesh_sizes(softening, element, v, opening, sizes):
    ratios = []
    for D in sizes:
        t, c, _, s = simulate(parse_scene(bar(D, softening, element, v, opening)), progress=False)
        assert s["status"] == "complete"
        assert s["energy"]["max_rel_error"] < 1e-2
        # the crack forms in the weak row: the force reaches its strength, and stays below the rest's
        # (the exponential law's steep first softening rings the bar: up to +16 % measured at v = 0.05 m/s)
        assert 0.98 * 0.8 * FT * W * B < c["force"].max() < FT * W * B
        ratios.append(s["energy"]["dissipated"] / (GF * W * B))
    # G_F x crack area at every element size h = D (without the band, 1/2 ft ef h would halve with h).
    # 1e-3: the run stops with the exponential tail (measured 1.6e-4 of G_F) left; linear: measured < 1e-6
    np.testing.assert_allclose(ratios, 1.0, rtol=1e-3)


@pytest.mark.validation
def test_quadratic_elements_dissipate_the_fracture_energy_at_three_mesh_sizes():
    # Q2: the strain is not uniform inside the element once the band softens (it is quadratic in u); the
    # damage follows the band-averaged strain (lines of points across the band), so the band opens by
    # kappa h as its law assumes. Measured 1.0004 / 1.0002 / 1.00007 G_F A at h = 20 / 10 / 5 mm (0.976 at
    # 20 mm when the most stressed point drove the element); the excess is Y's variation over the points
    # (sum w Y >= the mean's Y)
    for D in (0.02, 0.01, 0.005):
        t, c, _, s = simulate(parse_scene(bar(D, "linear", "quad2", 0.02, 2.6 * GF / FT)), progress=False)
        assert s["energy"]["max_rel_error"] < 1e-2
        assert s["energy"]["dissipated"] / (GF * W * B) == pytest.approx(1.0, abs=2e-3)


@pytest.mark.validation
@pytest.mark.slow
def test_one_point_law_integrates_to_the_band_energy():
    # uniaxial stress path to twice the failure strain, small steps: the integral of Y dd is g = G_F / h
    D = elastic_matrix(E, 0.2, 2)
    curves = {"linear": lambda x: np.maximum(1.0 - x, 0.0), "exponential": lambda x: np.exp(-x),   # the sources
              "bilinear": lambda x: np.where(x <= 1, 1 - 0.8 * x, np.maximum(0.25 - 0.05 * x, 0.0)),
              "cornelissen": lambda x: np.where(x < 1, (1 + (3 * x) ** 3) * np.exp(-6.93 * x)
                                                - 28 * x * np.exp(-6.93), 0.0)}
    for softening, end in (("linear", 2.0), ("exponential", 60.0), ("bilinear", 6.0), ("cornelissen", 1.5)):
        mat = Material("c", "concrete", E, 0.2, 2400.0, {"tensile_strength": FT, "fracture_energy": GF}, softening)
        law = damage.softening(mat, 0.01)
        kappa, total, prev = np.zeros(1), 0.0, np.zeros((1, 3))
        path = np.linspace(0.0, law.e0 + end * law.delta, 4001)[1:]
        got = []
        for e in path:
            eps = np.array([[-0.2 * e, e, 0.0]])
            sig, kappa, d, dd = damage.update(eps, prev, D, np.ones(1), kappa, law, damage.band_lines(np.zeros((1, 2))))
            total, prev = total + dd, eps
            got.append(sig[0, 1])
        # the stress follows the uniaxial softening curve
        soft = FT * curves[softening](np.maximum(path - law.e0, 0.0) / law.delta)
        np.testing.assert_allclose(got, np.where(path <= law.e0, E * path, soft), rtol=1e-9, atol=1e-9 * FT)
        # O(1/steps) from the step-wise Y: 4000 steps, 1e-3
        assert total == pytest.approx(GF / 0.01, rel=1e-3)


def test_snap_back_is_refused_by_name():
    small = bar(0.02, fracture_energy=1.0)           # 2 E G_F / ft^2 = 6.7 mm < h = 20 mm
    with pytest.raises(SceneError) as err:
        build_model(parse_scene(small))
    assert err.value.field in ("materials.c.fracture_energy", "materials.weak.fracture_energy")
    assert "snap-back" in str(err.value)
    build_model(parse_scene(bar(0.005, fracture_energy=1.0)))         # h = 5 mm < 6.7 mm: accepted


@pytest.mark.validation
@pytest.mark.slow
def test_softening_modulus_reading_is_local_and_mesh_dependent():
    # the paper's reading: slope Es in strain at every element, energy per crack area 1/2 ft ef h
    Es = 1e8
    ratios = []
    for D in (0.02, 0.01):
        sc = parse_scene(bar(D, v=0.2, softening_modulus=Es, opening=1.2 * (FT / E + FT / Es) * D))
        s = simulate(sc, progress=False)[3]
        ratios.append(s["energy"]["dissipated"] / (0.5 * FT * 0.8 * (0.8 * FT / E + 0.8 * FT / Es) * D * W * B))
    np.testing.assert_allclose(ratios, 1.0, rtol=1e-2)


@pytest.mark.validation
def test_crack_band_length_reading_regularises_the_softening_modulus_law():
    # softening_modulus over a band of width L_b: G = ft^2 (1/E + 1/Es) L_b / 2, then scaled to each element
    mat = Material("c", "concrete", E, 0.2, 2400.0, {"tensile_strength": FT, "softening_modulus": 1e9,
                                                     "crack_band_length": 0.01}, "linear")
    G = 0.5 * FT * FT * (1.0 / E + 1.0 / 1e9) * 0.01
    assert damage.fracture_energy(mat) == (pytest.approx(G, rel=1e-12), True)
    for h in (0.005, 0.01, 0.02):
        law = damage.softening(mat, h)
        assert 0.5 * FT * law.ef * h == pytest.approx(G, rel=1e-12)
    assert damage.softening(mat, 0.01).ef == pytest.approx(FT / E + FT / 1e9, rel=1e-12)   # h = L_b: the law itself


@pytest.mark.verification
def test_band_strain_averages_across_the_band_line_by_line():
    # one element, 3 x 3 Gauss points: sbar_n = 1 + 0.3 a + 0.2 b (a across the band, b along the crack): the
    # mean across the band (weights 5/9, 8/9, 5/9) removes the a term; each point gets its line's 1 + 0.2 b
    g, gw = np.polynomial.legendre.leggauss(3)
    x, y = (c.ravel() for c in np.meshgrid(g, g, indexing="ij"))
    qp0, w = np.column_stack([x, y]), np.outer(gw, gw).ravel()
    lines = damage.band_lines(qp0)
    for normal, (a, b) in ((0, (x, y)), (1, (y, x))):
        s = np.zeros((9, 3))
        s[:, normal] = 1.0 + 0.3 * a + 0.2 * b
        e = damage.band_strain(s, w[None, :], lines, np.zeros((0, 2), int), 1.0)
        np.testing.assert_allclose(e[0], 1.0 + 0.2 * b, rtol=1e-12)


def _gradient_band_energy() -> float:
    """One Q2 element (3 x 3 Gauss points, h = 10 mm), a crack band with normal y whose strain varies along
    the crack: uniaxial stress sbar_yy = E e (1 + 0.3 b) at the points' along-coordinate b in [-1, 1], e
    ramped past full softening of every line in 4000 steps. Returns the dissipation over G_F h (per unit
    thickness: the crack is h long)."""
    mat = Material("c", "concrete", E, 0.2, 2400.0, {"tensile_strength": FT, "fracture_energy": GF}, "linear")
    h = 0.01
    law = damage.softening(mat, h)
    g, gw = np.polynomial.legendre.leggauss(3)
    b, a = (c.ravel() for c in np.meshgrid(g, g, indexing="ij"))          # b along x, a across (y)
    w = np.outer(gw, gw).ravel() * (h / 2) ** 2
    lines = damage.band_lines(np.column_stack([b, a]))
    D = elastic_matrix(E, 0.2, 2)
    kappa, total, prev = np.zeros((1, 9)), 0.0, np.zeros((9, 3))
    for e in np.linspace(0.0, 1.5 * law.ef / 0.7, 4001)[1:]:
        ey = e * (1.0 + 0.3 * b)
        eps = np.column_stack([-0.2 * ey, ey, np.zeros(9)])
        _, kappa, _, dd = damage.update(eps, prev, D, w, kappa, law, lines)
        total, prev = total + dd, eps
    return total / (GF * h)


@pytest.mark.verification
def test_a_band_softens_line_by_line_along_the_crack_and_dissipates_the_fracture_energy(monkeypatch):
    # each line across the band softens by its own opening: G_F per crack area under a strain gradient along
    # the crack (measured 1 - 2.3e-7); the mutation, one kappa per element driven by its most stressed line
    # (the formulation before), damages the less stressed lines by an opening they do not have: they dissipate
    # r^2 of their share (r their strain over the most stressed line's), 0.678 measured in all
    assert _gradient_band_energy() == pytest.approx(1.0, rel=1e-5)
    per_line = damage.band_strain
    monkeypatch.setattr(damage, "band_strain", lambda *a: np.broadcast_to(
        per_line(*a).max(axis=1, keepdims=True), a[1].shape).copy())
    assert _gradient_band_energy() < 0.9
