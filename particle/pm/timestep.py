"""Stable time step of central differences: dt_crit = 2 / omega_max (undamped), dt = safety * dt_crit.

omega_max^2 is the largest eigenvalue of M^-1 K with the initial (elastic) spring moduli. Rows of
K carry the per-particle factor c = 2d/n0 (K = C K_w, K_w symmetric), so the symmetric form
(C M^-1)^1/2 K_w (C M^-1)^1/2 is solved matrix-free with Lanczos, using the force kernel itself:
ARPACK to 1e-8 for models up to LANCZOS_DOFS dofs; above that (where the dense top of a large
lattice's spectrum makes ARPACK's restarts take minutes) a plain Lanczos run of LANCZOS_STEPS steps,
whose largest Ritz value theta plus its residual |beta_m s_m| bounds omega_max^2 from above.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import eigh_tridiagonal
from scipy.sparse.linalg import LinearOperator, eigsh

from particle.core.scene import SceneError
from .model import Model

LANCZOS_DOFS = 50_000       # every shipped scene and study run stays below (ARPACK, 1e-8)
DENSE_DOFS = 120           # at most this many dofs: a dense eigenvalue solve
CHUNK = 1 << 16            # entries of the Lanczos run's scratch vector
LANCZOS_STEPS = 200        # over-estimate of omega_max below 2e-4 on lattices of 3e3 to 1.3e4 particles


def lanczos_upper(matvec, n: int, steps: int | None = None, seed: int = 0) -> float:
    """Upper estimate theta_max + |beta_m s_m| of the largest eigenvalue of a symmetric operator from
    `steps` Lanczos steps without reorthogonalisation (the extreme Ritz value is unaffected by the
    loss of orthogonality; its residual bounds the distance to an eigenvalue)."""
    steps = LANCZOS_STEPS if steps is None else steps
    q = np.random.default_rng(seed).standard_normal(n)
    q /= np.linalg.norm(q)
    q_prev, tmp = np.zeros(n), np.empty(min(n, CHUNK))  # in place: two vectors beside the operator's own
    alpha, beta = [], []
    b = 0.0
    for _ in range(min(steps, n)):
        w = matvec(q)                              # the operator's buffer: consumed before the next call
        _subtract_scaled(w, b, q_prev, tmp)
        a = float(q @ w)
        _subtract_scaled(w, a, q, tmp)
        alpha.append(a)
        b = float(np.linalg.norm(w))
        beta.append(b)
        if b == 0.0:
            break
        q_prev, q = q, np.divide(w, b, out=q_prev)
    theta, s = eigh_tridiagonal(np.array(alpha), np.array(beta[:-1]), select="i",
                                select_range=(len(alpha) - 1, len(alpha) - 1))
    return float(theta[0] + abs(beta[-1] * s[-1, 0]))


def _subtract_scaled(w: np.ndarray, a: float, x: np.ndarray, tmp: np.ndarray) -> None:
    """w -= a x in place, through a scratch of CHUNK entries (the same roundings as w - a * x)."""
    for lo in range(0, len(w), len(tmp)):
        part = x[lo:lo + len(tmp)]
        w[lo:lo + len(part)] -= np.multiply(a, part, out=tmp[:len(part)])


def omega_max(model: Model, tol: float = 1e-8) -> float:
    groups = model.elastic_copy_groups()
    n = model.particles.n
    c3 = np.repeat(model.bonds.c, 3)
    sq = np.sqrt(c3 / model.particles.inertia.ravel())
    minus = np.divide(sq, c3, out=c3)
    minus[model.fixed] = 0.0
    np.negative(minus, out=minus)             # -sq / c on the free dofs, -0 on the held ones

    U, F = np.zeros((n, 3)), np.zeros((n, 3))
    Uf, Ff = U.reshape(-1), F.reshape(-1)

    def matvec(x):                            # -sq / c * F(sq * x on the free dofs), in F's buffer
        np.multiply(np.ravel(x), sq, out=Uf)
        Uf[model.fixed] = 0.0
        F.fill(0.0)
        model.internal_forces(U, F, groups, corotational=False, store=False)
        return np.multiply(minus, Ff, out=Ff)

    if 3 * n > LANCZOS_DOFS:
        return float(np.sqrt(lanczos_upper(matvec, 3 * n)))
    if 3 * n <= DENSE_DOFS:                   # ARPACK needs ncv > 1 and a non-zero operator
        K = np.column_stack([matvec(e).copy() for e in np.eye(3 * n)])
        return float(np.sqrt(max(np.linalg.eigvalsh(0.5 * (K + K.T))[-1], 0.0)))
    op = LinearOperator((3 * n, 3 * n), matvec=matvec, dtype=float)
    v0 = np.random.default_rng(0).standard_normal(3 * n)
    if not np.any(matvec(v0)):                # a zero operator (nothing free can strain): ARPACK would fail
        return 0.0
    lam = eigsh(op, k=1, which="LA", tol=tol, v0=v0, return_eigenvectors=False, ncv=min(3 * n, 40))[0]
    return float(np.sqrt(lam))


def stable_dt(model: Model) -> tuple[float, float]:
    """(dt, dt_crit): the scene's dt if given and stable, else safety * dt_crit; refuse dt > dt_crit."""
    refuse_immobile(model)
    w = omega_max(model)
    if not w > 0.0:
        raise SceneError("bodies", list(model.scene.bodies), "give springs that nothing can strain (no bond "
                         "between free particles): no stable time step; use a smaller spacing or more particles")
    dt_crit = 2.0 / w
    sol = model.scene.solver
    if sol.dt is not None:
        if sol.dt > dt_crit:
            raise SceneError("solver.dt", sol.dt, f"exceeds the stability limit 2/omega_max = {dt_crit:.6g} s; "
                             f"must be <= {dt_crit:.6g}")
        return sol.dt, dt_crit
    return sol.safety * dt_crit, dt_crit


def refuse_immobile(model: Model) -> None:
    """Refuse a model without a bond or without a free dof (nothing to integrate), naming the field."""
    scene = model.scene
    if model.bonds.n == 0:
        b = next(iter(scene.bodies.values()))
        raise SceneError(f"bodies.{b.name}.spacing", b.spacing,
                         f"gives {model.particles.n} particle(s) and no bond; at least two neighbouring particles "
                         "are needed")
    if len(model.fixed) >= model.n_dofs:
        raise SceneError("supports", list(scene.supports), "hold every dof of every particle: nothing can move")
