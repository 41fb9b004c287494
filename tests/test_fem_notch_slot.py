"""A notch in the FEM crack band (reference_fem/notches.slot): where concrete softens in a regularised band,
the notch is a slot of the two elements either side of its line (void: no stress, no mass), the band beyond
its tip starts from the slot's flat bottom, nothing beside the notch softens, and the band still dissipates
G_F per crack area; elsewhere the notch stays a zero-width cut."""
from __future__ import annotations

import numpy as np
import pytest

from particle.core.scene import load_scene, parse_scene
from reference_fem import compiled, damage, notches, operators, solve
from reference_fem.plasticity import voigt_product
from reference_fem.probes import probe_map
from conftest import ROOT
from test_fem_crackband import B, FT, GF, L, W, bar, concrete

B4 = ROOT / "studies" / "scenes" / "notched_beam_b4.toml"
H = 0.00625                              # m: the coarse B4 mesh (Q1 28 x 8 elements)
COARSE = ['solver.method="fem"', 'solver.fem_element="quad1"', f"bodies.beam.spacing={H}",
          'materials.concrete.softening="linear"', "output.frames_dt=0.0"]


UPDATE = damage.update                   # the crack band's step, wrapped by _per_element_dissipation


def _centroids(fm) -> np.ndarray:
    return fm.nodes[fm.conn, :2].mean(axis=1)


@pytest.mark.verification
@pytest.mark.parametrize("notch, across, along", [
    ({"from": [0.0875, 0.0], "to": [0.0875, 0.025]}, (0, 0.0875), (1, 0.0, 0.025)),          # B4: from the bottom
    ({"from": [0.05, 0.0], "to": [0.05, 0.03125]}, (0, 0.05), (1, 0.0, 0.03125)),            # off-centre, deeper
    ({"from": [0.0875, 0.05], "to": [0.0875, 0.025]}, (0, 0.0875), (1, 0.025, 0.05)),        # from the top
    ({"from": [0.0, 0.025], "to": [0.05, 0.025]}, (1, 0.025), (0, 0.0, 0.05)),               # from the left, along x
])
def test_the_slot_is_the_two_elements_beside_the_notch_and_holds_no_mass_no_stress(notch, across, along):
    scene = load_scene(B4, COARSE + [f"notches.midspan={{from={notch['from']}, to={notch['to']}}}"])
    model = solve.build_model(scene)
    fm = model.fm
    c = _centroids(fm)
    a, at = across
    b, lo, hi = along
    expect = (np.abs(np.abs(c[:, a] - at) - H / 2) < 1e-9) & (c[:, b] > lo) & (c[:, b] < hi)
    assert np.array_equal(~fm.solid, expect) and expect.sum() == 2 * round((hi - lo) / H)
    # no mass on the slot: the beam's mass less the slot's 2 h x depth
    rho, t = scene.materials["concrete"].density, scene.thickness
    assert model.m[::2].sum() == pytest.approx(rho * t * (0.175 * 0.05 - 2 * H * (hi - lo)), rel=1e-10)
    # no stiffness, no group: the slot's points are in no material group, its own nodes held at rest
    void_qp = np.repeat(~fm.solid, fm.n_qp)
    assert not any(np.isin(np.arange(len(model.w))[g.qps], np.flatnonzero(void_qp)).any() for g in model.groups)
    own = np.repeat(~fm.solid_nodes, fm.dim)
    assert own.any() and model.fixed[own].all() and (model.minv[own] == 0).all()
    # the band beyond the tip starts at the slot's bottom: its pairs straddle the line, each pair side by side
    g = next(g for g in model.groups if g.kind == "damage")
    elements = np.flatnonzero(fm.solid)
    pc = c[elements[g.pairs]]
    assert len(g.pairs) and np.allclose(np.abs(pc[:, :, a] - at), H / 2) and np.allclose(pc[:, 0, b], pc[:, 1, b])


@pytest.mark.verification
def test_probes_and_supports_pick_material_nodes_and_the_elastic_notch_stays_a_cut():
    # a displacement probe on the slot's line at the mouth reads the slot's faces (mean of the two nearest
    # material nodes), not the slot's own nodes; without the crack band the notch is the zero-width cut
    over = COARSE + ["probes.mouth={kind='displacement', at=[0.0875, 0.0], component='x'}"]
    scene = load_scene(B4, over)
    model = solve.build_model(scene)
    fm = model.fm
    tol = 1e-9 * 0.175
    pm = probe_map(fm, scene.probes, model.B, model.w, operators.element_gradients(fm), tol, model.supports)
    row = pm.P[pm.names.index("mouth")].toarray().ravel()[:fm.n_dofs]
    nodes = np.flatnonzero(row[0::2])
    assert fm.solid_nodes[nodes].all()
    np.testing.assert_allclose(np.sort(fm.nodes[nodes, 0]), [0.0875 - H, 0.0875 + H])
    for held in model.supports.values():
        assert all(fm.solid_nodes[d // fm.dim].all() for d in held.values())
    for elastic in (load_scene(B4, over + ["solver.elastic=true"]),
                    load_scene(B4, over + ["materials.concrete.fracture_energy=0.0",
                                           "materials.concrete.softening_modulus=1e9"])):
        assert solve.build_model(elastic).fm.void is None          # the elastic and the local law: the cut


def _per_element_dissipation(scene, monkeypatch) -> tuple[np.ndarray, np.ndarray, dict]:
    """(dissipation per element of the crack-band group [J], True on the elements of the notch-tip band,
    the run's summary): the Python step, `damage.update` wrapped to split each step's w Y (d - d') by element."""
    total = {}

    def split(eps, eps_prev, D, w, kappa, law, lines, pairs=np.zeros((0, 2), int), law_pair=None):
        n_el = len(kappa)
        d_old = damage._damage(kappa, law, pairs, law_pair)
        out = UPDATE(eps, eps_prev, D, w, kappa, law, lines, pairs, law_pair)
        Y = damage.half_work(voigt_product(eps, D), eps_prev).reshape(n_el, -1)
        total["e"] = total.get("e", 0.0) + (w.reshape(n_el, -1) * Y * (out[2] - d_old)).sum(axis=1)
        return out

    monkeypatch.setattr(damage, "update", split)
    monkeypatch.setattr(compiled, "python_reason", lambda scene, model: "per-element dissipation (test)")
    model = solve.build_model(scene)
    summary = solve.simulate(scene, progress=False)[3]
    g = next(g for g in model.groups if g.kind == "damage")
    band = np.zeros(g.n_el, bool)
    band[g.pairs.ravel()] = True
    assert total["e"].sum() == pytest.approx(summary["energy"]["dissipated"], rel=1e-9)
    return total["e"], band, summary


@pytest.mark.verification
@pytest.mark.slow
def test_nothing_beside_the_notch_softens(monkeypatch):
    # B4, Q1 h = 6.25 mm, to t = 12 ms, CMOD 0.08 mm (past the peak, the band half-way up the ligament): every joule is
    # dissipated in the band beyond the tip (measured: none outside it). The mutation, the zero-width cut
    # (the tip node shared), lets the two elements beside the notch below its tip stretch and soften as
    # one-element bands: 28 % of the dissipation measured
    scene = load_scene(B4, COARSE + ["solver.t_end=0.012"])
    e, band, s = _per_element_dissipation(scene, monkeypatch)
    assert s["status"] == "complete" and e.sum() > 0.0
    assert e[~band].sum() < 0.01 * e.sum()
    monkeypatch.setattr(notches, "slot", lambda fm, scene, banded: fm)
    e, band, _ = _per_element_dissipation(scene, monkeypatch)
    assert e[~band].sum() > 0.1 * e.sum()


NOTCH = (0.01, 0.03)                     # x range of the centre notch on y = L / 2: ligament W - 0.02 either side


def _notched_bar(D: float, element: str) -> dict:
    """test_fem_crackband's bar, one material (nu = 0) and a centre notch on y = L / 2, pulled to an opening
    of 3 G_F / ft: the crack runs from both tips to the faces along the notch's line."""
    scene = bar(D, "linear", element, 0.02, 3.0 * GF / FT)
    scene["materials"] = {"c": concrete(FT)}
    scene["bodies"] = {"bar": {"origin": [0, 0], "size": [W, L], "spacing": D, "thickness": B, "material": "c"}}
    scene["notches"] = {"centre": {"from": [NOTCH[0], L / 2], "to": [NOTCH[1], L / 2]}}
    return scene


@pytest.mark.validation
@pytest.mark.slow
def test_the_band_beyond_a_slot_dissipates_the_fracture_energy_per_crack_area(monkeypatch):
    # G_F x the ligament's area (W - notch) B, the band's closed form (damage.py), at three Q1 sizes and two
    # Q2: measured 1.0003 / 1.0003 / 1.0005 (Q1 h = 10 / 5 / 2.5 mm), 1.0004 / 1.0006 (Q2 10 / 5 mm); the
    # excess is Y's variation over the points. Outside the band, where the crack leaves the faces, the
    # elements beside it dissipate 0 / 0.8 / 0.3 % (Q1), 0.5 / 0.5 % (Q2) more. The mutation, the pair band
    # softening by the law of one element (band width h, not 2 h), dissipates twice G_F
    crack = GF * (W - (NOTCH[1] - NOTCH[0])) * B
    for element, D in (("quad1", 0.01), ("quad1", 0.005), ("quad1", 0.0025), ("quad2", 0.01), ("quad2", 0.005)):
        e, band, s = _per_element_dissipation(parse_scene(_notched_bar(D, element)), monkeypatch)
        assert s["energy"]["max_rel_error"] < 1e-2
        assert e[band].sum() / crack == pytest.approx(1.0, abs=1e-3), (element, D)
        assert e[~band].sum() < 0.01 * crack, (element, D)
    softening = damage.softening
    monkeypatch.setattr(damage, "softening", lambda mat, h: softening(mat, 0.01))
    e, band, _ = _per_element_dissipation(parse_scene(_notched_bar(0.01, "quad1")), monkeypatch)
    assert e[band].sum() / crack > 1.5
