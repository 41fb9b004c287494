"""Generated per-stencil kernels in small kinematics: laws without state (`grid_kernel.STATELESS`), and
laws with state (`STATEFUL`, each bond evaluated once: see the end of this docstring).

The gather form of `grid_kernel` (every site sums c_k w_o f over its 2H offsets, each bond evaluated
from both ends) written out for one stencil and one law: the offsets' unit vectors (e_x, e_y) and
weights w_o are constants in the source, the loop over the offsets is unrolled inside the loop over
sites, so a site holds its four sums (F_x, F_y, M, stored energy) in registers over all offsets and
reads U in place (the model's (N, 3) rows, as flat U[3k + d]: no per-call copies) and adds into F
once. Per site and offset, with kk = c_k w_o if the slot holds a bond else 0 (`mask`, one bit per
offset: one 8-byte word a site in place of 2H slot codes):

    eps = (du . e_o) / r_o,  gam = (du . t_o) / r_o - (theta_k + theta_j) / 2,  j = k + s_o
    F_k += kk (N e_o + S t_o),  M_k += kk (r_o/2) S,  E += kk (A r_o / 2) W(eps, gam)

the operations and their order of `grid_kernel._make_slots` (so the forces and energies equal the
structured kernel's bit for bit, and the bond list's to round-off). Flat shifts s_o = dy nx + dx and
lengths r_o = |o| D stay run-time values loaded once before the loop (they depend on the lattice's
width and spacing, not on the stencil). Sites whose stencil leaves the lattice (within max s_o of
either end) run a copy of the loop with clamped neighbour indices (their slots are empty, kk = 0),
the rest a loop without a test. The energy per site goes into a block row of `BLOCK` entries summed
per block in the order of the structured kernel. A step that stores stresses runs a second loop over
the half offsets (each bond once, at its lower site) on that step only. Image bonds run after, by
`grid_kernel.image_forces` (the structured kernel's image-bond list, compiled once per law: calling the
whole structured kernel on no sites for them, as before, compiled it into every generated module, 25 of
53 s CPU of a cold concrete module at beta = 1, 3.9 of 14 s of an elastic one, under load 6-7).

A law with state (plastic strains, damage, shear history) is evaluated once per bond, from its lower
site (the half stencil, offsets o < H, in ascending s_o): per site k and half offset o whose slot holds
a bond (slot code > 0, row p = code - 1, group bond b = bond[o, k]), j = k + s_o,

    the law's stress and energy at (eps, gam) of the bond (its state st[b] read and written in place)
    F_k += c_k w_o f (in registers),  F_j -= c_j w_o (f_x, f_y), M_j += c_j w_o f_m  (the reaction, in F)
    E += e (A r_o / 2) (c_k w_o + c_j w_o)  (stored and dissipated)

the operations of the bond-list kernel (`kernels.group_forces`) for that bond. The group's bonds are
sorted by their lower particle, then the higher (`bonds.build_bonds`, `kernels.chunk_layout`), so the
site loop walks the state rows st[b] and the stress rows in their memory order. Stresses are written in
the same loop (run-time `keep`), the state on every call. The loop is scalar (the reaction into F_j is
a store that a later site reads).

Cache: the module text of a (law, stencil, moment arm) is written into `$PARTICLE_CACHE_DIR/stencil`
under a digest of the key, of this generator and of every source the generated code inlines or calls
(`kernels.py`, `grid_kernel.py`, `grid.py`, and the laws' stamp: the digest of every compiled module of
the package, `particle.core.compiled`), so an edit in any of
them gives a new module (numba's own cache, keyed on the generated file's time stamp, would not see an
edit in another module's inlined function).
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Callable

import llvmlite.binding as llvm
import numpy as np

from . import perturb
from .grid import BLOCK, Grid, GridGroup
from .laws import get as get_law
from .multistep import load_generated

MAX_OFFSETS = 64        # offsets a one-word site mask holds (beta = 16 has 44)
# A law with state is inlined once per offset, so its module's compile time grows with them (concrete, cold
# numba cache: 34 s at 4 offsets (beta = 1), 52 s at 8 (beta = 4), 284 s at 44 (beta = 16)); above this many
# offsets such a law runs the bond list instead.
STATEFUL_MAX_OFFSETS = 12
STATEFUL = ("elastoplastic", "elastoplastic_hardening", "concrete")    # laws with state the half-stencil
                                                                        # kernel runs (tested against the bond list)
SOURCES = ("stencil_gen.py", "kernels.py", "grid_kernel.py", "grid.py")     # what a generated kernel is built from
HERE = Path(__file__).parent
FASTMATH = ("contract",)    # the models' choice: fused multiply-adds (forces within 1e-16 of the exact sums,
                            # measured); no nnan / ninf, so that a blow-up still reaches the energy check
SCEV_CHECKS = 64        # LLVM's limit of run-time SCEV checks for a vectorised loop (default 16: too few)

# The site loop indexes U and F as 3 (k + s_o) + d in wrapping uint64 arithmetic (no wrap-around test):
# LLVM can vectorise it only by checking at run time that no index wraps, one SCEV predicate per
# offset, more than its default threshold of 16 ("Too many SCEV assumptions"); raised for the process
# before any generated kernel compiles (it only lets the vectoriser version more loops: no result changes).
llvm.set_option("", f"--vectorize-scev-check-threshold={SCEV_CHECKS}")


@dataclass(frozen=True)
class StencilKey:
    """What a generated kernel is compiled for: the law, the lattice offsets (2H, dx dy), their unit
    vectors and weights (the grid's own floats, written exactly), and the moment arm / r0."""
    law: str
    offsets: tuple[tuple[int, int], ...]
    ex: tuple[float, ...]
    ey: tuple[float, ...]
    w: tuple[float, ...]
    half: float
    fastmath: tuple[str, ...] = ()


def key_of(grid: Grid, law: str, fastmath: tuple[str, ...] = ()) -> StencilKey:
    """The key of the generated kernel for `law` on this grid's stencil (`fastmath`: LLVM's flags for the
    site loop, () = exact IEEE arithmetic)."""
    return StencilKey(get_law(law).name, tuple((int(a), int(b)) for a, b in grid.offsets),
                      tuple(float(v) for v in grid.ex), tuple(float(v) for v in grid.ey),
                      tuple(float(v) for v in grid.w), perturb.factor("moment_arm"), tuple(sorted(fastmath)))


def refusal(grid: Grid | None, group, corotational: bool, threaded: bool) -> str:
    """'' if the generated kernel runs this group, else why it does not (the structured kernel or, for a
    law with state, the bond list does: `Model.use_kernel`); `grid` None: the checks that need no layout."""
    from .grid_kernel import STATELESS
    law = group.law
    if law.code not in STATELESS and law.code not in STATEFUL:
        return (f"spring law {law.name} has no generated kernel (generated: "
                f"{', '.join((*STATELESS, *STATEFUL))})")
    if corotational:
        return "corotational kinematics (the generated kernels are small-strain)"
    if threaded:
        return "threads (the generated kernel is serial)"
    if law.code in STATELESS and len(group.par) != 1:
        return f"{len(group.par)} spring parameter rows in one group (the generated kernel takes one)"
    if law.code in STATEFUL and grid is not None and len(grid.shift) > STATEFUL_MAX_OFFSETS:
        return (f"{len(grid.shift)} stencil offsets: a law with state is inlined once per offset, and above "
                f"{STATEFUL_MAX_OFFSETS} its generated module compiles for minutes (stencil_gen.STATEFUL_MAX_OFFSETS)")
    if grid is not None and len(grid.shift) > MAX_OFFSETS:
        return f"{len(grid.shift)} stencil offsets (a site mask holds {MAX_OFFSETS})"
    return ""


def site_mask(gg: GridGroup) -> np.ndarray:
    """Per site a uint64 with bit o set where the slot (o, site) holds a bond of the group."""
    mask = np.zeros(gg.code.shape[1], np.uint64)
    for o in range(gg.code.shape[0]):
        mask |= (gg.code[o] > 0).astype(np.uint64) << np.uint64(o)
    return mask


def _f(v: float) -> str:
    """A float as source text that reads back the same double."""
    return repr(float(v))


def _site_body(key: StencilKey, clamp: bool) -> list[str]:
    """The statements of one site k (`sites` loop body): all offsets unrolled, sums in registers."""
    lines = ["        uxk = Uf[three * k]", "        uyk = Uf[three * k + one]", "        utk = Uf[three * k + two]",
             "        ck = c[k]", "        m = mask[k]",
             "        ax = 0.0", "        ay = 0.0", "        am = 0.0", "        ae = 0.0"]
    for o in range(len(key.offsets)):
        exb, eyb, w = _f(key.ex[o]), _f(key.ey[o]), _f(key.w[o])
        j = f"min(max(k + s{o}, 0), last)" if clamp else f"k + s{o}"
        lines += [f"        j = {j}",
                  f"        eps, gam = _strain_small(Uf[three * j] - uxk, Uf[three * j + one] - uyk, "
                  f"0.5 * (utk + Uf[three * j + two]), {exb}, {eyb}, r{o})",
                  f"        s_n, s_t = law_stress({key.law!r}, 0, p0, eps, gam, par, st, 0.0)",
                  f"        e_s = law_energy({key.law!r}, 0, p0, eps, gam, s_n, s_t, par, st)[0]",
                  "        N, Sh = A * s_n, A * s_t",
                  f"        kk = ck * {w} if (m >> np.uint64({o})) & bit else 0.0",
                  f"        ax += kk * (N * {exb} - Sh * {eyb})",
                  f"        ay += kk * (N * {eyb} + Sh * {exb})",
                  f"        am += kk * (half * r{o} * A * s_t)",
                  f"        ae += e_s * (0.5 * A * r{o} * kk)"]
    lines += ["        Ff[three * k] += ax", "        Ff[three * k + one] += ay", "        Ff[three * k + two] += am",
              "        eb[k - kb] = ae"]
    return lines


def _preamble(key: StencilKey, unsigned: bool) -> list[str]:
    """The loop-invariant values of a `sites` function: shifts (wrapped to uint64 where unsigned) and lengths."""
    cast = "np.uint64" if unsigned else "np.int64"
    out = ["    three, one, two = np.uint64(3), np.uint64(1), np.uint64(2)" if unsigned else
           "    three, one, two = 3, 1, 2", f"    kb = {cast}(base)", "    bit = np.uint64(1)", "    p0 = np.uint32(0)",
           "    last = c.shape[0] - 1"]
    for o in range(len(key.offsets)):
        out += [f"    s{o} = {cast}(shift[{o}])", f"    r{o} = gr0[{o}]"]
    return out


LAYOUT = ("lo, hi, shift, gex, gey, gr0, gw, c, code, bond, images, buf, mask, eb, bi, bj, ex, ey, r0, sx, sy, sr, ki, "
          "kj, pid, A, par, st, sn, tau")    # the layout arguments of `forces` and `run` (`layout_args`, the images)
IMAGES = ("image_forces({law!r}, False, keep, half, U, F, dt, images, bi, bj, ex, ey, r0, sx, sy, sr, ki, kj, pid, A, "
          "par, st, sn, tau)")      # the image bonds (`grid_kernel.image_forces`)


def _jit(fastmath: tuple[str, ...] = ()) -> str:
    """The decorator line of a generated function (`fastmath`: LLVM flags, () = exact IEEE arithmetic)."""
    return f'@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={set(fastmath) or False!r})'


def _stateless(key: StencilKey) -> list[str]:
    """`sites` (no edge test), `edge_sites` (clamped neighbours), `stresses` and `forces` of a law without
    state: the gather form, each bond from both ends (module docstring)."""
    head = ["Uf", "Ff", "c", "mask", "eb", "base", "k0", "k1", "shift", "gr0", "A", "par", "st", "half"]
    lines = [_jit(key.fastmath), f"def sites({', '.join(head)}):",
             *_preamble(key, True),
             "    for k in range(np.uint64(k0), np.uint64(k1)):      # unsigned: no wrap-around test",
             *_site_body(key, False), "", "",
             _jit(), f"def edge_sites({', '.join(head)}):",
             *_preamble(key, False),
             "    for k in range(k0, k1):",
             *_site_body(key, True), "", ""]
    lines += [_jit(), "def stresses(U, lo, hi, shift, gex, gey, gr0, code, bond, par, st, sn, tau):",
              "    S = U.shape[0]",
              "    for o in range(H):                 # each bond once, at its lower site",
              "        s, exb, eyb, r = shift[o], gex[o], gey[o], gr0[o]",
              "        for k in range(max(lo, -s), min(hi, S - s)):",
              "            if code[o, k] > 0:",
              "                j = k + s",
              "                eps, gam = _strain_small(U[j, 0] - U[k, 0], U[j, 1] - U[k, 1], 0.5 * (U[k, 2] + U[j, 2]),"
              " exb, eyb, r)",
              f"                s_n, s_t = law_stress({key.law!r}, 0, np.uint32(0), eps, gam, par, st, 0.0)",
              "                b = np.uint32(bond[o, k])",
              "                sn[b] = s_n",
              "                tau[b] = s_t", "", ""]
    lines += [_jit(), f"def forces(keep, U, F, dt, {LAYOUT}):",
              "    S = U.shape[0]",
              "    Uf, Ff = U.reshape(-1), F.reshape(-1)",
              "    reach = np.abs(shift).max()",
              "    a, b = max(lo, reach), min(hi, S - reach)     # sites whose stencil stays on the lattice",
              f"    half = {_f(key.half)}",
              "    e_stored = 0.0",
              "    for k0 in range(lo, hi, BLOCK):",
              "        k1 = min(hi, k0 + BLOCK)",
              "        i0 = min(max(k0, a), k1)",
              "        i1 = max(min(k1, b), i0)",
              "        edge_sites(Uf, Ff, c, mask, eb, k0, k0, i0, shift, gr0, A, par, st, half)",
              "        sites(Uf, Ff, c, mask, eb, k0, i0, i1, shift, gr0, A, par, st, half)",
              "        edge_sites(Uf, Ff, c, mask, eb, k0, i1, k1, shift, gr0, A, par, st, half)",
              "        e_stored += eb[:k1 - k0].sum()",
              "    if keep:",
              "        stresses(U, lo, hi, shift, gex, gey, gr0, code, bond, par, st, sn, tau)",
              f"    e_img, _ = {IMAGES.format(law=key.law)}",
              "    return e_stored + e_img, 0.0", "", ""]
    return lines


def _stateful_body(key: StencilKey) -> list[str]:
    """The statements of one site k of a law with state: its half offsets unrolled, each bond once."""
    lines = ["        uxk = Uf[three * k]", "        uyk = Uf[three * k + one]", "        utk = Uf[three * k + two]",
             "        ck = c[k]", "        ax = 0.0", "        ay = 0.0", "        am = 0.0"]
    for o in range(len(key.offsets) // 2):
        exb, eyb, w = _f(key.ex[o]), _f(key.ey[o]), _f(key.w[o])
        lines += [f"        cd = co{o}[k]",
                  "        if cd > 0:",
                  f"            j = k + s{o}",
                  f"            b = np.uint64(bo{o}[k])",
                  "            p = np.uint32(cd - 1)",
                  f"            eps, gam = _strain_small(Uf[three * j] - uxk, Uf[three * j + one] - uyk, "
                  f"0.5 * (utk + Uf[three * j + two]), {exb}, {eyb}, r{o})",
                  f"            s_n, s_t = law_stress({key.law!r}, b, p, eps, gam, par, st, dt)",
                  f"            e_s, e_d = law_energy({key.law!r}, b, p, eps, gam, s_n, s_t, par, st)",
                  "            if keep:",
                  "                sn[b] = s_n",
                  "                tau[b] = s_t",
                  "            N, Sh = A * s_n, A * s_t",
                  f"            fx, fy, fm = N * {exb} - Sh * {eyb}, N * {eyb} + Sh * {exb}, half * r{o} * A * s_t",
                  f"            ki, kj = ck * {w}, c[j] * {w}",
                  f"            vol = 0.5 * A * r{o} * (ki + kj)",
                  "            es += e_s * vol",
                  "            ed += e_d * vol",
                  "            ax += ki * fx",
                  "            ay += ki * fy",
                  "            am += ki * fm",
                  "            Ff[three * j] -= kj * fx",
                  "            Ff[three * j + one] -= kj * fy",
                  "            Ff[three * j + two] += kj * fm"]
    lines += ["        Ff[three * k] += ax", "        Ff[three * k + one] += ay", "        Ff[three * k + two] += am"]
    return lines


def _stateful(key: StencilKey) -> list[str]:
    """`sites` (the half stencil: each bond once, the reaction into F_j) and `forces` of a law with state."""
    pre = ["    three, one, two = np.uint64(3), np.uint64(1), np.uint64(2)", "    es = 0.0", "    ed = 0.0"]
    for o in range(len(key.offsets) // 2):
        pre += [f"    s{o} = np.uint64(shift[{o}])", f"    r{o} = gr0[{o}]", f"    co{o} = code[{o}]",
                f"    bo{o} = bond[{o}]"]
    return [_jit(key.fastmath), "def sites(Uf, Ff, c, code, bond, k0, k1, shift, gr0, A, par, st, sn, tau, half, dt, "
            "keep):", *pre,
            "    for k in range(np.uint64(k0), np.uint64(k1)):      # unsigned: no wrap-around test",
            *_stateful_body(key),
            "    return es, ed", "", "",
            _jit(), f"def forces(keep, U, F, dt, {LAYOUT}):",
            f"    half = {_f(key.half)}",
            "    e_s, e_d = sites(U.reshape(-1), F.reshape(-1), c, code, bond, lo, hi, shift, gr0, A, par, st, sn, "
            "tau, half, dt, keep)",
            f"    e_img, d_img = {IMAGES.format(law=key.law)}",
            "    return e_s + e_img, e_d + d_img", "", ""]


def _run() -> list[str]:
    """`run`: the time-step contract of `grid_kernel._grid_kernel`, its forces by the module's `forces`."""
    return [_jit(), "def run(n, n0, U, V, F, inv_free, mass, dt, dofs, base, factors, reacting, f_prev, u_prev, scale, "
            f"external, rsteps, rec, rsrc, ridx, store, {LAYOUT}):",
            "    kinetic = stored = dissipated = 0.0",
            "    Ff, Uf, Vf = F.reshape(-1), U.reshape(-1), V.reshape(-1)",
            "    r_ = 0",
            "    for step in range(max(n, 1)):",
            "        now = n > 0 and r_ < rsteps.shape[0] and rsteps[r_] == step",
            "        keep = store and (n == 0 or now)",
            "        if now:",
            "            record_state(r_, rec, rsrc, ridx, Uf, Vf)",
            "        if n > 0:",
            "            F[:] = 0.0",
            f"        stored, dissipated = forces(keep, U, F, dt, {LAYOUT})",
            "        if n == 0:",
            "            break",
            "        if now:",
            "            record_stresses(r_, rec, rsrc, ridx, 0, sn, tau)",
            "        external, kinetic, scale, bad = finish_step(n0 + step, U, V, F, Ff, Uf, inv_free, mass, dt, dofs, "
            "base, factors[step], reacting, f_prev, u_prev, scale, external, stored, dissipated)",
            "        if now:",
            "            record_energies(r_, rec, rsrc, ridx, Vf, n0 + step == 0, kinetic, stored, dissipated, external)",
            "            r_ += 1",
            "        if bad:",
            "            return step + 1, external, kinetic, stored, dissipated, scale, bad",
            "    return n, external, kinetic, stored, dissipated, scale, 0", ""]


def source(key: StencilKey) -> str:
    """The module text of the generated kernel for `key`: the site loops and `forces` (one group's force
    call, the contract of `grid_kernel.grid_forces`) of a law without state (`_stateless`) or with state
    (`_stateful`), and `run` (the time-step contract of `grid_kernel._grid_kernel`)."""
    head = ['"""Generated by particle.pm.stencil_gen: do not edit."""', "import numba as nb", "import numpy as np",
            "from particle.pm.grid_kernel import _strain_small, image_forces",
            "from particle.pm.kernels import finish_step, record_energies, record_state, record_stresses",
            "from particle.pm.laws import law_energy, law_stress", f"BLOCK = {BLOCK}", f"H = {len(key.offsets) // 2}",
            f"OFFSETS = {key.offsets!r}", "", ""]
    body = _stateless(key) if get_law(key.law).n_state == 0 else _stateful(key)
    return "\n".join(head + body + _run())


def digest(key: StencilKey) -> str:
    """Digest of the key, the generator and every source the generated module inlines or calls: SOURCES
    and the law's stamp (`particle.core.compiled.compiled_digest`, every compiled module of the package:
    the law registry, the laws, the softening curves they inline)."""
    h = hashlib.sha1(repr(key).encode())
    for name in SOURCES:
        h.update((HERE / name).read_bytes())
    h.update(get_law(key.law).stamp.encode())
    return h.hexdigest()[:20]


def module(key: StencilKey) -> ModuleType:
    """The generated module for `key`, written and imported on first use."""
    return load_generated("stencil", f"stencil_{digest(key)}", lambda: source(key))


def kernel(key: StencilKey) -> Callable:
    """The generated `run` for `key` (the contract of `grid_kernel._grid_kernel`'s run, its layout
    arguments those of `layout_args`)."""
    return module(key).run


def layout_args(grid: Grid, gg: GridGroup) -> tuple:
    """The layout arguments of the generated kernel after `store`: the structured layout's, then the site
    mask and the energy row of one block (built once per group)."""
    if gg.mask is None:
        gg.mask = site_mask(gg)
        gg.energy = np.zeros(BLOCK)
    return (*gg.args(grid, False), gg.mask, gg.energy)
