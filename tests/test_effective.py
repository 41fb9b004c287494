"""particle.pm.effective: the lattice's E, nu, G by homogenisation, against closed forms; `particle info`
and summary.json report them, with a warning where the scene's nu or G is not what the lattice gives."""
import json

import numpy as np
import pytest

from particle.core import cli
from particle.core.run import simulate
from particle.core.scene import load_scene, parse_scene
from particle.pm.effective import effective_moduli, lattice_moduli, moduli_warnings, stencil
from conftest import T1, block_scene


def scene(*overrides):
    return load_scene(T1, list(overrides))


@pytest.mark.validation
@pytest.mark.parametrize("overrides", [(), ("solver.shear_factor=2",), ("solver.shear_factor=0.5",),
                                       ('solver.method="dem"',), ("solver.beta=2.0",), ("materials.steel.nu=0.4",),
                                       ('solver.weight="cosine"',)])
def test_beta1_lattice_closed_form(overrides):
    # four contact neighbours, w = 1, c = 2d/n0 = 1: sigma_xx = E eps_xx, sigma_yy = 0, sigma_xy = sf G/2 gamma
    s = scene(*overrides)
    m = s.materials["steel"]
    eff = lattice_moduli(s, m)
    assert eff.E == pytest.approx(m.E, rel=1e-12)
    assert abs(eff.nu) < 1e-12
    assert eff.G == pytest.approx(s.solver.shear_factor * m.G / 2, rel=1e-12)


def lattice_sum(s) -> tuple[float, float, float]:
    """Independent closed form of the homogenised lattice (numpy, not the kernel): with theta = the spin,
    a bond's shear strain is t.eps.e, and sigma = c/(2 D^2 b) sum w r0 e (x) A (E (e.eps.e) e + G' (t.eps.e) t)."""
    off, w, c = stencil(s)
    D, b = s.spacing, s.thickness
    m = s.materials["steel"]
    E, G = m.E, s.solver.shear_factor * m.G
    e = off / np.hypot(off[:, 0], off[:, 1])[:, None]
    t = np.column_stack([-e[:, 1], e[:, 0]])
    r0 = np.hypot(off[:, 0], off[:, 1]) * D

    def stress(eps):
        n = np.einsum("ka,ab,kb->k", e, eps, e)
        g = np.einsum("ka,ab,kb->k", t, eps, e)
        f = c * w[:, None] * D * b * (E * n[:, None] * e + G * g[:, None] * t)
        S = (r0[:, None] * e).T @ f / (2 * D * D * b)
        return S[0, 0], S[1, 1], 0.5 * (S[0, 1] + S[1, 0])
    c11, c21, _ = stress(np.array([[1.0, 0.0], [0.0, 0.0]]))
    c12, c22, _ = stress(np.array([[0.0, 0.0], [0.0, 1.0]]))
    _, _, c66 = stress(np.array([[0.0, 0.5], [0.5, 0.0]]))
    c12 = 0.5 * (c12 + c21)
    return c11 - c12 ** 2 / c22, c12 / c22, c66


@pytest.mark.validation
@pytest.mark.parametrize("overrides", [("solver.beta=4.0",), ("solver.beta=4.0", 'solver.weight="linear"'),
                                       ("solver.beta=9.0", "solver.shear_factor=2"), ("solver.radius_factor=1.5",)])
def test_homogenisation_equals_the_lattice_sum(overrides):
    s = scene(*overrides)
    eff = lattice_moduli(s, s.materials["steel"])
    E, nu, G = lattice_sum(s)
    assert eff.E == pytest.approx(E, rel=1e-10)
    assert eff.nu == pytest.approx(nu, rel=1e-10, abs=1e-12)
    assert eff.G == pytest.approx(G, rel=1e-10)
    assert eff.nu > 0.01                     # the diagonals give the lattice a Poisson effect


def test_info_on_the_shipped_t1_scene(capsys):
    assert cli.main(["info", str(T1)]) == 0
    out = capsys.readouterr()
    steel = json.loads(out.out)["effective_moduli"]["steel"]
    assert steel["nu"] == 0.0 or abs(steel["nu"]) < 1e-12
    assert steel["G"] == pytest.approx(38.46e9, rel=1e-3)
    assert "warning: materials.steel" in out.err and "nu" in out.err
    assert cli.main(["info", str(T1), "--set", "solver.beta=4.0"]) == 0
    assert json.loads(capsys.readouterr().out)["effective_moduli"]["steel"]["nu"] > 0.05


def test_summary_reports_the_moduli_and_the_warning():
    res = simulate(scene("solver.t_end=1e-5"), progress=False)
    assert res.summary["effective_moduli"]["steel"]["G"] == pytest.approx(38.46e9, rel=1e-3)
    assert any("G =" in w for w in res.summary["warnings"])


def test_no_warning_when_the_scene_asks_for_what_the_lattice_gives():
    # nu = 0 and shear_factor = 2 at beta = 1: the lattice delivers the scene's E, nu and G
    s = parse_scene(block_scene(materials={"m": {"model": "elastic", "E": 2e11, "nu": 0.0, "density": 7850.0}},
                                solver={"shear_factor": 2.0}))
    assert moduli_warnings(s, effective_moduli(s)) == []
    s = parse_scene(block_scene(materials={"m": {"model": "elastic", "E": 2e11, "nu": 0.0, "density": 7850.0}}))
    assert len(moduli_warnings(s, effective_moduli(s))) == 1          # G only
