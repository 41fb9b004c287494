"""Notches in the FEM mesh: the mesh is split along the cut, so its two faces separate.

A notch from A to B, t = (B - A)/|B - A|, positive side n = (t_y, -t_x) (the side particle.core.crossing
puts a point on the line on). The nodes on the segment (vertices and the higher-order edge nodes) are
duplicated, and the elements on the positive side (centroid n.(c - A) > 0) take the copies; an end of
the segment inside the bodies (the notch tip) keeps its node, an end on the outer boundary is split too,
so the cut reaches the surface. The structured meshes are axis-aligned: a notch must run along a mesh
line (x or y = a vertex coordinate) with both ends on vertices; any other segment is refused by name
(the mesh cannot represent it without remeshing).

Where the crack band acts (concrete with a regularised softening law, damage.py) a notch is a fully
open crack, and a crack is a band of width h_b = 2 h on a mesh line (tip_pairs): `slot` makes the two
elements either side of the notch's line along the notch void (no material: no stress, no mass), so
the notch is a slot 2 h wide with a flat bottom at the tip, the pair band beyond the tip starts from
that bottom across its whole width, and no element beside the notch takes up the band's opening (with
the zero-width cut the tip node was shared, and the two elements beside the notch below it stretched
and softened as one-element bands: issue 26). The slot's width is O(h): it converges to the
zero-width notch as h -> 0. Elastic and J2 materials (and reference_fem/lefm.py) keep the cut.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from particle.core.scene import Notch, Scene, SceneError
from .mesh import FemMesh


def _inside_bodies(scene: Scene, pt: np.ndarray, tol: float) -> bool:
    return any(b.origin[0] - tol <= pt[0] <= b.origin[0] + b.size[0] + tol
               and b.origin[1] - tol <= pt[1] <= b.origin[1] + b.size[1] + tol for b in scene.bodies.values())


def _interior(scene: Scene, pt: np.ndarray, h: float) -> bool:
    """True when all four quadrants around pt lie in a body (pt is not on the outer boundary)."""
    e = 0.25 * h
    return all(_inside_bodies(scene, pt + np.array([sx, sy]) * e, 0.0) for sx in (-1, 1) for sy in (-1, 1))


def _refuse(name: str, notch: Notch, why: str) -> SceneError:
    return SceneError(f"notches.{name}", {"from": list(notch.start), "to": list(notch.end)},
                      f"is not implemented by the FEM reference (solver fem): {why}")


def split(fm: FemMesh, scene: Scene) -> FemMesh:
    """The mesh with every notch of the scene cut open (nodes duplicated along each segment)."""
    if not scene.notches:
        return fm
    nodes, conn = fm.nodes.copy(), fm.conn.copy()
    verts = [np.unique(fm.basis.mesh.p[k].round(12)) for k in range(2)]
    tol = 1e-9 * fm.h * max(1.0, max(np.ptp(v) for v in verts) / fm.h)
    for name, notch in scene.notches.items():
        a, b = np.asarray(notch.start), np.asarray(notch.end)
        t = (b - a) / np.hypot(*(b - a))
        n = np.array([t[1], -t[0]])
        axis = 0 if abs(t[1]) <= 1e-12 else 1 if abs(t[0]) <= 1e-12 else None      # axis the segment runs along
        if axis is None:
            raise _refuse(name, notch, "the segment is not along x or y; the structured mesh splits only along "
                          "its element edges (axis-aligned lines through the vertices)")
        across = 1 - axis
        if np.min(np.abs(verts[across] - a[across])) > tol:
            raise _refuse(name, notch, f"the line {'xy'[across]} = {a[across]:.6g} is not a mesh line (element "
                          f"edge h = {fm.h:.6g} m); the nearest mesh lines are at "
                          f"{', '.join(f'{v:.6g}' for v in _nearest2(verts[across], a[across]))}")
        lo, hi = sorted((a[axis], b[axis]))
        for end in (lo, hi):
            if np.min(np.abs(verts[axis] - end)) > tol:
                raise _refuse(name, notch, f"the end {'xy'[axis]} = {end:.6g} is not on an element vertex "
                              f"(element edge h = {fm.h:.6g} m)")
        xy = nodes[:, :2]
        on = (np.abs(xy[:, across] - a[across]) <= tol) & (xy[:, axis] >= lo - tol) & (xy[:, axis] <= hi + tol)
        for end in (a, b):
            if _interior(scene, end, fm.h):
                on &= np.hypot(*(xy - end).T) > tol
        centroid = nodes[conn, :2].mean(axis=1)
        side = (centroid - a) @ n
        touches = np.isin(conn, np.flatnonzero(on)).any(axis=1)
        if not (touches & (side > tol)).any() or not (touches & (side < -tol)).any():
            raise _refuse(name, notch, "the segment has elements on one side only (it lies on the outer boundary): "
                          "it cuts nothing")
        copy = np.full(len(nodes), -1)
        idx = np.flatnonzero(on)
        copy[idx] = len(nodes) + np.arange(len(idx))
        nodes = np.vstack([nodes, nodes[idx]])
        pos = side > tol
        sub = conn[pos]
        conn[pos] = np.where(copy[sub] >= 0, copy[sub], sub)
    return dataclasses.replace(fm, nodes=nodes, conn=conn)


def beside(fm: FemMesh, notch: Notch) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(s, off, near) per element: its centroid's coordinate along the notch from its start, its offset
    across (positive side n), and True where the centroid lies half an element from the notch's line."""
    centroid = fm.nodes[fm.conn, :2].mean(axis=1)
    a, b = np.asarray(notch.start), np.asarray(notch.end)
    t = (b - a) / np.hypot(*(b - a))
    n = np.array([t[1], -t[0]])
    s, off = (centroid - a) @ t, (centroid - a) @ n
    return s, off, np.abs(np.abs(off) - 0.5 * fm.h) <= 1e-6 * fm.h


def slot(fm: FemMesh, scene: Scene, banded: np.ndarray) -> FemMesh:
    """The mesh with the elements either side of each notch's line along the notch void, where the
    element's body is `banded` (its material a regularised crack band; per body, fm.body_names order)."""
    void = np.zeros(fm.n_elements, bool) if fm.void is None else fm.void.copy()
    for notch in scene.notches.values():
        s, _, near = beside(fm, notch)
        void |= near & (s > 0.0) & (s < np.hypot(*np.subtract(notch.end, notch.start))) & banded[fm.body]
    return dataclasses.replace(fm, void=void) if void.any() else fm


def tip_pairs(fm: FemMesh, scene: Scene) -> np.ndarray:
    """(n, 2) element pairs straddling the line of a notch beyond its tip (inside the bodies): the crack that
    runs on from the tip along that mesh line has the two elements either side as its band (width 2 h,
    one damage value), so the band is centred on the line and the mirror-symmetric solution is not
    split between two one-element bands (damage.py)."""
    out = []
    for notch in scene.notches.values():
        a, b = np.asarray(notch.start), np.asarray(notch.end)
        length = np.hypot(*(b - a))
        s, off, near = beside(fm, notch)
        for tip, beyond in ((b, s > length), (a, s < 0.0)):
            if not _interior(scene, tip, fm.h):
                continue
            left = np.flatnonzero(near & beyond & (off < 0))
            right = np.flatnonzero(near & beyond & (off > 0))
            key = lambda e: round(float(s[e]) / (1e-6 * fm.h))
            match = {key(e): e for e in right}
            out += [(e, match[key(e)]) for e in left if key(e) in match]
    return np.array(out, int).reshape(-1, 2)


def _nearest2(v: np.ndarray, x: float) -> np.ndarray:
    return np.sort(v[np.argsort(np.abs(v - x))[:2]])
