"""Shared fixtures: the shipped scenes and the T1 series references."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from particle.analytic.series import euler_bernoulli_modes, first_peak, midspan_response, period, timoshenko_modes
from particle.core.scene import load_scene
from studies.engine.steel_beam import beam_of

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "studies" / "scenes"
T1 = SCENES / "steel_beam_elastic.toml"

# T1, the one definition the tests use, built from the shipped scene (the full beam of the half model):
# span 3.2 m, depth 0.2 m, width 0.1 m, E = 200 GPa, nu = 0.3, rho = 7850 kg/m3, triangular pulse
# P = 1000 kN (peak 2.5 ms, zero 5 ms) at midspan; test_series checks these against the stated values.
T1_BEAM, T1_PULSE = beam_of(load_scene(T1))


FIRST = ("reports",)       # fixtures whose modules go out first: test_studies' quick sweep, the suite's longest


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The modules whose tests use a fixture of FIRST first (pytest-xdist hands modules out in this order),
    so that the longest module starts at once beside the rest instead of last, alone."""
    module = lambda item: item.nodeid.split("::")[0]
    first = {module(item) for item in items if set(FIRST) & set(getattr(item, "fixturenames", ()))}
    items.sort(key=lambda item: module(item) not in first)


def peak_and_period(t: np.ndarray, down: np.ndarray) -> tuple[float, float, float]:
    """First peak, its time, and the free-vibration period (after the 5 ms pulse)."""
    pk, tp = first_peak(t, down)
    return pk, tp, period(t, down, 5e-3)


@pytest.fixture(scope="session")
def t1_series() -> dict[str, tuple[float, float, float]]:
    t = np.linspace(0.0, 0.04, 40001)
    out = {}
    for name, modes in (("euler_bernoulli", euler_bernoulli_modes), ("timoshenko", timoshenko_modes)):
        out[name] = peak_and_period(t, midspan_response(modes(T1_BEAM), t, *T1_PULSE))
    return out


def senb_scene(a_over_w: float, *more: str):
    """B4's material on a single-edge-notched beam with S/W = 4 (W = B = 50 mm, S = 200 mm, length 225 mm), a
    notch a = a/W W at midspan, the CMOD between the notch faces (the handbook formulas' beam)."""
    L, W, S = 0.225, 0.05, 0.2
    xn, end = L / 2, (L - S) / 2
    return load_scene(SCENES / "notched_beam_b4.toml", [
        f"bodies.beam.size=[{L},{W}]", f"notches.midspan.from=[{xn},0.0]", f"notches.midspan.to=[{xn},{a_over_w * W}]",
        f"supports.left.select={{edge='bottom', span=[{end},{end}]}}",
        f"supports.right.select={{edge='bottom', span=[{L - end},{L - end}]}}",
        f"supports.load.select={{edge='top', span=[{xn},{xn}]}}",
        f"probes.cmod.between=[[{xn - 1e-6},0.0],[{xn + 1e-6},0.0]]", *more])


def block_scene(nx: int = 10, ny: int = 10, D: float = 0.01, solver: dict | None = None, **extra) -> dict:
    """A free square-lattice block of nx x ny particles, steel-like elastic, as a scene dictionary."""
    scene = {
        "materials": {"m": {"model": "elastic", "E": 2e11, "nu": 0.3, "density": 7850.0}},
        "bodies": {"b": {"origin": [0.0, 0.0], "size": [nx * D, ny * D], "spacing": D, "thickness": 0.1,
                         "material": "m"}},
        "solver": {"t_end": 1e-4, **(solver or {})},
    }
    scene.update(extra)
    return scene
