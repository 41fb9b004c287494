"""The lattice-equivalent beam: the Timoshenko beam the particle lattice of a beam scene actually is.

Derived from the scene and the particle positions (particle.analytic.series solves it):

- span L_eq: between the held particles (for a half model: twice the distance from the support
  particles to the symmetry plane), so the end support on the centres at D/2 gives L - D;
- load and response points: the loaded particles (their load shares) and the probe's particle, so
  a patch or a point off midspan by D/2 is where the lattice puts it;
- bending stiffness from the n rows of normal springs, EI = E_eff b D sum_k y_k^2
  = E_eff b h^3/12 (n^2 - 1)/n^2, with y_k about the centroid;
- shear stiffness kappa G_eff b h, kappa = 5/6 (Cowper's 10 (1 + nu)/(12 + 11 nu) at the lattice's nu = 0);
- lumped mass rho b h per length and rotary inertia rho b D sum_k y_k^2 + n (rho D^2 b)(D^2/6)/D
  (the rows' translations plus the particles' own rotary inertia).

E_eff and G_eff are the closed form of the beta = 1 lattice (E and shear_factor G/2, independent of
the code under test); only where the stencil holds more than the four contact neighbours (beta > 2,
radius_factor > sqrt 2) are they the homogenised moduli of `particle.pm.effective`, and the beam says so
(`independent` = False). The limit of the lattice-equivalent beam as D -> 0 (`limit=True`: the
scene's span, load and response at midspan, lumping factor 1) differs from the continuum Timoshenko
beam only by the moduli: that difference is the model-form error, in closed form.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from particle.core.scene import Scene, Selection
from particle.pm.effective import lattice_moduli, stencil
from particle.pm.lattice import build_particles
from particle.pm.selection import select
from .series import Beam, Modes, midspan_response, timoshenko_modes

KAPPA = 5.0 / 6.0
PROBE = "load_point_v"


@dataclass(frozen=True)
class EquivalentBeam(Beam):
    """A Timoshenko beam with the lattice's own EI, kappa G A and rotary inertia (set, not from h)."""
    ei: float = 0.0
    kga: float = 0.0
    rhoi: float = 0.0
    independent: bool = True          # moduli from the closed form (not from the code under test)

    @property
    def EI(self) -> float:
        return self.ei

    @property
    def kGA(self) -> float:
        return self.kga

    @property
    def rhoI(self) -> float:
        return self.rhoi


@dataclass(frozen=True)
class Geometry:
    """Positions along the equivalent span [m]: loads (with their shares), the response point."""
    span: float
    load_x: tuple[float, ...]
    load_w: tuple[float, ...]
    probe_x: float
    rows: int


def moduli(scene: Scene) -> tuple[float, float, bool]:
    """(E_eff, G_eff, independent) of the beam's material: closed form on the contact stencil, else
    homogenised."""
    body = next(iter(scene.bodies.values()))
    mat = scene.materials[body.material]
    if len(stencil(scene)[0]) == 4:
        return mat.E, scene.solver.shear_factor * mat.G / 2.0, True
    m = lattice_moduli(scene, mat)
    return m.E, m.G, False


def deflection_probe(scene: Scene) -> str:
    """'load_point_v', else the scene's first vertical displacement probe."""
    if PROBE in scene.probes:
        return PROBE
    return next(n for n, p in scene.probes.items() if p.kind == "displacement" and p.component == "y")


def geometry(scene: Scene) -> Geometry:
    """Span, load points and response point of the lattice (SI), measured from the first support."""
    p = build_particles(scene)
    held = [select(scene, p, s.select, f"supports.{n}.select") for n, s in scene.supports.items() if "y" in s.dofs]
    xs = sorted(float(np.average(p.x[i, 0], weights=w)) for i, w in held)
    planes = [s.at for s in scene.symmetry.values() if s.axis == "x"]
    x0 = xs[0]
    span = 2.0 * (planes[0] - x0) if planes else xs[-1] - x0
    load = next(iter(scene.loads.values()))
    idx, w = select(scene, p, load.select, "loads")
    probe = scene.probes[deflection_probe(scene)]
    k, _ = select(scene, p, Selection("point", point=probe.at), "probes")
    rows = len(np.unique(np.round(p.x[:, 1] / p.spacing, 6)))
    return Geometry(span, tuple(p.x[idx, 0] - x0), tuple(w), float(p.x[k[0], 0] - x0), rows)


def equivalent_beam(scene: Scene, limit: bool = False) -> tuple[EquivalentBeam, Geometry]:
    """The lattice-equivalent beam of a T1-like scene (one body, the load and the probe near midspan),
    and where it is loaded and read; `limit`: its D -> 0 limit (scene span, midspan, factor 1)."""
    body = next(iter(scene.bodies.values()))
    mat = scene.materials[body.material]
    E, G, independent = moduli(scene)
    h, b, D = body.size[1], body.thickness, body.spacing
    if limit:
        L = body.size[0] * (2.0 if any(s.axis == "x" for s in scene.symmetry.values()) else 1.0)
        geo = Geometry(L, (L / 2,), (1.0,), L / 2, 0)
        second, spin = b * h ** 3 / 12.0, 0.0
    else:
        geo = geometry(scene)
        n = geo.rows
        y = (np.arange(n) - (n - 1) / 2.0) * D
        second = b * D * float(np.sum(y * y))
        spin = n * mat.density * D * D * b * D * D / 6.0 / D
    beam = EquivalentBeam(L=geo.span, h=h, b=b, E=E, nu=mat.nu, rho=mat.density, kappa=KAPPA,
                          ei=E * second, kga=KAPPA * G * b * h, rhoi=mat.density * second + spin,
                          independent=independent)
    return beam, geo


def modes_at(beam: Beam, geo: Geometry) -> Modes:
    """Timoshenko modes with the participation of the actual load points and response point: the
    midspan gain of mode n times sum_p w_p sin(k x_p) sin(k x_probe), k = n pi / L (odd n; the
    symmetric image loads of a half model share the mode shape)."""
    m = timoshenko_modes(beam)
    n = 2 * (np.arange(len(m.omega)) // 2) + 1
    k = n * np.pi / beam.L
    shape = sum(w * np.sin(k * x) for x, w in zip(geo.load_x, geo.load_w)) * np.sin(k * geo.probe_x)
    return Modes(m.omega, m.gain * shape)


def response(scene: Scene, t: np.ndarray, limit: bool = False) -> np.ndarray:
    """Downward displacement of the probe point of the lattice-equivalent beam [m] at times t."""
    beam, geo = equivalent_beam(scene, limit)
    load = next(iter(scene.loads.values()))
    mirrored = any(s.axis == "x" for s in scene.symmetry.values())
    f = load.force * (2.0 if mirrored else 1.0)
    return midspan_response(modes_at(beam, geo), t, list(load.history.times), [f * v for v in load.history.values])
