"""Spectral bounds of the linearised spring forces: the bulk Bloch maximum and the Gershgorin bound.

Per bond (i -> j, offset o, weight w, unit vectors e, t, length r0, moment arm r0/2) the spring energy
W = A r0 / 2 [E eps^2 + G gam^2], eps = e.(uj - ui) / r0, gam = t.(uj - ui) / r0 - (theta_i + theta_j) / 2,
has the Hessian H = kn a a^T + ks b b^T, kn = A E / r0, ks = A G r0, a = (-e, 0, e, 0),
b = (-t / r0, -1/2, t / r0, -1/2) over (u_i, theta_i, u_j, theta_j); the force on i is -c_i w (H_ii U_i + H_ij U_j).

Bloch: on the infinite lattice of one material (c, m, I uniform) with U_j = U_0 exp(i q.o), the
dynamical matrix is D(q) = c M^-1/2 K(q) M^-1/2, M = diag(m, m, I), with, summed over the full stencil:

    K_uu = sum w (kn e e^T + ks t t^T / r0^2) (1 - phi),   K_ut = sum w ks t / (2 r0) (1 + phi),
    K_tu = sum w ks t^T / (2 r0) (1 - phi),               K_tt = sum w ks / 4 (1 + phi),     phi = exp(i q.o)

and omega_max^2 = max over the Brillouin zone of its largest eigenvalue (`bloch_max`).
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

GRID = 48           # q-points per pi of the Brillouin-zone search (then refined from the best few)
REFINE = 4          # grid maxima refined by a local search


def dynamical_matrix(q: np.ndarray, offsets: np.ndarray, w: np.ndarray, D: float, area: float, E: float,
                     G: float, c: float, mass: float, inertia: float) -> np.ndarray:
    """D(q) (len(q), 3, 3), Hermitian, for wave vectors q (nq, 2) in radians per lattice step; `offsets`
    (k, 2) the full stencil (o and -o), w its weights."""
    o = np.asarray(offsets, float)
    r0 = np.hypot(o[:, 0], o[:, 1]) * D
    e = o / np.hypot(o[:, 0], o[:, 1])[:, None]
    t = np.column_stack([-e[:, 1], e[:, 0]])
    kn, ks = area * E / r0, area * G * r0
    phi = np.exp(1j * (np.asarray(q, float) @ o.T))                     # (nq, k)
    minus, plus = 1.0 - phi, 1.0 + phi
    uu = (w * kn)[:, None, None] * e[:, :, None] * e[:, None, :] + \
        (w * ks / r0 ** 2)[:, None, None] * t[:, :, None] * t[:, None, :]
    K = np.empty((len(phi), 3, 3), complex)
    K[:, :2, :2] = np.einsum("qk,kab->qab", minus, uu)
    K[:, :2, 2] = plus @ ((w * ks / (2 * r0))[:, None] * t)
    K[:, 2, :2] = minus @ ((w * ks / (2 * r0))[:, None] * t)
    K[:, 2, 2] = plus @ (w * ks / 4)
    s = np.sqrt(c / np.array([mass, mass, inertia]))
    return s[None, :, None] * K * s[None, None, :]


def bloch_max(offsets: np.ndarray, w: np.ndarray, D: float, area: float, E: float, G: float, c: float,
              mass: float, inertia: float) -> float:
    """max over q of the largest eigenvalue of D(q) [1/s^2]: a grid over the half zone q_x in [0, pi]
    (D(-q) = conj D(q) has the same eigenvalues), q_y in [-pi, pi], refined from its REFINE best points by a
    bounded local search (the refinement only raises the grid's value)."""
    args = (offsets, w, D, area, E, G, c, mass, inertia)

    def top(q: np.ndarray) -> np.ndarray:
        K = dynamical_matrix(q, *args)
        return np.linalg.eigvalsh(0.5 * (K + np.conj(np.swapaxes(K, 1, 2))))[:, -1]

    qx, qy = np.meshgrid(np.linspace(0.0, np.pi, GRID + 1), np.linspace(-np.pi, np.pi, 2 * GRID + 1))
    q = np.column_stack([qx.ravel(), qy.ravel()])
    lam = top(q)
    best = float(lam.max())
    for k in np.argsort(lam)[-REFINE:]:
        res = minimize(lambda x: -top(x[None, :])[0], q[k], method="L-BFGS-B",
                       bounds=[(0.0, np.pi), (-np.pi, np.pi)], options={"ftol": 1e-15, "gtol": 1e-12})
        best = max(best, -float(res.fun))
    return best


def gershgorin_add(diag: np.ndarray, rows: np.ndarray, bonds: dict, k_i: np.ndarray, k_j: np.ndarray, area: float,
                   E: np.ndarray, G: np.ndarray, scale: np.ndarray) -> None:
    """Add bonds to the Gershgorin sums of S = diag(scale) K diag(scale): their diagonal blocks into
    `diag` (n, 3, 3, unscaled) and the absolute values of their off-diagonal entries into `rows` (n, 3).
    K (3n, 3n) is the stiffness of the bonds (`bonds`: i, j, ex, ey, r0, sx, sy, sr per bond) with row i
    scaled by k_i and row j by k_j (0 for an image bond, whose j-dofs are s U_j; H_ji = H_ij^T for a real
    bond), so that F = -K U; `scale` (n, 3) per dof."""
    n = len(rows)
    i, j = bonds["i"].astype(np.int64), bonds["j"].astype(np.int64)
    e = np.column_stack([bonds["ex"], bonds["ey"]])
    t = np.column_stack([-e[:, 1], e[:, 0]])
    r0 = bonds["r0"]
    kn, ks = area * E / r0, area * G * r0
    a = np.concatenate([-e, np.zeros((len(r0), 1))], axis=1)          # gradient of eps r0 at i; at j: -a
    bi = np.column_stack([-t / r0[:, None], np.full(len(r0), -0.5)])  # gradient of gam at i
    bj = np.column_stack([t / r0[:, None], np.full(len(r0), -0.5)])   # at j (before the image's signs)
    sgn = np.column_stack([bonds["sx"], bonds["sy"], bonds["sr"]]).astype(float)
    aa = kn[:, None, None] * a[:, :, None] * a[:, None, :]
    Hii = aa + ks[:, None, None] * bi[:, :, None] * bi[:, None, :]
    Hjj = aa + ks[:, None, None] * bj[:, :, None] * bj[:, None, :]
    Hij = (ks[:, None, None] * bi[:, :, None] * bj[:, None, :] - aa) * sgn[:, None, :]
    si, sj = scale[i], scale[j]
    for x in range(3):
        for y in range(3):
            diag[:, x, y] += np.bincount(i, k_i * Hii[:, x, y], n) + np.bincount(j, k_j * Hjj[:, x, y], n)
        rows[:, x] += np.bincount(i, k_i * si[:, x] * np.abs(Hij[:, x, :] * sj).sum(axis=1), n) + \
            np.bincount(j, k_j * sj[:, x] * np.abs(Hij[:, :, x] * si).sum(axis=1), n)


def gershgorin_max(diag: np.ndarray, rows: np.ndarray, scale: np.ndarray) -> float:
    """max_p (sum_q |S_pp,q| over the diagonal block + the off-diagonal sums): an upper bound of the
    spectral radius of S and of every matrix similar to it (Gershgorin's theorem)."""
    return float((np.abs(scale[:, :, None] * diag * scale[:, None, :]).sum(axis=2) + rows).max())
