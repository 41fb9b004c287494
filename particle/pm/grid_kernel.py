"""Compiled structured-lattice kernel: the bond forces of one group from its lattice slots (`grid`).

Per bond of offset o from site k to j = k + s_o (e = e_o, t = (-e_y, e_x), r = r_o), the same
strains, spring law and forces as `kernels._bond_kernel`:

    du = U[j] - U[k],  eps = du.e / r,  gam = du.t / r - (theta_k + theta_j) / 2      (small)
    f = (N e + S t, (r/2) S),  N = A sigma(eps),  S = A tau(gam)
    F_k += c_k w_o f,  F_j += c_j w_o (-f_x, -f_y, f_m)

A law without state (elastic) in small kinematics runs in gather form: every site sums c_k w_o f
over all 2H offsets, each bond evaluated from both ends (the two evaluations are equal bit for bit:
du, e and t change sign together), so a site writes only its own F and the loop over sites is a
straight, vectorised gather over contiguous rows; a step that stores stresses writes them from the
half offsets (each bond once, at its lower site) in the same pass. The others (laws with state,
corotational) evaluate each bond once (half offsets), storing its force in `buf`, then gather F
from `buf` in a second pass. Both passes run over blocks of sites, in parallel
when threaded, and sum every F entry in the same order whatever the thread count. Image bonds run
after as a bond list of their own (acting on their real particle only; `images` maps each to its
position in the group, for its state and stresses).
"""
from __future__ import annotations

import functools
import math

import numba as nb
import numpy as np
from numba.extending import overload

from . import perturb
from .grid import BLOCK
from .kernels import finish_step, literal_values, record_energies, record_state, record_stresses
from .laws import LAWS
from .laws import get as get_law
from .laws import law_energy, law_stress
from .laws.elastic import elastic_energy, elastic_stress
from .materials import ELASTIC

STATELESS = (ELASTIC,)     # laws the gather form evaluates (twice per bond; `_make_slots`)


def two_pass(law: str, corotational: bool) -> bool:
    """Whether the kernel runs the two-pass form (and needs the group's force buffer), not the gather form."""
    return law not in STATELESS or bool(corotational)


def known(law: str) -> bool:
    """Whether the structured kernel implements this law: every registered law (the kernel calls it
    through the registry, `laws.law_stress` / `law_energy`, by its name)."""
    return law in LAWS


@nb.njit(inline="always", error_model="numpy")
def _strain_small(dux, duy, rot, exb, eyb, r):
    """(eps, gam) of a bond in small kinematics (module docstring)."""
    inv_r = 1.0 / r
    return (dux * exb + duy * eyb) * inv_r, (duy * exb - dux * eyb) * inv_r - rot


@nb.njit(inline="always", error_model="numpy")
def _strain(corot, dux, duy, rot, exb, eyb, r):
    """(eps, gam, force axes nx, ny, shear arm factor) of a bond; corotational: in the current bond frame."""
    if corot:
        dx, dy = r * exb + dux, r * eyb + duy
        l = math.sqrt(dx * dx + dy * dy)
        return (l - r) / r, math.atan2(exb * dy - eyb * dx, exb * dx + eyb * dy) - rot, dx / l, dy / l, r / l
    eps, gam = _strain_small(dux, duy, rot, exb, eyb, r)
    return eps, gam, exb, eyb, 1.0


@nb.njit(inline="always", error_model="numpy")
def _bond_strain(corot, U, k, j, sgx, sgy, sgr, exb, eyb, r):
    """(eps, gam, force axes nx, ny, shear arm factor) of the bond k -> s U[j]."""
    dux = sgx * U[j, 0] - U[k, 0]
    duy = sgy * U[j, 1] - U[k, 1]
    rot = 0.5 * (U[k, 2] + sgr * U[j, 2])
    return _strain(corot, dux, duy, rot, exb, eyb, r)


@nb.njit(inline="always", error_model="numpy")
def _bond_force(half, A, r, nx, ny, arm, s_n, s_t):
    """(fx, fy, m) of a bond from its stresses (the spring law is called between `_bond_strain` and this,
    in the kernel itself, where the law's name is a compile-time constant)."""
    N, S = A * s_n, A * s_t * arm
    return N * nx - S * ny, N * ny + S * nx, half * r * A * s_t


def _make_slots(uniform: bool):
    """The gather form over one offset's contiguous run of sites for the elastic law (the one law in
    STATELESS) in small kinematics; `uniform` (one parameter row) bound at compile time. A separate
    function, so that the loop vectorises: rows k (uxk...) and k + s (uxj...), slot codes cds, factors
    c_k; adds c_k w_o f and the stored energy into ax, ay, am, ae; `store` (a half offset's run):
    writes each bond's stresses into sn, tau at its index in bnd (kept densely in the caller's scratch
    rows tsn, ttau in the loop, scattered after it)."""
    @nb.njit(cache=True, nogil=True, error_model="numpy")
    def slots(uxk, uyk, utk, uxj, uyj, utj, cds, cks, ax, ay, am, ae, w, exb, eyb, r, half, A, par, st, store, bnd,
              tsn, ttau, sn, tau):
        m = np.uint64(cds.shape[0])
        for t in range(m):      # unsigned: no wrap-around test per access
            cd = cds[t]
            if uniform:
                p = np.uint32(0)
            else:
                p = np.uint32(cd - 1) if cd > 0 else np.uint32(0)
            eps, gam = _strain_small(uxj[t] - uxk[t], uyj[t] - uyk[t], 0.5 * (utk[t] + utj[t]), exb, eyb, r)
            s_n, s_t = elastic_stress(t, p, eps, gam, par, st, 0.0)
            e_s = elastic_energy(t, p, eps, gam, s_n, s_t, par, st)[0]
            tsn[t] = s_n
            ttau[t] = s_t
            N, Sh = A * s_n, A * s_t
            kk = cks[t] * w if cd > 0 else 0.0
            ax[t] += kk * (N * exb - Sh * eyb)
            ay[t] += kk * (N * eyb + Sh * exb)
            am[t] += kk * (half * r * A * s_t)
            ae[t] += e_s * (0.5 * A * r * kk)
        if store:
            for t in range(m):
                if cds[t] > 0:
                    b = np.uint32(bnd[t])
                    sn[b] = tsn[t]
                    tau[b] = ttau[t]
    return slots


# module globals, so that the kernels calling them keep only plain values in their closure cells
# (numba's on-disk cache keys on them) and load them from the cache too
_SLOTS_ONE_ROW = _make_slots(True)
_SLOTS_ROWS = _make_slots(False)


def grid_kernel(law: str, corotational: bool = False, parallel: bool = False):
    """The compiled kernel of `_grid_kernel` for the registered law named `law` (`laws.UnknownLaw` before
    anything compiles if none is), with the model's moment arm (r0/2, or the test hook's)."""
    return _grid_kernel(get_law(law).name, bool(corotational), bool(parallel), perturb.factor("moment_arm"))


def grid_forces(name, corot, threaded, keep, half, U, F, dt, lo, hi, shift, gex, gey, gr0, gw, c, code, bond, images,
                buf, bi, bj, ex, ey, r0, sx, sy, sr, ki, kj, pid, A, par, st, sn, tau):
    """Compiled code only: add the forces and moments of one group on the lattice at U into F and
    return its (stored, dissipated) energy [J] (module docstring): the gather form where the law
    (`name`) and kinematics (`corot`, compile-time constants) allow (`two_pass`), else the two-pass
    form, then the image bonds; `keep`: write sn, tau. Not inlined, so that its compiled body is
    shared by every kernel calling it with the same law and flags (`kernels.group_forces`)."""
    raise NotImplementedError


def grid_forces_threaded(name, corot, threaded, keep, half, U, F, dt, lo, hi, shift, gex, gey, gr0, gw, c, code, bond,
                         images, buf, bi, bj, ex, ey, r0, sx, sy, sr, ki, kj, pid, A, par, st, sn, tau):
    """`grid_forces` compiled with numba's parallel option, its blocks of sites on the threads."""
    raise NotImplementedError


def image_forces(name, corot, keep, half, U, F, dt, images, bi, bj, ex, ey, r0, sx, sy, sr, ki, kj, pid, A, par, st,
                 sn, tau):
    """Compiled code only: add the forces of one group's image bonds at U into F, a bond list of their own
    (acting on their real particle i only, kj = 0; `images` maps each to its position in the group, for
    its state and stresses), and return their (stored, dissipated) energy [J]. Not inlined: one compiled
    body per law (`name`) and kinematics (`corot`), shared by the structured kernel and every generated
    one (which would otherwise compile the whole structured kernel for its image bonds)."""
    raise NotImplementedError


@overload(image_forces, prefer_literal=True)
def _image_forces(name, corot, keep, half, U, F, dt, images, bi, bj, ex, ey, r0, sx, sy, sr, ki, kj, pid, A, par, st,
                  sn, tau):
    flags = literal_values(name, corot)
    if flags is None:
        return None
    law, corot_ = flags
    get_law(law)

    def impl(name, corot, keep, half, U, F, dt, images, bi, bj, ex, ey, r0, sx, sy, sr, ki, kj, pid, A, par, st,
             sn, tau):
        e_stored = 0.0
        e_dissipated = 0.0
        for q in range(images.shape[0]):        # image bonds: their own list q (kj = 0: on i only)
            b = images[q]                       # the bond's position in the group (state, stresses)
            i, j = bi[q], bj[q]
            eps, gam, nx, ny, arm = _bond_strain(corot_, U, i, j, sx[q], sy[q], sr[q], ex[q], ey[q], r0[q])
            s_n, s_t = law_stress(law, b, pid[q], eps, gam, par, st, dt)
            e_s, e_d = law_energy(law, b, pid[q], eps, gam, s_n, s_t, par, st)
            fx, fy, m = _bond_force(half, A, r0[q], nx, ny, arm, s_n, s_t)
            if keep:
                sn[b] = s_n
                tau[b] = s_t
            vol = 0.5 * A * r0[q] * (ki[q] + kj[q])
            e_stored += e_s * vol
            e_dissipated += e_d * vol
            F[i, 0] += ki[q] * fx
            F[i, 1] += ki[q] * fy
            F[i, 2] += ki[q] * m
            F[j, 0] -= kj[q] * sx[q] * fx
            F[j, 1] -= kj[q] * sy[q] * fy
            F[j, 2] += kj[q] * sr[q] * m
        return e_stored, e_dissipated
    return impl


def _grid_forces(name, corot, threaded, keep, half, U, F, dt, lo, hi, shift, gex, gey, gr0, gw, c, code, bond, images,
                 buf, bi, bj, ex, ey, r0, sx, sy, sr, ki, kj, pid, A, par, st, sn, tau):
    flags = literal_values(name, corot, threaded)
    if flags is None:
        return None
    law, corot_, _ = flags
    get_law(law)
    gather = not two_pass(law, corot_)
    block = BLOCK

    def impl(name, corot, threaded, keep, half, U, F, dt, lo, hi, shift, gex, gey, gr0, gw, c, code, bond, images,
             buf, bi, bj, ex, ey, r0, sx, sy, sr, ki, kj, pid, A, par, st, sn, tau):
        S = U.shape[0]
        H = shift.shape[0] // 2
        nblk = (hi - lo + block - 1) // block
        es = np.zeros(nblk + 1)
        ed = np.zeros(nblk + 1)
        if gather:                  # a compile-time constant: the other branch is pruned
            m = S if nblk > 0 else 0        # no sites (the image bonds alone, `stencil_gen`): no copy
            ux, uy, ut = U[:m, 0].copy(), U[:m, 1].copy(), U[:m, 2].copy()      # sites as rows: contiguous
            for q in nb.prange(nblk):
                k0 = lo + q * block
                k1 = min(hi, k0 + block)
                acc = np.zeros((4, k1 - k0))       # per site: F_x, F_y, M, stored energy
                scratch = np.empty((2, k1 - k0))   # per site: the stresses of one offset (`_make_slots`)
                for o in range(2 * H):
                    s, w = shift[o], gw[o]
                    exb, eyb, r = gex[o], gey[o], gr0[o]
                    k_lo, k_hi = max(k0, -s), min(k1, S - s)
                    if k_hi <= k_lo:
                        continue
                    uxk, uyk, utk = ux[k_lo:k_hi], uy[k_lo:k_hi], ut[k_lo:k_hi]      # rows k and k + s
                    uxj, uyj, utj = ux[k_lo + s:k_hi + s], uy[k_lo + s:k_hi + s], ut[k_lo + s:k_hi + s]
                    cds, cks = code[o, k_lo:k_hi], c[k_lo:k_hi]
                    ax, ay, am, ae = (acc[0, k_lo - k0:k_hi - k0], acc[1, k_lo - k0:k_hi - k0],
                                      acc[2, k_lo - k0:k_hi - k0], acc[3, k_lo - k0:k_hi - k0])
                    bnd = bond[o, k_lo:k_hi]
                    one = par.shape[0] == 1               # one parameter row: p = 0, the loop vectorises
                    here = keep and o < H             # each bond's stresses once, from its lower site
                    tsn, ttau = scratch[0, :k_hi - k_lo], scratch[1, :k_hi - k_lo]
                    if one:
                        _SLOTS_ONE_ROW(uxk, uyk, utk, uxj, uyj, utj, cds, cks, ax, ay, am, ae, w, exb, eyb, r, half,
                                       A, par, st, here, bnd, tsn, ttau, sn, tau)
                    else:
                        _SLOTS_ROWS(uxk, uyk, utk, uxj, uyj, utj, cds, cks, ax, ay, am, ae, w, exb, eyb, r, half, A,
                                    par, st, here, bnd, tsn, ttau, sn, tau)
                for a in range(k1 - k0):
                    F[k0 + a, 0] += acc[0, a]
                    F[k0 + a, 1] += acc[1, a]
                    F[k0 + a, 2] += acc[2, a]
                es[q] = acc[3].sum()               # a stateless law dissipates nothing
        else:
            for q in nb.prange(nblk):           # pass 1: each bond once, its force into buf
                k0 = lo + q * block
                k1 = min(hi, k0 + block)
                e_stored = 0.0
                e_dissipated = 0.0
                for o in range(H):
                    s, w = shift[o], gw[o]
                    exb, eyb, r = gex[o], gey[o], gr0[o]
                    for k in range(max(k0, -s), min(k1, S - s)):
                        if bond[o, k] < 0:
                            continue
                        b = np.uint64(bond[o, k])
                        p = np.uint32(code[o, k] - 1)
                        eps, gam, nx, ny, arm = _bond_strain(corot_, U, k, k + s, 1.0, 1.0, 1.0, exb, eyb, r)
                        s_n, s_t = law_stress(law, b, p, eps, gam, par, st, dt)
                        e_s, e_d = law_energy(law, b, p, eps, gam, s_n, s_t, par, st)
                        fx, fy, m = _bond_force(half, A, r, nx, ny, arm, s_n, s_t)
                        if keep:
                            sn[b] = s_n
                            tau[b] = s_t
                        vol = 0.5 * A * r * (c[k] * w + c[k + s] * w)
                        e_stored += e_s * vol
                        e_dissipated += e_d * vol
                        buf[o, k, 0] = fx
                        buf[o, k, 1] = fy
                        buf[o, k, 2] = m
                es[q] = e_stored
                ed[q] = e_dissipated
            for q in nb.prange(nblk):           # pass 2: every site gathers its bonds' forces, in the
                k0 = lo + q * block                 # order of the gather form (offsets o, then -o)
                k1 = min(hi, k0 + block)
                acc = np.zeros((3, k1 - k0))
                for o in range(2 * H):
                    s, w = shift[o], gw[o]
                    oh = o % H
                    sign = 1.0 if o < H else -1.0
                    back = 0 if o < H else shift[oh]
                    for k in range(max(k0, -s), min(k1, S - s)):
                        kk = c[k] * w if code[o, k] > 0 else 0.0
                        a = k - k0
                        acc[0, a] += sign * (kk * buf[oh, k - back, 0])
                        acc[1, a] += sign * (kk * buf[oh, k - back, 1])
                        acc[2, a] += kk * buf[oh, k - back, 2]
                for a in range(k1 - k0):
                    F[k0 + a, 0] += acc[0, a]
                    F[k0 + a, 1] += acc[1, a]
                    F[k0 + a, 2] += acc[2, a]
        es[nblk], ed[nblk] = image_forces(name, corot, keep, half, U, F, dt, images, bi, bj, ex, ey, r0, sx, sy, sr,
                                          ki, kj, pid, A, par, st, sn, tau)
        return es.sum(), ed.sum()
    return impl


overload(grid_forces, prefer_literal=True)(_grid_forces)
overload(grid_forces_threaded, prefer_literal=True, jit_options={"parallel": True})(_grid_forces)


@functools.lru_cache(maxsize=None)
def _grid_kernel(law: str, corotational: bool, parallel: bool, arm_factor: float):
    """run(n, n0, <step arguments of kernels._bond_kernel>, rsteps, rec, rsrc, ridx, store, lo, hi, shift, gex,
    gey, gr0, gw, c, code, bond, images, buf, <the image bonds' list arrays>, A, par, st, sn, tau) -> (steps done,
    external work, kinetic, strain, dissipated, scale, bad), the contract of `kernels._bond_kernel`
    (n = 0: one force call added into F; records and the run-time `store` flag alike), the forces
    by `grid_forces`."""
    name = str(law)                 # a compile-time string: the law's compiled functions (see kernels)
    corot, threaded = bool(corotational), bool(parallel)
    half = float(arm_factor)
    stamp = get_law(law).stamp

    @nb.njit(cache=True, nogil=True, error_model="numpy")
    def run(n, n0, U, V, F, inv_free, mass, dt, dofs, base, factors, reacting, f_prev, u_prev, scale, external,
            rsteps, rec, rsrc, ridx, store, lo, hi, shift, gex, gey, gr0, gw, c, code, bond, images, buf,
            bi, bj, ex, ey, r0, sx, sy, sr, ki, kj, pid, A, par, st, sn, tau):
        kinetic = stored = dissipated = 0.0 * len(stamp)      # stamp: a cell (see kernels)
        Ff, Uf, Vf = F.reshape(-1), U.reshape(-1), V.reshape(-1)
        r_ = 0
        for step in range(max(n, 1)):
            now = n > 0 and r_ < rsteps.shape[0] and rsteps[r_] == step
            keep = store and (n == 0 or now)
            if now:
                record_state(r_, rec, rsrc, ridx, Uf, Vf)
            if n > 0:
                F[:] = 0.0
            if threaded:            # a compile-time constant: the other branch is pruned
                stored, dissipated = grid_forces_threaded(name, corot, True, keep, half, U, F, dt, lo, hi, shift, gex,
                                                          gey, gr0, gw, c, code, bond, images, buf, bi, bj, ex, ey,
                                                          r0, sx, sy, sr, ki, kj, pid, A, par, st, sn, tau)
            else:
                stored, dissipated = grid_forces(name, corot, False, keep, half, U, F, dt, lo, hi, shift, gex, gey,
                                                 gr0, gw, c, code, bond, images, buf, bi, bj, ex, ey, r0, sx, sy, sr,
                                                 ki, kj, pid, A, par, st, sn, tau)
            if n == 0:
                break
            if now:
                record_stresses(r_, rec, rsrc, ridx, 0, sn, tau)
            external, kinetic, scale, bad = finish_step(n0 + step, U, V, F, Ff, Uf, inv_free, mass, dt, dofs, base,
                                                        factors[step], reacting, f_prev, u_prev, scale, external,
                                                        stored, dissipated)
            if now:
                record_energies(r_, rec, rsrc, ridx, Vf, n0 + step == 0, kinetic, stored, dissipated, external)
                r_ += 1
            if bad:
                return step + 1, external, kinetic, stored, dissipated, scale, bad
        return n, external, kinetic, stored, dissipated, scale, 0
    return run
