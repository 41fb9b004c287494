"""Issue 16, particle side: notches, opening and reaction probes, the velocity ramp, and the crack band
from the fracture energy (dissipation G_F per unit crack area at every resolution)."""
import functools
import math

import numpy as np
import pytest
from scipy.integrate import quad

from particle.core.ramp import ramp, ramp_integral, ramp_rate
from particle.core.run import simulate
from particle.core.scene import SOFTENING, Probe, parse_scene
from particle.core.scene.schema import SceneError
from particle.pm.bonds import build_bonds
from particle.pm.lattice import build_particles
from particle.pm.model import build_model
from particle.pm.probes import ProbeSet, State
from conftest import block_scene

# --- velocity ramp ---------------------------------------------------------------------------------

@pytest.mark.verification
def test_velocity_ramp_starts_from_rest_smoothly_and_integrates_to_the_displacement():
    T = 2e-3
    assert ramp(0.0, T) == 0.0 and ramp_rate(0.0, T) == 0.0          # from rest, no acceleration jump
    assert ramp(T, T) == 1.0 and ramp_rate(T, T) == 0.0 and ramp(3 * T, T) == 1.0
    ts = np.linspace(0.0, 1.5 * T, 301)
    r = np.array([ramp(t, T) for t in ts])
    assert np.all(np.diff(r) >= 0.0)
    eps = 1e-9 * T                                                    # r and r' continuous at T
    assert abs(ramp(T - eps, T) - 1.0) < 1e-12 and abs(ramp_rate(T - eps, T)) < 1e-3 / T
    for t in (0.3 * T, T, 1.7 * T):                                   # R = int r, r' = dr/dt
        assert ramp_integral(t, T) == pytest.approx(quad(lambda s: ramp(s, T), 0.0, t, points=[T])[0], rel=1e-10)
    for t in (0.2 * T, 0.6 * T):
        h = 1e-7 * T
        assert ramp_rate(t, T) == pytest.approx((ramp(t + h, T) - ramp(t - h, T)) / (2 * h), rel=1e-6)
    assert ramp(0.5, 0.0) == 1.0 and ramp_integral(0.5, 0.0) == 0.5          # T = 0: constant velocity


# --- notches ---------------------------------------------------------------------------------------

def _elastic_plate(nx, ny, D=0.01, **extra):
    return block_scene(nx, ny, D, **extra)


@pytest.mark.verification
@pytest.mark.parametrize("boundary", ["ghost", "none"])
@pytest.mark.parametrize("beta", [1.0, 4.0])
def test_a_notch_through_a_plate_leaves_two_plates_with_outer_faces(boundary, beta):
    # the notch faces are free surfaces treated as outer faces: a plate cut in two by a notch has, in
    # each half, exactly the bonds, n0 and c of a separate plate of that size (ghost: the lost
    # neighbours are virtual particles; none: real neighbours only)
    solver = {"beta": beta, "boundary": boundary}
    cut = _elastic_plate(10, 6, solver=solver, notches={"n": {"from": [0.04, 0.0], "to": [0.04, 0.06]}})
    sc = parse_scene(cut)
    p = build_particles(sc)
    b = build_bonds(sc, p)
    left = p.x[:, 0] < 0.04
    assert not np.any(left[b.i] != left[b.j])                         # no bond crosses the notch
    for mask, nx, x0 in ((left, 4, 0.0), (~left, 6, 0.04)):
        alone = parse_scene(_elastic_plate(nx, 6, solver=solver))
        pa = build_particles(alone)
        ba = build_bonds(alone, pa)
        order = np.lexsort((p.x[mask, 0], p.x[mask, 1]))
        order_a = np.lexsort((pa.x[:, 0] + x0, pa.x[:, 1]))
        assert np.allclose(p.x[mask][order], pa.x[order_a] + [x0, 0.0])
        assert np.allclose(b.n0[mask][order], ba.n0[order_a], rtol=1e-13, atol=0)     # sums in another order
        assert np.allclose(b.c[mask][order], ba.c[order_a], rtol=1e-13, atol=0)
        assert int(np.sum(mask[b.i])) == ba.n


@pytest.mark.verification
@pytest.mark.parametrize("beta", [1.0, 4.0])
def test_mirror_images_respect_a_notch_on_the_symmetry_plane(beta):
    # half model with a mirror plane at x = 0.1 and a notch along it == the full model's left half
    notch = {"n": {"from": [0.1, 0.0], "to": [0.1, 0.03]}}
    full = parse_scene(_elastic_plate(20, 6, solver={"beta": beta}, notches=notch))
    half = parse_scene(_elastic_plate(10, 6, solver={"beta": beta}, notches=notch,
                                      symmetry={"s": {"axis": "x", "at": 0.1}}))
    pf, ph = build_particles(full), build_particles(half)
    bf, bh = build_bonds(full, pf), build_bonds(half, ph)
    left = pf.x[:, 0] < 0.1
    assert np.allclose(pf.x[left], ph.x)
    assert np.allclose(bf.n0[left], bh.n0, rtol=1e-13, atol=0) and np.allclose(bf.c[left], bh.c, rtol=1e-13, atol=0)
    # the image bonds across the notched part of the plane are gone, those above it remain
    img = bh.image
    y_mid = ph.x[bh.i[img], 1] + 0.5 * bh.r0[img] * bh.ey[img]
    assert np.all(y_mid > 0.03 - 1e-12) and img.any()
    without = build_bonds(parse_scene(_elastic_plate(10, 6, solver={"beta": beta},
                                                     symmetry={"s": {"axis": "x", "at": 0.1}})), ph)
    assert without.image.sum() > img.sum()


@pytest.mark.validation
@pytest.mark.parametrize("beta", [1.0, 4.0])
def test_a_notch_that_cuts_a_plate_in_two_carries_zero_force(beta):
    # closed form: nothing connects the halves, so the fixed bottom half stays at rest, its support
    # carries no force, and the force through the cut is zero; the same plate without the notch does
    sc = _elastic_plate(6, 8, solver={"beta": beta, "t_end": 4e-5},
                        supports={"bottom": {"kind": "pinned", "select": {"edge": "bottom"}},
                                  "top": {"kind": "pinned", "select": {"edge": "top"}, "velocity": [0.0, 0.05],
                                          "velocity_ramp": 1e-5}},
                        probes={"bottom_reaction": {"kind": "reaction", "support": "bottom", "component": "y"},
                                "top_reaction": {"kind": "reaction", "support": "top", "component": "y"},
                                "cut": {"kind": "section_force", "line": {"y": 0.04}},
                                "gap": {"kind": "opening", "between": [[0.03, 0.035], [0.03, 0.08]],
                                        "component": "y"},
                                "low_v": {"kind": "displacement", "at": [0.03, 0.025], "component": "y"}})
    notched = simulate(parse_scene({**sc, "notches": {"n": {"from": [0.0, 0.04], "to": [0.06, 0.04]}}}),
                       progress=False)
    whole = simulate(parse_scene(sc), progress=False)
    for name in ("bottom_reaction", "cut", "low_v"):
        assert np.all(notched.columns[name] == 0.0), name
    assert np.max(np.abs(whole.columns["bottom_reaction"])) > 1e3
    assert np.max(np.abs(whole.columns["cut"])) > 1e3
    # the bottom half at rest, the held top row moves by v R(t): the opening between them is v R(t)
    t = notched.t
    moved = 0.05 * np.array([ramp_integral(s, 1e-5) for s in t])
    assert np.allclose(notched.columns["gap"], moved, rtol=1e-9, atol=1e-15)


@pytest.mark.verification
def test_a_notch_that_cuts_no_bond_is_refused_by_name():
    sc = _elastic_plate(6, 6, notches={"tiny": {"from": [0.001, 0.001], "to": [0.002, 0.002]}})
    with pytest.raises(SceneError, match=r"notches\.tiny.*cuts no spring"):
        build_model(parse_scene(sc))


# --- opening and reaction probes -------------------------------------------------------------------

def _bar(**extra):
    """Steel bar 100 mm x 20 mm, D = 5 mm, held at the left end, pulled at the right end."""
    sc = block_scene(20, 4, 0.005, solver={"beta": 1.0},
                     supports={"left": {"kind": "pinned", "select": {"edge": "left"}},
                               "right": {"kind": "roller", "fix": "x", "select": {"edge": "right"},
                                         "velocity": [0.01, 0.0], "velocity_ramp": 2e-4}},
                     probes={"R_right": {"kind": "reaction", "support": "right", "component": "x"},
                             "R_left": {"kind": "reaction", "support": "left", "component": "x"},
                             "open": {"kind": "opening", "between": [[0.0225, 0.0125], [0.0725, 0.0125]], "component": "x"},
                             "open_n": {"kind": "opening", "between": [[0.0225, 0.0125], [0.0725, 0.0125]],
                                        "component": "normal"}})
    sc.update(extra)
    return sc


@pytest.mark.validation
def test_opening_and_reaction_of_a_uniformly_stretched_bar_are_the_closed_form():
    # u = eps x: the opening is eps times the distance of the particles (50 mm), the reaction of the
    # pulled end is E H b eps (beta = 1: one spring per row, A = D b, no lateral coupling), that of the
    # held end its negative; during the ramp the reaction adds m a of the held particles (a = v r')
    m = build_model(parse_scene(_bar()))
    probes = ProbeSet(m, m.scene.probes)
    eps = 1e-4
    U = np.zeros((m.particles.n, 3))
    U[:, 0] = eps * m.particles.x[:, 0]
    F = np.zeros_like(U)
    m.internal_forces(U, F)
    EA = 2e11 * 0.02 * 0.1
    for t, inertia in ((1e-3, 0.0), (5e-5, 1.0)):
        vals = dict(zip(probes.names, probes.values(probes.sample(State(t, U, U * 0, 0, 0, 0, 0)))[0]))
        mass = 7850 * 0.005 ** 2 * 0.1 * 4 * 0.01 * ramp_rate(t, 2e-4)
        assert vals["open"] == pytest.approx(eps * 0.05, rel=1e-12)
        assert vals["open_n"] == pytest.approx(eps * 0.05, rel=1e-12)
        assert vals["R_right"] == pytest.approx(EA * eps + inertia * mass, rel=1e-10)
        assert vals["R_left"] == pytest.approx(-EA * eps, rel=1e-10)
        assert inertia == 0.0 or mass > 1e-6 * EA * eps


@pytest.mark.validation
def test_reaction_of_a_bar_pulled_slowly_through_the_ramp_is_ea_u_over_l():
    # quasi-static run: the held end moves by v R(t) exactly; R = E H b u / L (L = 95 mm between the
    # end columns) within 1 % at the end, and the two ends balance
    res = simulate(parse_scene(_bar(solver={"beta": 1.0, "t_end": 1e-3},
                                    output={"history_every": 20})), progress=False)
    assert res.summary["status"] == "complete"
    u = 0.01 * ramp_integral(res.t[-1], 2e-4)
    EA = 2e11 * 0.02 * 0.1
    assert res.columns["R_right"][-1] == pytest.approx(EA * u / 0.095, rel=0.01)
    assert res.columns["R_left"][-1] == pytest.approx(-EA * u / 0.095, rel=0.01)
    assert 0.0 < res.summary["inertia_ratio"] < 1.0          # reported for every run with a moving support


@pytest.mark.verification
def test_unknown_probe_kinds_raise_and_are_refused_in_scenes():
    m = build_model(parse_scene(_bar()))
    with pytest.raises(SceneError, match=r"probes\.p\.kind"):
        ProbeSet(m, {"p": Probe("p", "strain_gauge", (0.0, 0.0), "x")})
    with pytest.raises(SceneError, match=r"probes\.p\.kind"):
        parse_scene(_bar(probes={"p": {"kind": "strain_gauge", "at": [0.0, 0.0], "component": "x"}}))
    with pytest.raises(SceneError, match=r"probes\.p\.support"):
        parse_scene(_bar(probes={"p": {"kind": "reaction", "support": "nowhere", "component": "x"}}))


# --- fracture energy -------------------------------------------------------------------------------

FT, GF, E = 2.0e6, 100.0, 2.0e10                 # Pa, J/m2, Pa; l_ch = E G_F / ft^2 = 0.5 m


def _tension(D: float, softening: str, opening: float, **extra) -> dict:
    """A 50 x 50 mm concrete plate, 10 mm thick, pulled apart by its top and bottom rows; the springs
    crossing y = 25 mm are 10 % weaker (the crack forms there at every D of 50 mm / even numbers)."""
    v = 0.02
    return {
        "materials": {"c": {"model": "concrete", "E": E, "nu": 0.2, "density": 2400.0, "tensile_strength": FT,
                            "compressive_strength": 2e7, "fracture_energy": GF, "softening": softening}},
        "bodies": {"p": {"size": [0.05, 0.05], "spacing": D, "thickness": 0.01, "material": "c"}},
        "weaken": {"mid": {"line": {"y": 0.025}, "factor": 0.9}},
        "supports": {"bottom": {"kind": "pinned", "select": {"edge": "bottom"}, "velocity": [0.0, -v / 2],
                                "velocity_ramp": 5e-4},
                     "top": {"kind": "pinned", "select": {"edge": "top"}, "velocity": [0.0, v / 2],
                             "velocity_ramp": 5e-4}},
        "probes": {"dissipated": {"kind": "energy", "component": "dissipated"},
                   "force": {"kind": "reaction", "support": "top", "component": "y"}},
        "solver": {"beta": 1.0, "t_end": opening / v + 2.5e-4, **extra},
        "output": {"history_every": 50},
    }


@functools.lru_cache(maxsize=None)
def _dissipated(D: float, softening: str) -> tuple[float, float]:
    opening = {"linear": 3.0, "exponential": 12.0, "bilinear": 6.0, "cornelissen": 6.0}[softening] * GF / (0.9 * FT)
    res = simulate(parse_scene(_tension(D, softening, opening)), progress=False)
    assert res.summary["status"] == "complete", res.summary["reason"]
    d = res.columns["dissipated"]
    return float(d[-1]), float(d[int(0.9 * (len(d) - 1))])


@pytest.mark.validation
@pytest.mark.slow
@pytest.mark.parametrize("softening", ["linear", "exponential", "bilinear", "cornelissen"])
def test_dissipation_is_the_fracture_energy_times_the_crack_area_at_three_resolutions(softening):
    # closed form: a crack through the 50 mm x 10 mm section dissipates G_F x area = 50 mJ, whatever D;
    # the exponential tail left at 12 G_F / ft of opening is exp(-12) (negligible); the bilinear (fib MC2010)
    # and Cornelissen laws close at 5 and 5.14 G_F / ft (run to 6 G_F / ft of the weak row); the paper's reading
    # (fixed softening modulus) instead grows in proportion to D (test_tension.py)
    area = 0.05 * 0.01
    for D in (0.0125, 0.00625, 0.003125):
        e, e_before = _dissipated(D, softening)
        print(f"{softening} D = {D * 1e3:g} mm: dissipated {e * 1e3:.3f} mJ (G_F A = {GF * area * 1e3:.1f} mJ)")
        assert e == pytest.approx(GF * area, rel=0.005)
        assert e - e_before < 1e-3 * e                             # the crack is open: nothing left to dissipate


@pytest.mark.verification
def test_fracture_energy_refuses_snap_back_and_conflicting_softening_inputs():
    sc = _tension(0.0125, "linear", 1e-4)
    sc["materials"]["c"]["fracture_energy"] = 0.5 * FT ** 2 * 0.0125 / E      # exactly the snap-back limit
    with pytest.raises(SceneError, match=r"materials\.c\.fracture_energy.*snap-back"):
        build_model(parse_scene(sc))
    sc["materials"]["c"].update(fracture_energy=GF, softening_modulus=1e8)
    with pytest.raises(SceneError, match=r"materials\.c\.softening_modulus.*exactly one"):
        parse_scene(sc)
    sc["materials"]["c"].update(fracture_energy=0.0, softening="exponential")
    with pytest.raises(SceneError, match=r"materials\.c\.softening"):
        parse_scene(sc)


@pytest.mark.verification
def test_crack_band_softening_slope_follows_from_the_fracture_energy():
    # beta = 1: band width D, g = G_F / D = ft^2/2 (1/E + 1/Es) (linear), ft^2/(2E) + ft^2/Es (exponential)
    D = 0.00625
    for softening, expect in (("linear", 1.0 / (2 * GF / (D * FT ** 2) - 1 / E)),
                              ("exponential", 1.0 / (GF / (D * FT ** 2) - 0.5 / E))):
        sc = _tension(D, softening, 1e-4)
        del sc["weaken"]
        m = build_model(parse_scene(sc))
        assert m.bonds.band_width == pytest.approx(D, rel=1e-12)
        assert np.allclose(m.groups[0].par[:, 4], expect, rtol=1e-12)
        assert m.groups[0].law.name == "concrete"                 # one law, the softening shape in its row
        assert np.all(m.groups[0].par[:, 9] == float(SOFTENING.index(softening)))
    # the sources' curves integrated here (x = w / w_1, resp. w / w_c): PHI = int phi dx, 1/Es = delta / ft
    chr86 = quad(lambda x: (1 + (3 * x) ** 3) * math.exp(-6.93 * x) - 28 * x * math.exp(-6.93), 0, 1)[0]
    fib = quad(lambda x: 1 - 0.8 * x if x <= 1 else 0.25 - 0.05 * x, 0, 5, points=[1])[0]
    for softening, phi in (("bilinear", fib), ("cornelissen", chr86)):
        sc = _tension(D, softening, 1e-4)
        del sc["weaken"]
        m = build_model(parse_scene(sc))
        assert np.allclose(m.groups[0].par[:, 4], 1.0 / ((GF / D - 0.5 * FT ** 2 / E) / (FT ** 2 * phi)), rtol=1e-6)
        assert np.all(m.groups[0].par[:, 9] == float(SOFTENING.index(softening)))
    m4 = build_model(parse_scene(_tension(D, "linear", 1e-4, beta=4.0)))
    # beta = 4 (paper weights): h = c_int sum_offsets w |dx| r / (2 D), c_int = 4 / n0
    assert m4.bonds.band_width > D and math.isfinite(m4.bonds.band_width)


@pytest.mark.verification
def test_mass_scaling_multiplies_the_masses_and_is_reported():
    # dt_crit = 2 / omega_max grows with sqrt(s) when every mass is multiplied by s
    from particle.pm.timestep import stable_dt
    one = build_model(parse_scene(_bar()))
    four = build_model(parse_scene(_bar(solver={"beta": 1.0, "t_end": 1e-4, "mass_scaling": 4.0})))
    assert np.allclose(four.particles.inertia, 4.0 * one.particles.inertia, rtol=1e-14)
    assert stable_dt(four)[1] == pytest.approx(2.0 * stable_dt(one)[1], rel=1e-6)
    assert four.choices["mass_scaling"] == 4.0 and one.choices["mass_scaling"] == 1.0
