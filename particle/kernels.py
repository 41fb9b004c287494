"""Compiled bond kernels: strains, spring law, weighted forces and moments, scatter (eq. 3).

One kernel call processes one group of bonds that share a spring law; the law is a compiled
function passed in as data, so a scene runs only the laws it uses. Per bond b (i -> image of j):

    du = s * U[j] - U[i],   e = (ex, ey), t = (-ey, ex)
    eps = (du . e) / r0,    gam = (du . t) / r0 - (theta_i + s_r theta_j) / 2        (small)
    N = A sigma(eps),  S = A tau(gam)
    F_i += ki (N e + S t),  F_j -= kj s * (N e + S t),  M_i += ki (r0/2) S,  M_j += kj s_r (r0/2) S

The corotational variant measures eps = (l - r0)/r0 and gam = phi - mean rotation, with l and phi
the current length and rotation of the bond, and applies N n + S (r0/l) m along the current
bond axes (n, m), the exact derivative of the same spring energy.
"""
from __future__ import annotations

import functools
import math

import numba as nb
import numpy as np


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _scatter(Fi, Fj, i, j, a, c, sx, sy, sr, fx, fy, m):
    """Fi[i] += a (fx, fy, m); Fj[j] += c (-sx fx, -sy fy, sr m): the bond's force on i and on (the image
    of) j, each into its target array."""
    Fi[i, 0] += a * fx
    Fi[i, 1] += a * fy
    Fi[i, 2] += a * m
    Fj[j, 0] -= c * sx * fx
    Fj[j, 1] -= c * sy * fy
    Fj[j, 2] += c * sr * m


@functools.lru_cache(maxsize=None)
def bond_kernel(law, energy, corotational: bool = False, parallel: bool = False):
    """The compiled force kernel of one spring law:
    kernel(U, F, <bond arrays>, A, par, st, sn, tau, Fth, lo, hi) adds the bond forces into F and
    returns (stored, dissipated) energy [J]. Law, kinematics and threading are bound at compile time
    (no per-call dispatch; unused branches are removed). Threaded: the bonds are split into
    Fth.shape[0] chunks, one per thread; a thread adds straight into F for the particles only its
    chunk touches and into its own slice Fth[t] for the few `shared` ones (listed in `lo`), which are
    summed into F afterwards (no races). Serial: Fth, lo, hi unused."""
    corot = bool(corotational)
    threaded = bool(parallel)

    @nb.njit(cache=True, nogil=True, error_model="numpy", parallel=threaded)
    def kernel(U, F, bi, bj, ex, ey, r0, sx, sy, sr, ki, kj, A, par, st, sn, tau, Fth, shared_list, shared):
        nt = Fth.shape[0] if threaded else 1
        n = bi.shape[0]
        chunk = (n + nt - 1) // nt
        es = np.zeros(nt)
        ed = np.zeros(nt)
        for t in nb.prange(nt):
            Ft = Fth[t] if threaded else F
            if threaded:
                for q in range(shared_list.shape[0]):
                    Ft[shared_list[q], 0] = 0.0
                    Ft[shared_list[q], 1] = 0.0
                    Ft[shared_list[q], 2] = 0.0
            stored = 0.0
            dissipated = 0.0
            for b in range(t * chunk, min(n, (t + 1) * chunk)):
                i, j = bi[b], bj[b]
                exb, eyb, r = ex[b], ey[b], r0[b]
                dux = sx[b] * U[j, 0] - U[i, 0]
                duy = sy[b] * U[j, 1] - U[i, 1]
                rot = 0.5 * (U[i, 2] + sr[b] * U[j, 2])
                if corot:
                    dx, dy = r * exb + dux, r * eyb + duy
                    l = math.sqrt(dx * dx + dy * dy)
                    eps = (l - r) / r
                    gam = math.atan2(exb * dy - eyb * dx, exb * dx + eyb * dy) - rot
                    nx, ny, arm = dx / l, dy / l, r / l
                else:
                    eps = (dux * exb + duy * eyb) / r
                    gam = (duy * exb - dux * eyb) / r - rot
                    nx, ny, arm = exb, eyb, 1.0
                s_n, s_t = law(b, eps, gam, par, st)
                sn[b] = s_n
                tau[b] = s_t
                e_s, e_d = energy(b, s_n, s_t, par, st)
                vol = 0.5 * A * r * (ki[b] + kj[b])
                stored += e_s * vol
                dissipated += e_d * vol
                N, S = A * s_n, A * s_t * arm
                fx, fy, m = N * nx - S * ny, N * ny + S * nx, 0.5 * r * A * s_t
                if threaded:
                    Fi = Ft if shared[i] else F
                    Fj = Ft if shared[j] else F
                else:
                    Fi = F
                    Fj = F
                _scatter(Fi, Fj, i, j, ki[b], kj[b], sx[b], sy[b], sr[b], fx, fy, m)
            es[t] = stored
            ed[t] = dissipated
        if threaded:
            for q in range(shared_list.shape[0]):
                p = shared_list[q]
                for t in range(nt):
                    for d in range(3):
                        F[p, d] += Fth[t, p, d]
        return es.sum(), ed.sum()
    return kernel


def shared_particles(bi: np.ndarray, bj: np.ndarray, n_particles: int, threads: int) -> tuple[np.ndarray, np.ndarray]:
    """Particles touched by more than one thread's chunk of bonds (as `bond_kernel` splits them):
    (their indices, a per-particle 0/1 mask)."""
    n = len(bi)
    chunk = (n + threads - 1) // threads
    owners = np.zeros(n_particles, np.int64)
    for t in range(threads):
        touched = np.zeros(n_particles, bool)
        touched[bi[t * chunk:(t + 1) * chunk]] = True
        touched[bj[t * chunk:(t + 1) * chunk]] = True
        owners += touched
    mask = (owners > 1).astype(np.uint8)
    return np.flatnonzero(mask).astype(np.int64), mask


@nb.njit(cache=True, nogil=True, error_model="numpy")
def advance(U, V, F, inv_inertia, free, dt, first):
    """Central differences (leapfrog): a = F/m on free dofs; V holds v(n - 1/2) on entry.

    Returns the kinetic energy at t_n with v_n = v(n - 1/2) + dt/2 a_n; leaves V = v(n + 1/2) and
    U = u(n + 1). On the first step V holds v_0 and is first shifted to v(-1/2) = v_0 - dt/2 a_0.
    """
    ke = 0.0
    n, k = U.shape
    for p in range(n):
        for d in range(k):
            a = F[p, d] * inv_inertia[p, d] * free[p, d]
            if first:
                V[p, d] -= 0.5 * dt * a
            v_half = V[p, d] + 0.5 * dt * a
            ke += 0.5 * v_half * v_half / inv_inertia[p, d]
            V[p, d] += dt * a
            U[p, d] += dt * V[p, d]
    return ke


@nb.njit(cache=True, nogil=True, error_model="numpy")
def external_forces(F, U, dofs, base, factors, moving_pos, f_prev, u_prev):
    """Add the loads sum_k factors[k] base[k] on `dofs` into the flat F; the dofs at `moving_pos` are
    supports moving at a set velocity, whose reaction -F_internal does work. Returns the work
    increment 1/2 (f_prev + f) . (u - u_prev) (trapezoidal rule) and updates f_prev, u_prev."""
    work = 0.0
    for p in range(dofs.shape[0]):
        f = 0.0
        for k in range(factors.shape[0]):
            f += factors[k] * base[k, p]
        d = dofs[p]
        for q in range(moving_pos.shape[0]):
            if moving_pos[q] == p:
                f -= F[d]
        F[d] += f
        work += 0.5 * (f_prev[p] + f) * (U[d] - u_prev[p])
        f_prev[p] = f
        u_prev[p] = U[d]
    return work


def forces_numpy(U: np.ndarray, g: dict, A: float, E: np.ndarray, G: np.ndarray) -> np.ndarray:
    """Plain vectorised reference of `forces_small` for elastic springs (for tests)."""
    i, j = g["i"], g["j"]
    du_x = g["sx"] * U[j, 0] - U[i, 0]
    du_y = g["sy"] * U[j, 1] - U[i, 1]
    eps = (du_x * g["ex"] + du_y * g["ey"]) / g["r0"]
    gam = (du_y * g["ex"] - du_x * g["ey"]) / g["r0"] - 0.5 * (U[i, 2] + g["sr"] * U[j, 2])
    N, S = A * E * eps, A * G * gam
    f = np.column_stack([N * g["ex"] - S * g["ey"], N * g["ey"] + S * g["ex"], 0.5 * g["r0"] * S])
    F = np.zeros_like(U)
    s = np.column_stack([g["sx"], g["sy"], g["sr"]])
    sign = np.array([-1.0, -1.0, 1.0])
    for k in range(3):
        F[:, k] += np.bincount(i, g["ki"] * f[:, k], len(U))
        F[:, k] += np.bincount(j, sign[k] * g["kj"] * s[:, k] * f[:, k], len(U))
    return F
