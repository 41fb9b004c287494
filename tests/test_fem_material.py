"""One-element tests of the von Mises laws through the element operator (2D plane stress and 3D)."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from particle.core.scene import parse_scene
from reference_fem import operators
from reference_fem.mesh import build_mesh
from reference_fem.plasticity import NCOMP, j2_update

E, NU, SY = 2.0e11, 0.3, 3.0e8
EPS_Y = SY / E


def one_element(element: str):
    raw = {"materials": {"s": {"model": "elastoplastic", "E": E, "nu": NU, "density": 7850.0, "yield_stress": SY}},
           "bodies": {"b": {"origin": [0.0, 0.0], "size": [1.0, 1.0], "spacing": 1.0, "thickness": 1.0, "material": "s"}},
           "solver": {"t_end": 1.0, "fem_element": element}}
    fm = build_mesh(parse_scene(raw))
    return fm, operators.strain_operator(fm), operators.qp_weights(fm)


def cycle(amplitude: float, n: int = 20) -> np.ndarray:
    """0 -> +3 a -> -3 a -> 0 in equal increments (excluding the start)."""
    return np.concatenate([np.linspace(0, 3, n + 1)[1:], np.linspace(3, -3, 2 * n + 1)[1:],
                           np.linspace(-3, 0, n + 1)[1:]]) * amplitude


def uniaxial_closed_form(path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Stress and lateral strain of a uniaxial-stress bar, elastic-perfectly plastic."""
    ep, sig, lat = 0.0, [], []
    for e in path:
        s = E * (e - ep)
        if abs(s) > SY:
            s = np.sign(s) * SY
            ep = e - s / E
        sig.append(s)
        lat.append(-NU * s / E - ep / 2.0)
    return np.array(sig), np.array(lat)


@pytest.mark.validation
@pytest.mark.parametrize("element", ["quad2", "hex2", "quad1", "hex1"])
def test_uniaxial_stress_cycle(element):
    fm, B, w = one_element(element)
    nc = NCOMP[fm.dim]
    x = fm.nodes
    top = np.flatnonzero(np.isclose(x[:, 1], 1.0))
    eps_p = np.zeros((len(w), nc))
    path = cycle(EPS_Y)
    got_s, got_lat = [], []

    def solve(exx, lat):
        disp = x * lat
        disp[:, 0] = exx * x[:, 0]
        eps = (B @ disp.ravel()).reshape(-1, nc)
        return eps, j2_update(eps, eps_p, E, NU, SY)

    def lateral_force(exx, lat):
        sig = solve(exx, lat)[1][0]
        return (B.T @ (w[:, None] * sig).ravel())[fm.dim * top + 1].sum()

    for exx in path:
        lat = brentq(lambda l: lateral_force(exx, l), -2 * abs(exx) - EPS_Y, 2 * abs(exx) + EPS_Y, xtol=1e-18, rtol=1e-15)
        eps, (sig, eps_p, _) = solve(exx, lat)
        f = (B.T @ (w[:, None] * sig).ravel()).reshape(-1, fm.dim)
        # homogeneous state: no lateral nodal force anywhere, same stress at every quadrature point
        assert np.abs(f[:, 1:]).max() <= 1e-8 * SY
        assert np.ptp(sig[:, 0]) <= 1e-8 * SY
        assert np.abs(sig[:, 1:]).max() <= 1e-8 * SY
        got_s.append(sig[0, 0])
        got_lat.append(lat)
    want_s, want_lat = uniaxial_closed_form(path)
    # backward Euler is exact for perfect plasticity in uniaxial stress: round-off only
    np.testing.assert_allclose(got_s, want_s, rtol=1e-8, atol=1e-8 * SY)
    np.testing.assert_allclose(got_lat, want_lat, rtol=1e-8, atol=1e-8 * EPS_Y)


@pytest.mark.validation
@pytest.mark.parametrize("element", ["quad2", "hex2"])
def test_pure_shear_yields_at_sigma_y_over_sqrt3(element):
    fm, B, w = one_element(element)
    nc = NCOMP[fm.dim]
    G = E / (2 * (1 + NU))
    tau_y = SY / np.sqrt(3.0)
    eps_p = np.zeros((len(w), nc))
    gp, got = 0.0, []
    want = []
    for g in cycle(tau_y / G):
        disp = np.zeros_like(fm.nodes)
        disp[:, 0], disp[:, 1] = 0.5 * g * fm.nodes[:, 1], 0.5 * g * fm.nodes[:, 0]
        eps = (B @ disp.ravel()).reshape(-1, nc)
        sig, eps_p, _ = j2_update(eps, eps_p, E, NU, SY)
        k = 2 if fm.dim == 2 else 3
        assert np.abs(np.delete(sig, k, axis=1)).max() <= 1e-8 * SY
        got.append(sig[:, k].mean())
        t = G * (g - gp)
        if abs(t) > tau_y:
            t = np.sign(t) * tau_y
            gp = g - t / G
        want.append(t)
    # exact closed form (radial return is exact for proportional shear): round-off only
    np.testing.assert_allclose(got, want, rtol=1e-8, atol=1e-8 * SY)
    assert np.isclose(max(got), tau_y, rtol=1e-12)
