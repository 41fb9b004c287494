"""Stable time step of central differences: dt_crit = 2 / omega_max (undamped), dt = safety * dt_crit.

omega_max^2 is the largest eigenvalue of M^-1 K with the initial (elastic) spring moduli. Rows of
K carry the per-particle factor c = 2d/n0 (K = C K_w, K_w = sum over bonds of w H_b, H_b >= 0 the
bond's Hessian, `bloch`), so omega_max^2 is that of the symmetric (C M^-1)^1/2 K_w (C M^-1)^1/2.

Which value applies when (`irregular` names the reason):

- Regular lattice (c, m, I and the moduli E, G the same for every particle and bond; the model's
  moment arm r0/2): the closed form, the bulk Bloch maximum `bloch.bloch_max` of the infinite lattice
  of the model's stencil (its zone maximum found by a grid and a local search; 0.03 s, plus a pass over
  the bonds for the stencil: 0.1 s CPU at 1.3e6 particles, 1 s at 1e7). It bounds the model's
  omega_max^2 from above: the model's bonds are a subset of the infinite lattice's with the same
  weights (free surfaces with the ghost or interior_n0 treatment, notches and supports only remove
  bonds or dofs, so K_w <= K_w,bulk and no Rayleigh quotient exceeds the bulk's), and a half model's
  mirror bonds give the symmetric modes of the whole one. The lattice approaches it as it grows:
  omega_bulk / omega_max - 1 <= 1.5 (Ar / D)^2 / n^2 for n particles across and the influence radius
  Ar (measured 1.08 to 1.41 / n^2 for Ar / D = 1 to 2, 3.47 / n^2 at 2.6; T1 at D = 20 mm: 0.2 %);
  tests/test_timestep_closed_form.py checks both against ARPACK.
- Otherwise (c varies: free surfaces with boundary `none` or `none_no_images`; several materials;
  weaken lines that scale E or G; the mass varies; a perturbed moment arm): ARPACK to 1e-8 plus its
  residual (from above) for models up to LANCZOS_DOFS dofs; above that (where the dense top of a
  large lattice's spectrum makes ARPACK's restarts take minutes) a plain Lanczos run of LANCZOS_STEPS
  steps, whose largest Ritz value theta plus its residual |beta_m s_m| bounds omega_max^2 from above;
  either capped by two rigorous upper bounds: the Bloch maximum with the largest c, E, G and the
  smallest m, I of the model, and the Gershgorin bound of the symmetric form (up to GERSHGORIN_DOFS).
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import eigh_tridiagonal
from scipy.sparse.linalg import LinearOperator, eigsh

from particle.core.scene import SceneError
from . import perturb
from .bloch import bloch_max, gershgorin_add, gershgorin_max
from .model import Model

LANCZOS_DOFS = 50_000       # every shipped scene and study run stays below (ARPACK, 1e-8)
DENSE_DOFS = 120           # at most this many dofs: a dense eigenvalue solve
CHUNK = 1 << 16            # entries of the Lanczos run's scratch vector
LANCZOS_STEPS = 200        # over-estimate of omega_max below 2e-4 on lattices of 3e3 to 1.3e4 particles
GERSHGORIN_DOFS = 3_000_000  # the Gershgorin bound's bond blocks above this would cost more than Lanczos
UNIFORM = 1e-12            # relative spread of c, m, I, E, G taken as uniform (n0 sums carry round-off)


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
    """omega_max [rad/s] of the model's elastic springs: the closed form on a regular lattice, else an
    eigenvalue run capped by rigorous bounds (module docstring); the path taken goes to
    `model.choices["stable_time_step"]`; 0 for a model without a bond (nothing to strain)."""
    if model.bonds.n == 0:
        model.choices["stable_time_step"] = "none: the model has no bond"
        return 0.0
    reason = irregular(model)
    bound = bulk_bound(model)
    if not reason:
        if not can_strain(model):
            model.choices["stable_time_step"] = "none: no free dof that a spring resists"
            return 0.0
        model.choices["stable_time_step"] = "closed form: bulk Bloch maximum of the regular lattice"
        return float(np.sqrt(bound))
    lam = eigen_estimate(model, tol)
    if perturb.factor("moment_arm") == 0.5:   # both bounds are of springs with the moment arm r0/2
        lam = min(lam, bound)
        if model.n_dofs <= GERSHGORIN_DOFS:
            lam = min(lam, gershgorin_bound(model))
    model.choices["stable_time_step"] = f"eigenvalue run capped by rigorous bounds: {reason}"
    return float(np.sqrt(max(lam, 0.0)))


def irregular(model: Model) -> str:
    """Why the closed form does not give omega_max ("" where it does: a regular lattice)."""
    if perturb.factor("moment_arm") != 0.5:
        return "the moment arm is not r0/2 (a perturbed model)"
    if _spread(model.bonds.c) > UNIFORM:
        return "c = 2d/n0 varies (free surfaces with boundary none, or notches)"
    if _spread(model.particles.inertia[:, 0]) > UNIFORM or _spread(model.particles.inertia[:, 2]) > UNIFORM:
        return "the particle mass varies (several materials)"
    moduli = np.concatenate([g.par[:, :2] for g in model.groups])
    if _spread(moduli[:, 0]) > UNIFORM or _spread(moduli[:, 1]) > UNIFORM:
        return "the spring moduli E, G vary (several materials or weaken lines)"
    return ""


def can_strain(model: Model) -> bool:
    """On a regular lattice (one E and G): whether a spring resists some free dof of a bonded particle,
    i.e. a free translation with E > 0, or any free dof with G > 0 (shear couples u and theta)."""
    E, G = (float(np.abs(np.concatenate([g.par[:, k] for g in model.groups])).max()) for k in (0, 1))
    free = np.ones(model.n_dofs, bool)
    free[model.fixed] = False
    free = free.reshape(-1, 3)
    bonded = np.zeros(len(free), bool)
    bonded[model.bonds.i] = bonded[model.bonds.j] = True
    return bool((E > 0.0 and free[bonded, :2].any()) or (G > 0.0 and free[bonded].any()))


def _spread(x: np.ndarray) -> float:
    """(max - min) / max |x| (0 for an empty or all-zero x)."""
    top = float(np.abs(x).max()) if len(x) else 0.0
    return float(np.ptp(x)) / top if top > 0.0 else 0.0


def stencil(model: Model) -> tuple[np.ndarray, np.ndarray]:
    """The lattice offsets (o and -o) of the model's bonds and the largest weight of each."""
    b, D = model.bonds, model.particles.spacing
    ox = np.rint(b.ex * b.r0 / D).astype(np.int64)
    oy = np.rint(b.ey * b.r0 / D).astype(np.int64)
    R = int(max(np.abs(ox).max(), np.abs(oy).max()))
    L = 2 * R + 1
    w = np.zeros(L * L)
    for sign in (1, -1):
        code = (sign * ox + R) * L + (sign * oy + R)
        w[code] = np.maximum(w[code], b.w)                      # one weight per offset on the lattice ...
        low = np.flatnonzero(w[code] < b.w)                     # ... else the largest of each
        np.maximum.at(w, code[low], b.w[low])
    keep = np.flatnonzero(w > 0.0)
    return np.column_stack([keep // L - R, keep % L - R]), w[keep]


def bulk_bound(model: Model) -> float:
    """The bulk Bloch maximum with the largest c, E, G and the smallest m, I of the model: an upper bound of
    its omega_max^2 (K_w grows with E and G bond by bond, M C^-1 shrinks with m / c; module docstring)."""
    offsets, w = stencil(model)
    moduli = np.concatenate([g.par[:, :2] for g in model.groups])
    inertia = model.particles.inertia
    return bloch_max(offsets, w, model.particles.spacing, model.area, float(moduli[:, 0].max()),
                     float(moduli[:, 1].max()), float(model.bonds.c.max()), float(inertia[:, 0].min()),
                     float(inertia[:, 2].min()))


def gershgorin_bound(model: Model) -> float:
    """The Gershgorin bound of (C M^-1)^1/2 K_w (C M^-1)^1/2 over the free dofs (held dofs' rows and
    columns removed): an upper bound of omega_max^2."""
    n = model.particles.n
    scale = np.sqrt(model.bonds.c[:, None] / model.particles.inertia)
    scale.ravel()[model.fixed] = 0.0
    diag, rows = np.zeros((n, 3, 3)), np.zeros((n, 3))
    for g in model.groups:
        for lo in range(0, g.n, CHUNK):
            pos = np.arange(lo, min(lo + CHUNK, g.n))
            bonds = g.table.take(g.index[pos])
            w = model.bonds.w[g.index[pos]]
            par = g.par[g.pid[pos]]
            gershgorin_add(diag, rows, bonds, w, np.where(model.bonds.image[g.index[pos]], 0.0, w), model.area,
                           par[:, 0], par[:, 1], scale)
    return gershgorin_max(diag, rows, scale)


def eigen_estimate(model: Model, tol: float = 1e-8) -> float:
    """omega_max^2 from the force kernel: dense below DENSE_DOFS, ARPACK to `tol` plus its residual
    |A x - lambda x| (an eigenvalue lies within it) up to LANCZOS_DOFS, above that the upper estimate of
    `lanczos_upper`."""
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
        return lanczos_upper(matvec, 3 * n)
    if 3 * n <= DENSE_DOFS:                   # ARPACK needs ncv > 1 and a non-zero operator
        K = np.column_stack([matvec(e).copy() for e in np.eye(3 * n)])
        return float(max(np.linalg.eigvalsh(0.5 * (K + K.T))[-1], 0.0))
    op = LinearOperator((3 * n, 3 * n), matvec=matvec, dtype=float)
    v0 = np.random.default_rng(0).standard_normal(3 * n)
    if not np.any(matvec(v0)):                # a zero operator (nothing free can strain): ARPACK would fail
        return 0.0
    lam, x = eigsh(op, k=1, which="LA", tol=tol, v0=v0, ncv=min(3 * n, 40))
    x = x[:, 0] / np.linalg.norm(x[:, 0])
    return float(lam[0] + np.linalg.norm(matvec(x) - lam[0] * x))     # + the residual: from above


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
