"""Path following under CMOD control: Newton on the condensed system with the load P as unknown.

Residual R(u, P) = S u + f_coh(u) - P g and constraint c . u = CMOD_target; each iteration solves the
bordered system [[S + K_coh, -g], [c^T, 0]] [du, dP] = [-R, CMOD_target - c . u]. A step converges when
|R| <= TOL f_t b L (b the thickness, L the ligament); it is halved (down to 1/1024 of the step) when
Newton does not converge in MAX_ITER iterations.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from particle.core.scene import SceneError

from .interface import dissipated, envelope, traction
from .laws import LAWS
from .model import MAX_ITER, TOL, Model

COLUMNS = ("cmod_m", "load_N", "load_point_displacement_m", "dissipated_J", "external_work_J", "newton_iterations")


def _cohesive(m: Model, u: np.ndarray, kappa: np.ndarray):
    """Interface force on B, its tangent, and the openings w."""
    b = m.beam
    law = LAWS[b.law]
    iLx, iRx, iLy, iRy = m.pairs.T
    w, s = u[iRx] - u[iLx], u[iRy] - u[iLy]
    sig, tan = traction(w, kappa, law, b.f_t, b.G_F, m.K0)
    f = np.zeros_like(u)
    np.add.at(f, iRx, m.area * sig)
    np.add.at(f, iLx, -m.area * sig)
    np.add.at(f, iRy, m.area * m.K0 * s)
    np.add.at(f, iLy, -m.area * m.K0 * s)
    Kc = np.zeros((len(u), len(u)))
    for (i, j), k in (((iRx, iLx), m.area * tan), ((iRy, iLy), m.area * m.K0 * np.ones_like(tan))):
        np.add.at(Kc, (i, i), k)
        np.add.at(Kc, (j, j), k)
        np.add.at(Kc, (i, j), -k)
        np.add.at(Kc, (j, i), -k)
    return f, Kc, w


def _step(m: Model, u: np.ndarray, P: float, kappa: np.ndarray, target: float, scale: float):
    """Newton to CMOD = target from (u, P); returns (u, P, w, iterations) or None."""
    n = len(u)
    A = np.zeros((n + 1, n + 1))
    A[n, :n] = m.c
    A[:n, n] = -m.g
    for it in range(1, MAX_ITER + 1):
        f, Kc, w = _cohesive(m, u, kappa)
        R = m.S @ u + f - P * m.g
        if it > 1 and np.linalg.norm(R) <= TOL * scale:
            return u, P, w, it - 1
        A[:n, :n] = m.S + Kc
        d = np.linalg.solve(A, np.append(-R, target - m.c @ u))
        u, P = u + d[:n], P + d[n]
    return None


def trace(m: Model, cmod_max: float, steps: int) -> tuple[pd.DataFrame, dict]:
    """The load-CMOD curve from 0 to cmod_max in `steps` equal steps (halved where needed)."""
    b = m.beam
    law = LAWS[b.law]
    if not cmod_max > 0.0:
        raise SceneError("--cmod-max", cmod_max, "must be > 0 [m]")
    if steps < 1:
        raise SceneError("--steps", steps, "must be >= 1")
    scale = b.f_t * b.thickness * b.ligament
    u, P, kappa = np.zeros(len(m.g)), 0.0, np.zeros(len(m.area))
    rows = [(0.0, 0.0, 0.0, 0.0, 0.0, 0)]
    target, full, cuts, total = 0.0, cmod_max / steps, 0, 0
    dc = full
    while target < cmod_max * (1 - 1e-12):
        nxt = min(target + dc, cmod_max)
        out = _step(m, u.copy(), P, kappa, nxt, scale)
        if out is None:
            if dc < full / 1024:
                raise RuntimeError(f"Newton did not converge at CMOD = {nxt:.6g} m (step {dc:.3g} m)")
            dc, cuts = dc / 2, cuts + 1
            continue
        u_new, P, w, its = out
        delta_old, delta = rows[-1][2], m.g @ u_new
        kappa = np.maximum(kappa, w)
        u, target, total = u_new, nxt, total + its
        work = rows[-1][4] + 0.5 * (P + rows[-1][1]) * (delta - delta_old)
        rows.append((target, P, delta, float(m.area @ dissipated(kappa, law, b.f_t, b.G_F, m.K0)), work, its))
        dc = min(full, 2 * dc)
    curve = pd.DataFrame(rows, columns=list(COLUMNS))
    k = int(curve.load_N.idxmax())
    stored = 0.5 * u @ (m.S @ u) + 0.5 * _cohesive(m, u, kappa)[0] @ u
    separated = (kappa > b.f_t / m.K0) & (envelope(kappa, law, b.f_t, b.G_F, m.K0)[0] == 0.0)
    summary = {"law": b.law, "law_source": law.source, "element": m.element, "h_m": m.h,
               "n_elements": m.n_elements, "n_dofs": m.n_dofs, "n_interface_pairs": len(m.area),
               "peak_load_N": float(curve.load_N[k]), "cmod_at_peak_m": float(curve.cmod_m[k]),
               "load_point_displacement_at_peak_m": float(curve.load_point_displacement_m[k]),
               "cmod_step_m": full, "steps": len(rows) - 1, "step_cuts": cuts, "newton_iterations": total,
               "max_newton_iterations": int(curve.newton_iterations.max()),
               "final_load_N": float(P), "final_dissipated_J": rows[-1][3], "final_external_work_J": rows[-1][4],
               "final_stored_energy_J": float(stored), "separated_area_m2": float(m.area[separated].sum()),
               "ligament_area_m2": b.thickness * b.ligament,
               "fracture_energy_times_ligament_J": b.G_F * b.thickness * b.ligament,
               "penalty_Pa_per_m": m.K0, "node_offsets_m": m.offsets}
    return curve, summary
