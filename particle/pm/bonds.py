"""Bonds: neighbour pairs within the influence radius, weights, n0 and the 2d/n0 factors.

Every physics choice of the interaction (beta, weight function, boundary treatment, PM vs DEM,
symmetry planes) is resolved here into arrays, once.

A bond b joins particle i to particle j, or to the mirror image of j across symmetry planes;
the image's dofs are s * U[j] with s = (sx, sy, sr) (x-plane: (-1, 1, -1); y-plane: (1, -1, -1); int8).
Forces act on i scaled by ki = c_i w and on j scaled by kj = c_j w, with c = 2d/n0 (eq. 3, 4);
for image bonds kj = 0 (the image's own half model holds the mirrored bond).

Notches remove every bond (real or image) that the notch segment, or its mirror image across the
symmetry planes, cuts (`crossing.segment_cuts`). Their faces are free surfaces like any other: with
the `ghost` treatment the neighbours lost across a notch count as virtual particles in n0 (as the
missing sites beyond an outer face do), with `none` n0 counts the remaining real neighbours only,
and `interior_n0` keeps the interior n0.
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np

from particle.core.crossing import segment_cuts
from particle.core.scene import Scene, SceneError
from . import perturb
from .lattice import Particles
from .weights import WEIGHTS, influence_radius

DIM = 2


@dataclass(frozen=True)
class Bonds:
    """Structure of arrays over bonds (see module docstring); `n0` and `c` are per particle."""
    i: np.ndarray
    j: np.ndarray
    ex: np.ndarray
    ey: np.ndarray
    r0: np.ndarray
    sx: np.ndarray
    sy: np.ndarray
    sr: np.ndarray
    w: np.ndarray
    ki: np.ndarray
    kj: np.ndarray
    image: np.ndarray
    n0: np.ndarray
    c: np.ndarray
    n0_interior: float
    radius: float
    band_width: float = 0.0

    @property
    def n(self) -> int:
        return len(self.i)

    def take(self, idx: np.ndarray) -> dict[str, np.ndarray]:
        return {k: getattr(self, k)[idx] for k in ("i", "j", "ex", "ey", "r0", "sx", "sy", "sr", "ki", "kj")}


def images(scene: Scene, p: Particles) -> list[tuple[np.ndarray, np.ndarray, tuple[float, float, float]]]:
    """Mirror images of the particles for every non-empty set of symmetry planes.

    Returns (positions, lattice indices, dof signs) per image set; positions index like `p.x`.
    """
    planes = list(scene.symmetry.values())
    out = []
    for r in range(1, len(planes) + 1):
        for combo in combinations(planes, r):
            x, ij, s = p.x.copy(), p.ij.copy(), np.ones(3)
            for pl in combo:
                k = 0 if pl.axis == "x" else 1
                x[:, k] = 2.0 * pl.at - x[:, k]
                q = round((pl.at - p.origin[k]) / p.spacing)
                ij[:, k] = 2 * q - 1 - ij[:, k]
                s *= (-1.0, 1.0, -1.0) if pl.axis == "x" else (1.0, -1.0, -1.0)
            out.append((x, ij, tuple(s)))
    return out


def _lattice_offsets(D: float, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """The lattice offsets (excluding 0) of the square of half-width ceil(radius / D) + 1 sites, and their
    lengths [m]."""
    n = int(np.ceil(radius / D)) + 1
    di, dj = np.meshgrid(np.arange(-n, n + 1), np.arange(-n, n + 1), indexing="ij")
    off = np.column_stack([di.ravel(), dj.ravel()])
    off = off[np.any(off != 0, axis=1)]
    return off, np.hypot(off[:, 0], off[:, 1]) * D


def _candidates(D: float, radius: float) -> np.ndarray:
    """Lattice offsets (excluding 0) of length at most the radius, with a margin: every site a particle's
    neighbour within the radius can occupy (all particles and mirror images lie on the lattice)."""
    off, r = _lattice_offsets(D, radius)
    return off[r <= radius * (1.0 + 1e-6)]


def _find(sorted_keys: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """The position of each of `keys` in `sorted_keys` (ascending), -1 where it is absent."""
    if not len(sorted_keys):
        return np.full(len(keys), -1, np.int64)
    pos = np.minimum(np.searchsorted(sorted_keys, keys), len(sorted_keys) - 1)
    return np.where(sorted_keys[pos] == keys, pos, -1)


def _pairs(ij_a: np.ndarray, ij_b: np.ndarray, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (a, b) with ij_b[b] = ij_a[a] + o for an o of `offsets` (the sites of ij_b distinct)."""
    keys = _site_keys(ij_b)
    order = np.argsort(keys)
    sk = keys[order]
    ia, jb = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
    for o in offsets:
        pos = _find(sk, _site_keys(ij_a + o))
        hit = np.flatnonzero(pos >= 0)
        ia.append(hit)
        jb.append(order[pos[hit]])
    return np.concatenate(ia), np.concatenate(jb)


def _stencil(D: float, radius: float, weight, cr: float, ar: float) -> tuple[np.ndarray, np.ndarray]:
    """Lattice offsets (excluding 0) with non-zero weight, and their weights."""
    off, r = _lattice_offsets(D, radius)
    w = weight(r, cr, ar)
    keep = (r <= radius) & (w > 0)
    return off[keep], w[keep]


def _site_keys(ij: np.ndarray) -> np.ndarray:
    """One integer per lattice site, ascending in the particles' order (rows, then columns)."""
    return (ij[:, 1].astype(np.int64) + (1 << 30)) * (1 << 31) + (ij[:, 0].astype(np.int64) + (1 << 30))


def build_bonds(scene: Scene, p: Particles) -> Bonds:
    """Pairs within Ar (PM) or in contact (DEM), weights by eq. 1, n0 by eq. 4 and the treatment. The pairs
    are found on the lattice (`_pairs` over the candidate offsets), then kept where the distance of the
    positions is within the radius, as a k-d tree would find them (tests/test_bonds.py)."""
    sol = scene.solver
    D = p.spacing
    cr = D                                            # Cr = r_i + r_j for equal particles
    dem = sol.method == "dem"
    weight = WEIGHTS[sol.weight]
    ar = cr if dem else influence_radius(sol.beta, cr, sol.radius_factor)
    radius = ar * (1.0 + 1e-9)
    cand = _candidates(D, radius)
    ahead = (cand[:, 1] > 0) | ((cand[:, 1] == 0) & (cand[:, 0] > 0))     # j > i: rows ascend, then columns
    parts = [(*_pairs(p.ij, p.ij, cand[ahead]), p.x, (1.0, 1.0, 1.0), False)]
    image_sets = images(scene, p)
    for xi, iji, s in image_sets:
        parts.append((*_pairs(p.ij, iji, cand), xi, s, True))
    cols = {k: [] for k in ("i", "j", "ex", "ey", "r0", "sx", "sy", "sr", "w", "image")}
    for i, j, xj, s, is_image in parts:
        d = xj[j] - p.x[i]
        r = np.hypot(d[:, 0], d[:, 1])
        w = np.ones_like(r) if dem else weight(r, cr, ar)
        k = (r <= radius) & (w > 0)
        i, j, d, r, w = i[k], j[k], d[k], r[k], w[k]
        cols["i"].append(i)
        cols["j"].append(j)
        cols["ex"].append(d[:, 0] / r)
        cols["ey"].append(d[:, 1] / r)
        cols["r0"].append(r)
        for name, v in zip(("sx", "sy", "sr"), s):
            cols[name].append(np.full(len(i), v, np.int8))
        cols["w"].append(w)
        cols["image"].append(np.full(len(i), is_image))
    a = {}
    for k in list(cols):                              # a column at a time: the peak memory holds one copy
        a[k] = np.concatenate(cols.pop(k))
    order = np.lexsort((a["j"], a["i"]))
    for k in a:
        a[k] = a[k][order].astype(np.int32) if k in ("i", "j") else a[k][order]
    del order
    cut = notch_cuts(scene, p, a)
    lost = _weight_sums(a, cut, p.n)
    if cut.any():
        for k in a:
            a[k] = a[k][~cut]

    off, w_off = _stencil(D, radius, (lambda r, c, A: np.ones_like(r)) if dem else weight, cr, ar)
    n0_interior = float(w_off.sum())
    n0_real = _weight_sums(a, np.ones(len(a["i"]), bool), p.n)
    if dem:
        n0, c = n0_real, np.ones(p.n)
    else:
        if sol.boundary == "none":
            n0 = n0_real
        elif sol.boundary == "none_no_images":     # real neighbours only, mirror neighbours not counted
            n0 = n0_real - np.bincount(a["i"][a["image"]], a["w"][a["image"]], p.n)
        elif sol.boundary == "interior_n0":
            n0 = np.full(p.n, n0_interior)
        else:
            n0 = n0_real + lost + _ghost_weight(p, image_sets, off, w_off)
        c = 2.0 * DIM / (n0 * perturb.factor("n0"))     # test hook, identity by default
    ki = c[a["i"]] * a["w"]
    kj = np.where(a["image"], 0.0, c[a["j"]] * a["w"])
    c_interior = 1.0 if dem else 2.0 * DIM / n0_interior
    band = c_interior * float(np.sum(w_off * np.abs(off[:, 0]) * np.hypot(off[:, 0], off[:, 1]))) * D / 2.0
    return Bonds(**a, ki=ki, kj=kj, n0=n0, c=c, n0_interior=n0_interior, radius=ar, band_width=band)


def _weight_sums(a: dict, mask: np.ndarray, n: int) -> np.ndarray:
    """Per particle, the summed weight of the bonds in `mask` it holds (image bonds count for i only)."""
    real = mask & ~a["image"]
    return np.bincount(a["i"][mask], a["w"][mask], n) + np.bincount(a["j"][real], a["w"][real], n)


def notch_cuts(scene: Scene, p: Particles, a: dict) -> np.ndarray:
    """Mask of the bonds (columns `a`: i, ex, ey, r0) cut by a notch or a mirror image of one; refuse a
    notch that cuts no bond."""
    cut = np.zeros(len(a["i"]), bool)
    if not scene.notches:
        return cut
    xi = p.x[a["i"]]
    xj = xi + a["r0"][:, None] * np.column_stack([a["ex"], a["ey"]])
    tol = 1e-9 * p.spacing
    planes = list(scene.symmetry.values())
    for notch in scene.notches.values():
        hit = np.zeros_like(cut)
        for r in range(len(planes) + 1):
            for combo in combinations(planes, r):
                ends = np.array([notch.start, notch.end], float)
                for pl in combo:
                    k = 0 if pl.axis == "x" else 1
                    ends[:, k] = 2.0 * pl.at - ends[:, k]
                hit |= segment_cuts(xi, xj, tuple(ends[0]), tuple(ends[1]), tol)
        if not hit.any():
            raise SceneError(f"notches.{notch.name}", {"from": list(notch.start), "to": list(notch.end)},
                             "cuts no spring; a notch must cross at least one bond of the lattice")
        cut |= hit
    return cut


def _ghost_weight(p: Particles, image_sets, off: np.ndarray, w_off: np.ndarray) -> np.ndarray:
    """Sum of the weights of virtual particles: lattice sites within Ar holding no real or image particle."""
    occupied = np.concatenate([_site_keys(p.ij)] + [_site_keys(ij) for _, ij, _ in image_sets])
    occupied = np.sort(occupied)           # repeats are harmless to the search below
    ghost = np.zeros(p.n)
    for (di, dj), w in zip(off, w_off):
        ghost += np.where(_find(occupied, _site_keys(p.ij + np.array([di, dj]))) >= 0, 0.0, w)
    return ghost
