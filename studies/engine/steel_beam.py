"""T1 / T2 steel beam: cases, measured peak and period, the series references.

Measured as in tests/test_t1_elastic.py: y = -history['load_point_v'] (downward positive), the first
peak refined by a parabola, the period as the mean spacing of the maxima after the 5 ms pulse.
"""
from __future__ import annotations

import functools
import tomllib
from dataclasses import dataclass

import numpy as np

from particle.analytic import lattice_beam
from particle.analytic.lattice_beam import deflection_probe
from particle.analytic.residual import last_period, last_yield_time
from particle.analytic.series import Beam, euler_bernoulli_modes, first_peak, midspan_response, period, timoshenko_modes
from particle.core.scene import Scene
from .cases import SCENES, Case, CaseResult

ELASTIC = "steel_beam_elastic.toml"
PLASTIC = "steel_beam_plastic.toml"
SPACING = {200: 0.04, 800: 0.02, 3200: 0.01, 12800: 0.005}
PULSE_END = 5e-3
SAMPLES = 8001        # 5 us over T1's 40 ms: peak and period within 1e-6 relative of 40001 samples


def _body(scene_file: str) -> str:
    return next(iter(tomllib.loads((SCENES / scene_file).read_text())["bodies"]))


def _prefix(scene_file: str) -> str:
    """Case-name prefix: none for T1, 'plastic_' for T2."""
    return "" if scene_file == ELASTIC else scene_file.removesuffix(".toml").split("_")[-1] + "_"


VARIANTS = {1.0: "as printed", 2.0: "corrected"}     # solver.shear_factor: the printed shear term (G/2), material G


def variant(shear_factor: float) -> str:
    """'as printed' (shear_factor 1), 'corrected' (2), else 'shear_factor = x'."""
    return VARIANTS.get(float(shear_factor), f"shear_factor = {shear_factor:g}")


def pm_case(n: int, beta: float = 1, boundary: str = "ghost", weight: str = "paper", radius_factor: float = 1.0,
            method: str = "pm", scene: str = ELASTIC, frames: bool = False, shear_factor: float = 1.0) -> Case:
    """Particle method (or DEM) on the beam with N particles; only non-default settings are overridden
    so that equal runs of different studies share one cache entry."""
    ov = [f"bodies.{_body(scene)}.spacing={SPACING[n]}", "output.history_every=1"]
    ov += [f"solver.beta={beta}"] * (beta != 1) + [f'solver.boundary="{boundary}"'] * (boundary != "ghost")
    ov += [f'solver.weight="{weight}"'] * (weight != "paper")
    ov += [f"solver.radius_factor={radius_factor}"] * (radius_factor != 1.0)
    ov += [f'solver.method="{method}"'] * (method != "pm")
    ov += [f"solver.shear_factor={shear_factor:g}"] * (shear_factor != 1.0)
    name = _prefix(scene) + f"{method}_N{n}" + (f"_b{beta:g}" if method == "pm" else "")
    name += "_off" * (boundary == "none") + f"_{weight}" * (weight != "paper") + f"_rf{radius_factor:g}" * (radius_factor != 1.0)
    name += f"_sf{shear_factor:g}" * (shear_factor != 1.0)
    meta = {"method": method.upper(), "N": n, "beta": beta, "treatment": "off" if boundary == "none" else "on",
            "weight": weight, "radius_factor": radius_factor, "variant": variant(shear_factor)}
    return Case(name, scene, tuple(ov), meta, frames=frames)


def fem_case(spacing: float, element: str = "quad2", refine: int = 1, scene: str = ELASTIC) -> Case:
    """The FEM reference (optional: skipped if reference_fem cannot run it); mesh size = spacing / refine."""
    h = spacing / refine
    ov = (f"bodies.{_body(scene)}.spacing={spacing}", "output.history_every=1", 'solver.method="fem"',
          f'solver.fem_element="{element}"', f"solver.fem_refine={refine}")
    meta = {"method": "FEM", "element": element, "h_mm": round(h * 1e3, 3)}
    return Case(_prefix(scene) + f"fem_{element}_h{h * 1e3:g}", scene, ov, meta, optional=True)


def fem_reference(quick: bool, scene: str = ELASTIC) -> Case:
    """The finest FEM of the studies: quad2 at h = 10 mm (quick: quad1 at 40 mm, the cheapest mesh)."""
    return fem_case(0.04, "quad1", scene=scene) if quick else fem_case(0.01, "quad2", scene=scene)


def deflection(res: CaseResult) -> tuple[np.ndarray, np.ndarray]:
    """(t [s], downward load-point displacement [m])."""
    h = res.history
    return h["t"].to_numpy(), -h[deflection_probe(res.scene)].to_numpy()


@dataclass(frozen=True)
class Measure:
    peak: float      # m
    t_peak: float    # s
    period: float    # s


def measure(t: np.ndarray, y: np.ndarray) -> Measure:
    pk, tp = first_peak(t, y)
    return Measure(pk, tp, period(t, y, PULSE_END))


@dataclass(frozen=True)
class Reference:
    name: str
    t: np.ndarray
    y: np.ndarray
    m: Measure


def beam_of(scene: Scene) -> tuple[Beam, tuple[list[float], list[float]]]:
    """The full beam of a (half-model) scene and its midspan load P(t) as (times, values)."""
    body = next(iter(scene.bodies.values()))
    mat = scene.materials[body.material]
    mirrored = any(s.axis == "x" for s in scene.symmetry.values())
    load = next(iter(scene.loads.values()))
    f = load.force * (2.0 if mirrored else 1.0)
    beam = Beam(L=body.size[0] * (2.0 if mirrored else 1.0), h=body.size[1], b=body.thickness, E=mat.E,
                nu=mat.nu, rho=mat.density)
    return beam, (list(load.history.times), [f * v for v in load.history.values])


@functools.lru_cache(maxsize=8)
def _series(beam: Beam, times: tuple, values: tuple, t_end: float) -> dict[str, Reference]:
    t = np.linspace(0.0, t_end, 40001)
    out = {}
    for name, modes in (("Euler-Bernoulli", euler_bernoulli_modes), ("Timoshenko", timoshenko_modes)):
        y = midspan_response(modes(beam), t, times, values)
        out[name] = Reference(name, t, y, measure(t, y))
    return out


def series(scene: Scene) -> dict[str, Reference]:
    """Euler-Bernoulli and Timoshenko series of the scene's beam (elastic)."""
    beam, (times, values) = beam_of(scene)
    return _series(beam, tuple(times), tuple(values), scene.solver.t_end)


def reference_of(res: CaseResult, name: str) -> Reference:
    """A run used as reference (e.g. the finest FEM)."""
    t, y = deflection(res)
    return Reference(name, t, y, measure(t, y))


def pct(value: float, ref: float) -> float:
    return 100.0 * (value / ref - 1.0)


def row(res: CaseResult, refs: dict[str, Reference], keys: tuple[str, ...] = ()) -> dict:
    """Table row: the case labels `keys`, peak, time of peak, period, errors against each reference,
    steps and wall time (set-up plus time loop)."""
    m = measure(*deflection(res))
    out = {k: res.case.meta[k] for k in keys}
    out |= {"peak [mm]": 1e3 * m.peak, "time of peak [ms]": 1e3 * m.t_peak, "period [ms]": 1e3 * m.period}
    for name, ref in refs.items():
        out[f"peak err vs {name} [%]"] = pct(m.peak, ref.m.peak)
        out[f"period err vs {name} [%]"] = pct(m.period, ref.m.period)
    out |= {"steps": int(res.summary["steps"]), "wall time [s]": res.cost_s}
    return out


def free_vibration(res: CaseResult) -> tuple[float, float, float]:
    """(residual displacement [m], last free-vibration period [s], last yield [s]) by the shared definition of
    particle.analytic.residual: the last full period after the last yielding, or, where yielding goes on to the
    end of the record, the last full period after the pulse. NaN if the record holds no full period."""
    t, y = deflection(res)
    h = res.history
    t_yield = last_yield_time(t, h["dissipated"].to_numpy()) if "dissipated" in h else PULSE_END
    for t0 in (max(t_yield, PULSE_END), PULSE_END):
        try:
            mean, ta, tb = last_period(t, y, t0)
            return mean, tb - ta, t_yield
        except ValueError:
            continue
    return float("nan"), float("nan"), t_yield


def plastic_row(res: CaseResult, fem: CaseResult | None, keys: tuple[str, ...] = ()) -> dict:
    """Table row of an elasto-plastic run: peak, residual and last period, compared with the FEM run."""
    m = measure(*deflection(res))
    u, T, ty = free_vibration(res)
    out = {k: res.case.meta[k] for k in keys}
    out |= {"peak [mm]": 1e3 * m.peak, "time of peak [ms]": 1e3 * m.t_peak, "last yield [ms]": 1e3 * ty,
            "residual [mm]": 1e3 * u, "last period [ms]": 1e3 * T}
    if fem is not None:
        mf, (uf, Tf, _) = measure(*deflection(fem)), free_vibration(fem)
        out |= {"peak err vs FEM [%]": pct(m.peak, mf.peak), "residual - FEM [mm]": 1e3 * (u - uf),
                "last period err vs FEM [%]": pct(T, Tf)}
    out |= {"steps": int(res.summary["steps"]), "wall time [s]": res.cost_s}
    return out


_LATTICE: dict[str, dict[str, Reference]] = {}


def lattice_references(scene: Scene) -> dict[str, Reference]:
    """'lattice beam' (at the scene's spacing) and 'lattice beam limit' (D -> 0) as series references."""
    key = scene.digest()
    if key not in _LATTICE:
        t = np.linspace(0.0, scene.solver.t_end, SAMPLES)
        _LATTICE[key] = {}
        for name, limit in (("lattice beam", False), ("lattice beam limit", True)):
            y = lattice_beam.response(scene, t, limit)
            _LATTICE[key][name] = Reference(name, t, y, measure(t, y))
    return _LATTICE[key]


def lattice_measures(scene: Scene) -> dict[str, Measure]:
    return {k: r.m for k, r in lattice_references(scene).items()}
