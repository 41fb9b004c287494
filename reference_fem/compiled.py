"""The FEM step compiled (numba): `solve.FemStepper.step`'s operations, in its order, over many steps in
one call, the probes' records (one sparse map over the state, `probes.ProbeMap`) and the energies inside.

A step: eps = B u (element by element), the material update per quadrature point (elastic sigma = D eps; von
Mises J2 by backward Euler: radial return in 3D, closest point in plane stress, perfect plasticity or
linear isotropic hardening, as `plasticity.j2_update` / `plasticity.j2_hardening`), f_ext = sum_l h_l(t) f_l
(the histories' factors of the call's steps computed before it, `load_factors`), f_int = B^T (w sigma) (element by element), f_app = f_int on held
DOFs else f_ext, W += (f_app + f_app_prev) . du / 2, a = (f_ext - f_int) / m, v_n = v_(n-1/2) + dt/2 a
(n > 0), K = v M_free v / 2, S = sum w sigma . (eps - eps_p) / 2, then v_(n+1/2) = v_n + dt/2 a,
du = dt v_(n+1/2), u += du. Every sum that feeds the motion runs in the Python step's order (scipy's CSR
products, `plasticity.voigt_product`, the elementwise updates), so u, v, sigma and the records of them are
equal bit for bit; the energies differ by the order of BLAS's dot products (1e-16 relative).

The crack band of a 2-D mesh (`damage.update`, `crack_band`): sbar = eps D, the band's weighted sums
of sbar (the element's, and each line of points across the band, the pairs' summed over both elements),
the normal axis, kappa per point from its line's band strain, the damage by the law's compiled curve
(`damage.damage_of`, which the Python step calls too), sigma = (1 - d) sbar and the dissipation; then the compressive-strength stop of
`solve.compression_limit` (the step is not done, as there; its message made in Python). Moving supports:
their held DOFs' v, vh and u from the ramp's factors of each step, computed before the call
(`motion_factors`, as `boundary.Motion`). Every sum in the order of the Python step's, so the motion,
kappa and damage are equal bit for bit.

What compiles is decided from the model before the loop (`python_reason`): the crack band of a 3-D
mesh (its band normal from an eigenvector), Cowper-Symonds rate dependence and rigid bodies keep the
Python step.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np
import scipy.sparse as sp

from particle.core.ramp import ramp, ramp_integral
from .damage import damage_of

ELASTIC, PERFECT, HARDENING, DAMAGE = 0, 1, 2, 3        # law codes of a group (`group_tables`)
NON_FINITE, CRUSHED = 1, 2                              # why `advance` stopped before the end
SQRT2 = math.sqrt(2.0)


def python_reason(scene, model) -> str:
    """'' where every feature of the model compiles, else why the run keeps the Python step."""
    if scene.rigid:
        return "rigid bodies (contact) step in Python"
    for g in model.groups:
        if g.kind == "damage" and model.fm.dim == 3:
            return f"materials.{g.material.name}: the crack band (concrete) of a 3-D mesh steps in Python"
        if g.kind == "damage" and len(np.unique(g.pairs)) != g.pairs.size:
            return f"materials.{g.material.name}: an element in two notch-tip bands steps in Python"
        if g.kind == "plastic" and g.material.params.get("rate_q", 0.0) > 0.0:
            return f"materials.{g.material.name}: Cowper-Symonds rate dependence steps in Python"
    return ""


def group_tables(model) -> tuple[np.ndarray, ...]:
    """(ptr, qps, kind, D, par) of the groups: group k holds quadrature points qps[ptr[k]:ptr[k+1]],
    law code kind[k], elastic matrix D[k] and par[k] = (E, nu, yield stress, hardening modulus)."""
    n_qp = len(model.w)
    qps = [np.arange(n_qp)[g.qps] for g in model.groups]
    ptr = np.concatenate([[0], np.cumsum([len(q) for q in qps])]).astype(np.int64)
    kind, par = [], []
    for g in model.groups:
        p = g.material.params
        H = p.get("hardening_modulus", 0.0) if g.kind == "plastic" else 0.0
        kind.append(ELASTIC if g.kind == "elastic" else DAMAGE if g.kind == "damage" else
                    HARDENING if H > 0.0 else PERFECT)
        par.append((g.material.E, g.material.nu, p.get("yield_stress", 0.0) if g.kind == "plastic" else 0.0, H))
    return (ptr, np.concatenate(qps).astype(np.int64), np.array(kind, np.int64),
            np.stack([g.D for g in model.groups]), np.array(par, float))


def damage_tables(model) -> tuple[np.ndarray, ...]:
    """(kptr, partner, lines, dpar) of the crack-band groups: group k's elements are kptr[k]:kptr[k+1] of
    the end-to-end element tables (empty for other groups), its kappa per point the same elements' n_qp
    values each (`kappa_of` / `set_kappa` move it to and from `PlasticState.kappa`), partner
    the other element of its pair (group-local) or -1, lines (2, n_lines, n_per_line) the points of the
    lines across the band per axis (`damage.band_lines`), dpar[k] = (e0, delta, law code, e0, delta of
    the pair law (band 2 h), E, compressive strength)."""
    n = [g.n_el if g.kind == "damage" else 0 for g in model.groups]
    kptr = np.concatenate([[0], np.cumsum(n)]).astype(np.int64)
    partner = np.full(kptr[-1], -1, np.int64)
    dpar = np.zeros((len(model.groups), 7))
    lines = np.zeros((2, 1, 1), np.int64)
    for k, g in enumerate(model.groups):
        if g.kind != "damage":
            continue
        pair = g.law_pair or g.law
        dpar[k] = (g.law.e0, g.law.delta, g.law.code, pair.e0, pair.delta, g.law.E,
                   g.material.params["compressive_strength"])
        partner[kptr[k] + g.pairs[:, 0]], partner[kptr[k] + g.pairs[:, 1]] = g.pairs[:, 1], g.pairs[:, 0]
        lines = np.stack(g.lines).astype(np.int64)
    return kptr, partner, lines, dpar


def kappa_of(model, kappa: dict) -> np.ndarray:
    """The crack-band groups' kappa (dict group -> (n_el, n_qp)) end to end, as `damage_tables`' kptr."""
    return np.concatenate([np.zeros(0)] + [kappa[k].ravel() for k, g in enumerate(model.groups)
                                           if g.kind == "damage"])


def set_kappa(model, kappa: dict, flat: np.ndarray) -> None:
    """`kappa_of` undone: each group's slice of flat copied back into the dict."""
    start = 0
    for k, g in enumerate(model.groups):
        if g.kind == "damage":
            n = kappa[k].size
            kappa[k] = flat[start:start + n].reshape(kappa[k].shape).copy()
            start += n


def motion_tables(model) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(dofs, velocity, motion index) of every moving support's held DOFs (`boundary.Motion`)."""
    mo = model.motions or []
    return (_cat([m.dofs for m in mo], np.int64), _cat([m.velocity for m in mo], float),
            _cat([np.full(len(m.dofs), k) for k, m in enumerate(mo)], np.int64))


def _cat(parts: list, dtype) -> np.ndarray:
    return np.concatenate([np.zeros(0, dtype)] + [np.asarray(p, dtype) for p in parts])


def motion_factors(motions: list, n0: int, k: int, dt: float) -> np.ndarray:
    """(k, n_motions, 3) ramp factors of steps n0 .. n0 + k - 1, t = n dt: r(t), R(t), R(t + dt)
    (`boundary.Motion.speed` and `displacement`, particle.core.ramp)."""
    out = np.zeros((k, len(motions or []), 3))
    for s in range(k):
        t = (n0 + s) * dt
        for j, m in enumerate(motions or []):
            out[s, j] = ramp(t, m.ramp), ramp_integral(t, m.ramp), ramp_integral(t + dt, m.ramp)
    return out


def load_factors(loads: list, n0: int, k: int, dt: float) -> np.ndarray:
    """(k, n_loads) history factors of steps n0 .. n0 + k - 1 (t = n dt), by the scene's own histories."""
    return np.array([[h(n * dt) for _, h in loads] for n in range(n0, n0 + k)], float).reshape(k, len(loads))


def csr(A: sp.csr_matrix) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(indptr, indices, data) of A, 32-bit indices where they fit (less memory traffic)."""
    A = sp.csr_matrix(A)
    index = np.int32 if max(A.nnz, *A.shape) < 2 ** 31 else np.int64
    return A.indptr.astype(index), A.indices.astype(index), A.data.astype(float)


def element_tables(model) -> tuple[np.ndarray, np.ndarray]:
    """(Be, dofs): each element's strain blocks (n_el, n_qp, ncomp, n_local) and global DOFs (n_el,
    n_local), the local DOFs sorted by global DOF, so that a row of B summed over them runs in the
    column order of the CSR product and a DOF of B^T collects (element, point, component) in row order."""
    from .operators import element_dofs, element_strain_matrices
    fm = model.fm
    Be, dofs = element_strain_matrices(fm), element_dofs(fm)
    order = np.argsort(dofs, axis=1, kind="stable")
    Be = np.ascontiguousarray(np.take_along_axis(Be, order[:, None, None, :], axis=3))
    return Be, np.ascontiguousarray(np.take_along_axis(dofs, order, axis=1)).astype(np.int64)


@nb.njit(cache=True, nogil=True)
def strains(Be, dofs, u, eps):
    """eps = B u, element by element (B's rows are (element, point, component)), each row summed over
    the element's DOFs in order."""
    ne, nq, nc, nl = Be.shape
    rows, out = Be.reshape(ne, nq * nc, nl), eps.reshape(ne, nq * nc)
    ue = np.empty(nl)
    for e in range(ne):
        for j in range(nl):
            ue[j] = u[dofs[e, j]]
        for r in range(nq * nc):
            s = 0.0
            for j in range(nl):
                s += rows[e, r, j] * ue[j]
            out[e, r] = s


@nb.njit(cache=True, nogil=True)
def forces(Be, dofs, w, sigma, f):
    """f = B^T (w sigma), element by element: each DOF sums its terms in B's row order, as the CSR
    product of B^T does (the element's DOFs held locally between their load and store)."""
    ne, nq, nc, nl = Be.shape
    fe = np.empty(nl)
    f[:] = 0.0
    for e in range(ne):
        for j in range(nl):
            fe[j] = f[dofs[e, j]]
        for q in range(nq):
            r = e * nq + q
            for c in range(nc):
                ws = w[r] * sigma[r, c]
                for j in range(nl):
                    fe[j] += Be[e, q, c, j] * ws
        for j in range(nl):
            f[dofs[e, j]] = fe[j]


@nb.njit(cache=True, nogil=True, inline="always")
def trial(e, ep, D, q, nc, out):
    """out = (eps_q - eps_p,q) D."""
    for c in range(nc):
        s = 0.0
        for k in range(nc):
            s += (e[q, k] - ep[q, k]) * D[k, c]
        out[c] = s


@nb.njit(cache=True, nogil=True)
def plane_stress_perfect(sigma, ep, ebar, qs, E, nu, sy, w):
    """`plasticity._plane_stress` on the points qs (sigma[qs]: their trial stresses, overwritten), its
    Newton iterations over the yielding points together until every one has converged, as there;
    ebar advanced; returns sum w d(ebar)."""
    G = E / (2.0 * (1.0 + nu))
    r2 = sy * sy / 3.0
    tol = 1e-14
    al, be = E / (3.0 * (1.0 - nu)), 2.0 * G
    n = len(qs)
    yq, a, AB = np.empty(n, np.int64), np.empty((n, 3)), np.empty((n, 2))
    m = 0
    for q in qs:
        a1, a2, a3 = (sigma[q, 0] + sigma[q, 1]) / SQRT2, (sigma[q, 1] - sigma[q, 0]) / SQRT2, sigma[q, 2]
        if 0.5 * (a1 * a1 / 3.0 + a2 * a2 + 2.0 * a3 * a3) - r2 > tol * r2:
            yq[m], a[m, 0], a[m, 1], a[m, 2] = q, a1, a2, a3
            AB[m, 0], AB[m, 1] = a1 * a1 / 3.0, a2 * a2 + 2.0 * a3 * a3
            m += 1
    x = np.zeros(m)
    for _ in range(60):
        done = True
        for j in range(m):
            ca, cb = 1.0 + al * x[j], 1.0 + be * x[j]
            if not abs(0.5 * (AB[j, 0] / (ca * ca) + AB[j, 1] / (cb * cb)) - r2) <= tol * r2:
                done = False
                break
        if done:
            break
        for j in range(m):
            ca, cb = 1.0 + al * x[j], 1.0 + be * x[j]
            fx = 0.5 * (AB[j, 0] / (ca * ca) + AB[j, 1] / (cb * cb)) - r2
            x[j] -= fx / -(al * AB[j, 0] / (ca * ca * ca) + be * AB[j, 1] / (cb * cb * cb))
    acc = 0.0
    for j in range(m):
        q = yq[j]
        _plane_stress_finish(sigma[q], ep, q, a[j, 0], a[j, 1], a[j, 2], 1.0 + al * x[j], 1.0 + be * x[j], x[j])
        de = x[j] * (2.0 / 3.0) * sy
        acc += w[q] * de
        ebar[q] += de
    return acc


@nb.njit(cache=True, nogil=True, inline="always")
def _plane_stress_finish(s, ep, q, a1, a2, a3, ca, cb, x):
    """The stress of the return x and eps_p += x (s P), P = [[2, -1, 0], [-1, 2, 0], [0, 0, 6]] / 3."""
    b1, b2, b3 = a1 / ca, a2 / cb, a3 / cb
    s[0], s[1], s[2] = (b1 - b2) / SQRT2, (b1 + b2) / SQRT2, b3
    ep[q, 0] += x * (s[0] * (2.0 / 3.0) + s[1] * (-1.0 / 3.0))
    ep[q, 1] += x * (s[0] * (-1.0 / 3.0) + s[1] * (2.0 / 3.0))
    ep[q, 2] += x * (s[2] * 2.0)


@nb.njit(cache=True, nogil=True)
def mises3(s):
    """(von Mises stress, mean stress) of a 3D Voigt stress."""
    p = (s[0] + s[1] + s[2]) / 3.0
    d0, d1, d2 = s[0] - p, s[1] - p, s[2] - p
    return math.sqrt(1.5 * (d0 * d0 + d1 * d1 + d2 * d2) + 3.0 * (s[3] * s[3] + s[4] * s[4] + s[5] * s[5])), p


@nb.njit(cache=True, nogil=True, inline="always")
def _radial_finish(s, ep, q, p, qt, d, scale):
    """eps_p += d n (n = 1.5 s_dev / qt, engineering shear), s_dev scaled by `scale`."""
    for c in range(6):
        dev = s[c] - p if c < 3 else s[c]
        n = 1.5 * dev / qt
        ep[q, c] += d * (2.0 * n if c >= 3 else n)
        s[c] = dev * scale + p if c < 3 else dev * scale


@nb.njit(cache=True, nogil=True)
def radial_perfect(s, ep, q, E, nu, sy):
    """`plasticity._radial_return` at one point; returns d(ebar)."""
    G = E / (2.0 * (1.0 + nu))
    qt, p = mises3(s)
    if not qt > sy:
        return 0.0
    d = (qt - sy) / (3.0 * G)
    _radial_finish(s, ep, q, p, qt, d, sy / qt)
    return d


@nb.njit(cache=True, nogil=True)
def plane_stress_q(A, Bq, al, be, x):
    """(q, dq/dx) of the plane-stress return at x."""
    ca, cb = 1.0 + al * x, 1.0 + be * x
    qq = math.sqrt(1.5 * (A / (ca * ca) + Bq / (cb * cb)))
    return qq, 1.5 * -2.0 * (al * A / (ca * ca * ca) + be * Bq / (cb * cb * cb)) / (2.0 * qq)


@nb.njit(cache=True, nogil=True)
def hardening(s, ep, q, E, nu, sy, H, eb, nc):
    """`plasticity.j2_hardening` without rate dependence at one point (bracketed Newton from the upper
    bound, a bisection where Newton leaves the bracket); returns (d(ebar), flow stress)."""
    G = E / (2.0 * (1.0 + nu))
    flow = sy + H * eb
    if nc == 6:
        qt, p = mises3(s)
    else:
        qt = math.sqrt(max(s[0] * s[0] + s[1] * s[1] - s[0] * s[1] + 3.0 * (s[2] * s[2]), 0.0))
        p = 0.0
    if not qt > flow * (1.0 + 1e-14):
        return 0.0, flow
    lo = 0.0
    if nc == 6:
        hi = (qt - sy - H * eb) / (3.0 * G)
    else:
        a1, a2, a3 = (s[0] + s[1]) / SQRT2, (s[1] - s[0]) / SQRT2, s[2]
        A, Bq = a1 * a1 / 3.0, a2 * a2 + 2.0 * a3 * a3
        al, be = E / (3.0 * (1.0 - nu)), 2.0 * G
        hi = (qt / (sy + H * eb) - 1.0) / min(al, be)
    x = hi
    for _ in range(200):
        if nc == 6:
            r, dr = qt - 3.0 * G * x - (sy + H * (eb + x)), -3.0 * G - H
        else:
            qq, dq = plane_stress_q(A, Bq, al, be, x)
            d = (2.0 / 3.0) * x * qq
            r, dr = qq - (sy + H * (eb + d)), dq - H * (2.0 / 3.0) * (qq + x * dq)
        if abs(r) <= 1e-12 * qt:
            break
        if r > 0.0:
            lo = x
        if r < 0.0:
            hi = x
        xn = x - r / dr
        x = 0.5 * (lo + hi) if (not math.isfinite(xn)) or xn <= lo or xn >= hi else xn
    if nc == 6:
        _radial_finish(s, ep, q, p, qt, x, 1.0 - 3.0 * G * x / qt)
        d = x
    else:
        _plane_stress_finish(s, ep, q, a1, a2, a3, 1.0 + al * x, 1.0 + be * x, x)
        d = (2.0 / 3.0) * x * plane_stress_q(A, Bq, al, be, x)[0]
    return d, sy + H * (eb + d)


@nb.njit(cache=True, nogil=True)
def crack_band(eps, eps_prev, sigma, dmg, qs, D, w, kappa, partner, lines, par):
    """`damage.update` on the points qs of one 2-D crack-band group (element-major), kappa (per point) and
    partner (per element) its slices, par its row of `damage_tables`' dpar: sigma = (1 - d) sbar, dmg and
    eps_prev set, kappa advanced; returns the dissipation [J]."""
    n_el, nc = len(partner), 3
    n_qp = len(qs) // n_el
    n_ax, n_lines, n_per = lines.shape
    e0, delta, law, e0p, deltap, E = par[0], par[1], int(par[2]), par[3], par[4], par[5]
    msum, ysum = np.zeros((n_el, nc)), np.zeros(n_el * n_qp)
    lsum, lw = np.zeros((n_el, n_ax, n_lines, nc)), np.zeros((n_el, n_ax, n_lines))
    for e in range(n_el):
        for j in range(n_qp):
            q = qs[e * n_qp + j]
            e0_, e1_, e2_ = eps[q, 0], eps[q, 1], eps[q, 2]
            y = 0.0
            for c in range(nc):
                sigma[q, c] = ((0.0 + e0_ * D[0, c]) + e1_ * D[1, c]) + e2_ * D[2, c]
                msum[e, c] += w[q] * sigma[q, c]
                y += sigma[q, c] * eps_prev[q, c]
            ysum[e * n_qp + j] = w[q] * (0.5 * y)
        for a in range(n_ax):
            for l in range(n_lines):
                for p in range(n_per):
                    q = qs[e * n_qp + lines[a, l, p]]
                    lw[e, a, l] += w[q]
                    for c in range(nc):
                        lsum[e, a, l, c] += w[q] * sigma[q, c]
    for e in range(n_el):                           # a pair's sums over both elements
        f = partner[e]
        if f > e:
            for c in range(nc):
                msum[e, c] = msum[f, c] = msum[e, c] + msum[f, c]
            for a in range(n_ax):
                for l in range(n_lines):
                    lw[e, a, l] = lw[f, a, l] = lw[e, a, l] + lw[f, a, l]
                    for c in range(nc):
                        lsum[e, a, l, c] = lsum[f, a, l, c] = lsum[e, a, l, c] + lsum[f, a, l, c]
    diss = 0.0
    for e in range(n_el):
        a = 1 if msum[e, 0] - msum[e, 1] < 0.0 else 0
        e0_, de_ = (e0p, deltap) if partner[e] >= 0 else (e0, delta)
        for l in range(n_lines):
            m0, m1, m2 = lsum[e, a, l, 0] / lw[e, a, l], lsum[e, a, l, 1] / lw[e, a, l], lsum[e, a, l, 2] / lw[e, a, l]
            half = 0.5 * (m0 - m1)
            strain = max(0.5 * (m0 + m1) + math.sqrt(half * half + m2 * m2), 0.0) / E
            for p in range(n_per):
                i = e * n_qp + lines[a, l, p]
                q = qs[i]
                k_old = kappa[i]
                kappa[i] = max(k_old, strain)
                d = damage_of(kappa[i], e0_, de_, law)
                diss += ysum[i] * (d - damage_of(k_old, e0_, de_, law))
                dmg[q] = d
                for c in range(nc):
                    sigma[q, c] = sigma[q, c] * (1.0 - d)
                    eps_prev[q, c] = eps[q, c]
    return diss


@nb.njit(cache=True, nogil=True)
def crushed(sigma, qs, fc):
    """`solve.compression_limit` on one crack-band group: True where a point's smallest principal stress
    is below -fc (the same bound first: 3 max |component| <= fc passes)."""
    big = 0.0
    for q in qs:
        for c in range(sigma.shape[1]):
            big = max(big, abs(sigma[q, c]))
    if 3.0 * big <= fc:
        return False
    for q in qs:
        a0, a1, a2 = -sigma[q, 0], -sigma[q, 1], -sigma[q, 2]
        half = 0.5 * (a0 - a1)
        if -(0.5 * (a0 + a1) + math.sqrt(half * half + a2 * a2)) < -fc:
            return True
    return False


@nb.njit(cache=True, nogil=True)
def materials(eps, sigma, ep, ebar, w, gptr, gqp, gkind, gD, gpar, band):
    """sigma from eps at every point, the plastic and crack-band state advanced; returns (the step's
    dissipation [J], True if a crack-band point passed its compressive strength)."""
    kptr, partner, lines, dpar, kappa, dmg, eps_prev = band
    nc = sigma.shape[1]
    s = np.empty(nc)
    diss = 0.0
    crush = False
    for g in range(len(gkind)):
        D, kind = gD[g], gkind[g]
        E, nu, sy, H = gpar[g, 0], gpar[g, 1], gpar[g, 2], gpar[g, 3]
        qs = gqp[gptr[g]:gptr[g + 1]]
        if kind == DAMAGE:
            k0, k1 = kptr[g], kptr[g + 1]
            per = len(qs) // (k1 - k0)
            diss += crack_band(eps, eps_prev, sigma, dmg, qs, D, w, kappa[k0 * per:k1 * per], partner[k0:k1], lines,
                               dpar[g])
            crush = crush or crushed(sigma, qs, dpar[g, 6])
            continue
        if kind == ELASTIC and nc == 3:       # sigma = eps D (eps_p = 0), summed as `plasticity.voigt_product`
            d00, d01, d02, d10, d11, d12, d20, d21, d22 = D[0, 0], D[0, 1], D[0, 2], D[1, 0], D[1, 1], D[1, 2], \
                D[2, 0], D[2, 1], D[2, 2]
            for q in qs:
                e0, e1, e2 = eps[q, 0], eps[q, 1], eps[q, 2]
                sigma[q, 0] = ((0.0 + e0 * d00) + e1 * d10) + e2 * d20
                sigma[q, 1] = ((0.0 + e0 * d01) + e1 * d11) + e2 * d21
                sigma[q, 2] = ((0.0 + e0 * d02) + e1 * d12) + e2 * d22
            continue
        if kind == ELASTIC:
            for q in qs:
                for c in range(nc):
                    acc = 0.0
                    for k in range(nc):
                        acc += eps[q, k] * D[k, c]
                    sigma[q, c] = acc
            continue
        acc = 0.0
        for q in qs:
            trial(eps, ep, D, q, nc, s)
            if kind == PERFECT and nc == 6:
                de = radial_perfect(s, ep, q, E, nu, sy)
                acc += w[q] * de
                ebar[q] += de
            elif kind == HARDENING:
                de, flow = hardening(s, ep, q, E, nu, sy, H, ebar[q], nc)
                acc += w[q] * (flow * de)
                ebar[q] += de
            for c in range(nc):
                sigma[q, c] = s[c]
        if kind == PERFECT and nc == 3:
            acc = plane_stress_perfect(sigma, ep, ebar, qs, E, nu, sy, w)
        diss += sy * acc if kind == PERFECT else acc
    return diss, crush


@nb.njit(cache=True, nogil=True)
def record(P, offsets, blocks, row):
    """row = P z, z the state blocks (u, v, eps, sigma, f_int, f_ext, energies) end to end (`ProbeMap`)."""
    p, i, x = P
    for r in range(len(p) - 1):
        s = 0.0
        for k in range(p[r], p[r + 1]):
            col = i[k]
            b = 0
            while col >= offsets[b + 1]:
                b += 1
            s += x[k] * blocks[b][col - offsets[b]]
        row[r] = s


@nb.njit(cache=True, nogil=True)
def advance(k, n0, dt, u, v, vh, du, f_app_prev, sigma, eps_p, ebar, energy, series, ops, loads, groups,
            band, motion, rsteps, P, offsets, rec):
    """k steps from step n0 (the module doc's update); the state of step n0 + rsteps[j] into rec[j] (the
    probe map P). series[s] = (kinetic, strain, dissipated, external) after step n0 + s. band: the
    crack-band tables and state (`damage_tables`, kappa, damage, eps_prev); motion: (dofs, velocity,
    motion index, `motion_factors`). Returns (steps done, 0, or NON_FINITE if the next step's energy went
    non-finite, CRUSHED if a crack-band point passed its compressive strength: that step is not done,
    its series row is)."""
    Be, edofs, w, minv, m_free, fixed = ops
    lvec, factors = loads
    gptr, gqp, gkind, gD, gpar = groups
    mdofs, mvel, mix, mfac = motion
    n_dofs, nc = len(u), sigma.shape[1]
    eps = np.empty(sigma.shape)
    f_int, fext, a = np.empty(n_dofs), np.empty(n_dofs), np.empty(n_dofs)
    eflat, sflat = eps.reshape(-1), sigma.reshape(-1)
    half = 0.5 * dt
    r = 0
    for s in range(k):
        n = n0 + s
        strains(Be, edofs, u, eps)
        diss, crush = materials(eps, sigma, eps_p, ebar, w, gptr, gqp, gkind, gD, gpar, band)
        energy[2] += diss
        fext[:] = 0.0
        for l in range(factors.shape[1]):
            h = factors[s, l]
            if h != 0.0:
                for i in range(n_dofs):
                    fext[i] += h * lvec[l, i]
        forces(Be, edofs, w, sigma, f_int)
        ext = 0.0
        for i in range(n_dofs):
            fa = f_int[i] if fixed[i] else fext[i]
            ext += (fa + f_app_prev[i]) * du[i]
        energy[3] += 0.5 * ext
        for i in range(n_dofs):
            a[i] = (fext[i] - f_int[i]) * minv[i]
            if n > 0:
                v[i] = vh[i] + half * a[i]
        for j in range(len(mdofs)):
            v[mdofs[j]] = mvel[j] * mfac[s, mix[j], 0]
        kin = 0.0
        for i in range(n_dofs):
            kin += m_free[i] * (v[i] * v[i])
        energy[0] = 0.5 * kin
        se = 0.0
        for q in range(len(w)):
            acc = 0.0
            for c in range(nc):
                acc += sigma[q, c] * (eps[q, c] - eps_p[q, c])
            se += w[q] * acc
        energy[1] = 0.5 * se
        energy[4] = energy[0] + energy[1] + energy[2] - energy[3]
        for c in range(4):
            series[s, c] = energy[c]
        if not math.isfinite(energy[0] + energy[1] + energy[3]):
            return s, NON_FINITE
        if crush:
            return s, CRUSHED
        if r < len(rsteps) and rsteps[r] == s:
            record(P, offsets, (u, v, eflat, sflat, f_int, fext, energy), rec[r])
            r += 1
        for i in range(n_dofs):
            vh[i] = v[i] + half * a[i]
            du[i] = vh[i] * dt
            u[i] += du[i]
            f_app_prev[i] = f_int[i] if fixed[i] else fext[i]
        for j in range(len(mdofs)):
            d, x = mdofs[j], mvel[j]
            vh[d] = (x * mfac[s, mix[j], 2] - x * mfac[s, mix[j], 1]) / dt
            du[d] = vh[d] * dt
            u[d] = x * mfac[s, mix[j], 2]
    return k, 0
