"""Closed-form and semi-analytic references for impact by a rigid body.

Saint-Venant (a rigid mass M at velocity V striking the free end of an elastic bar, section A,
density rho, wave speed c = sqrt(E / rho)): until the wave reflected at the far end returns (t < 2L/c)
the end moves as the mass does and carries the stress of a wave of particle velocity v(t):
    sigma(t) = rho c v(t),   M v' = -sigma A   =>   sigma(t) = rho c V exp(-rho A c t / M),
    v(t) = V exp(-rho A c t / M)
(Timoshenko & Goodier, Theory of Elasticity, 3rd ed. 1970, §154, "Longitudinal impact of bars").

A rigid mass striking the midspan of a simply supported beam: the beam's modal series (`series`:
Timoshenko modes, the midspan gain g_j of each mode, q_j'' + w_j^2 q_j = g_j F, w = sum q_j) coupled to
the striker's equation of motion M y'' = -F through the penalty law of the particle method
(`particle.pm.contact`), F = K max(y - w, 0) (y, w along the strike, from the first touch), integrated
by `scipy.integrate.solve_ivp`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from particle.core.scene import Scene
from .lattice_beam import equivalent_beam, modes_at
from .series import Modes


def saint_venant_stress(t: np.ndarray, rho: float, E: float, area: float, mass: float, velocity: float) -> np.ndarray:
    """sigma(t) = rho c V exp(-rho A c t / M) [Pa] (compressive, positive), valid for 0 <= t < 2L/c."""
    c = np.sqrt(E / rho)
    return rho * c * velocity * np.exp(-rho * area * c * np.asarray(t, float) / mass)


def saint_venant_velocity(t: np.ndarray, rho: float, E: float, area: float, mass: float, velocity: float) -> np.ndarray:
    """v(t) = V exp(-rho A c t / M) [m/s] of the striking mass, for 0 <= t < 2L/c."""
    return saint_venant_stress(t, rho, E, area, mass, velocity) / (rho * np.sqrt(E / rho))


@dataclass(frozen=True)
class StrikerResponse:
    """Times [s], contact force [N], midspan displacement w and striker displacement y [m] (along the
    strike), and the number of modal coordinates."""
    t: np.ndarray
    force: np.ndarray
    midspan: np.ndarray
    striker: np.ndarray
    modes: int


def beam_striker(modes: Modes, mass: float, velocity: float, stiffness: float, t: np.ndarray,
                 rtol: float = 1e-8) -> StrikerResponse:
    """The striker of mass M [kg] hitting the beam at `velocity` [m/s] through the contact stiffness K
    [N/m] (module docstring); `modes`: frequencies and gains at the contact point (`series.timoshenko_modes`
    for midspan, `lattice_beam.modes_at` for the lattice's contact particle)."""
    w2, g = modes.omega ** 2, modes.gain
    n = len(w2)

    def rhs(_, y):
        q, qd, ys, vs = y[:n], y[n:2 * n], y[2 * n], y[2 * n + 1]
        f = stiffness * max(ys - q.sum(), 0.0)
        return np.concatenate([qd, g * f - w2 * q, [vs, -f / mass]])

    y0 = np.zeros(2 * n + 2)
    y0[2 * n + 1] = velocity
    t = np.asarray(t, float)
    sol = solve_ivp(rhs, (0.0, t[-1]), y0, method="DOP853", t_eval=t, rtol=rtol, atol=1e-12,
                    max_step=0.5 / np.sqrt(stiffness / mass + stiffness * g.sum() + w2.max()) * np.pi)
    w = sol.y[:n].sum(axis=0)
    ys = sol.y[2 * n]
    return StrikerResponse(sol.t, stiffness * np.maximum(ys - w, 0.0), w, ys, n)


def first_contact(force: np.ndarray, threshold: float = 1e-3) -> tuple[int, int]:
    """(first, last) sample of the first contact: force above `threshold` of its peak, to its first release."""
    on = np.flatnonzero(force > threshold * force.max())
    if len(on) == 0:
        return 0, -1
    gaps = np.flatnonzero(np.diff(on) > 1)
    return int(on[0]), int(on[gaps[0]] if len(gaps) else on[-1])


def contact_duration(t: np.ndarray, force: np.ndarray, threshold: float = 1e-3) -> float:
    """Duration of the first contact (`first_contact`) [s]."""
    a, b = first_contact(force, threshold)
    return float(t[b] - t[a]) if b >= a else 0.0


def first_contact_peak(force: np.ndarray, threshold: float = 1e-3) -> float:
    """The largest force of the first contact (`first_contact`) [N]."""
    a, b = first_contact(force, threshold)
    return float(force[a:b + 1].max()) if b >= a else 0.0


def striker_reference(scene: Scene, t: np.ndarray) -> StrikerResponse:
    """The coupled series (`beam_striker`) of a striker scene: one free plate striker (normal -y) on the
    midspan of a half model mirrored at x = L/2 (steel_beam_striker.toml). The beam: the limit D -> 0 of the
    lattice-equivalent beam (`lattice_beam.equivalent_beam(limit=True)`: E and shear_factor G/2 in closed
    form, the scene's span, midspan); the striker 2 M; K = 2 n E b, n = w / (2D) the particles under the
    plate's half in the half model, each with the penalty k = penalty E b (`particle.pm.contact`)."""
    body = next(iter(scene.bodies.values()))
    striker = next(iter(scene.rigid.values()))
    n = round(0.5 * striker.size / body.spacing)
    k = striker.penalty * scene.materials[body.material].E * body.thickness
    modes = modes_at(*equivalent_beam(scene, limit=True))
    return beam_striker(modes, 2.0 * striker.mass, -striker.velocity[1], 2.0 * n * k, t)
