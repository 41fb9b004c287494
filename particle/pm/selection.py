"""Particle sets picked by a scene `Selection`, with the share of a load each particle takes."""
from __future__ import annotations

import numpy as np

from particle.core.nearest import nearest
from particle.core.scene import Scene, SceneError, Selection
from .lattice import Particles


def select(scene: Scene, p: Particles, sel: Selection, field: str) -> tuple[np.ndarray, np.ndarray]:
    """Indices and weights (summing to 1) of the selected particles; refuse an empty selection.

    point: the nearest particle; box: centres inside (equal weights); edge: the outer row on that
    face, each weighted by the overlap of its face [c - D/2, c + D/2] with `span`; a zero-length span
    (a support or load at a point of the edge) takes the one particle of that row nearest to the point,
    so that it acts as a point: holding two particles either side would clamp the beam's rotation there.
    Where the point lies between two particles (a tie) the one at the smaller coordinate is taken (of x,
    then y, for a point): the point moves by at most D/2 (the span error; D/2 for every point support
    of one edge on the same side, so the distance between two such supports is kept).
    """
    D = p.spacing
    tol = 1e-9 * D
    cand = np.arange(p.n) if sel.body is None else np.flatnonzero(p.body == p.body_names.index(sel.body))
    x = p.x[cand]
    if sel.kind == "point":
        k = nearest(np.hypot(x[:, 0] - sel.point[0], x[:, 1] - sel.point[1]), x, tol)
        return cand[[k]], np.ones(1)
    if sel.kind == "box":
        x0, y0, x1, y1 = sel.box
        k = (x[:, 0] >= x0 - tol) & (x[:, 0] <= x1 + tol) & (x[:, 1] >= y0 - tol) & (x[:, 1] <= y1 + tol)
        idx = cand[k]
        w = np.full(len(idx), 1.0 / max(len(idx), 1))
    else:
        axis, side = {"top": (1, 1), "bottom": (1, -1), "right": (0, 1), "left": (0, -1)}[sel.edge]
        face = x[:, axis] + side * 0.5 * D
        outer = np.abs(face - (face.max() if side > 0 else face.min())) <= tol
        along = x[outer, 1 - axis]
        if sel.span is None:
            overlap = np.ones(len(along))
        else:
            overlap = np.clip(np.minimum(along + D / 2, sel.span[1]) - np.maximum(along - D / 2, sel.span[0]), 0, None)
            if sel.span[1] - sel.span[0] <= tol:       # a zero-length span: the one particle nearest the point
                overlap = np.zeros(len(along))
                overlap[nearest(np.abs(along - sel.span[0]), along[:, None], tol)] = 1.0
        idx = cand[outer][overlap > 0]
        w = overlap[overlap > 0]
        w = w / w.sum() if len(w) else w
    if len(idx) == 0:
        raise SceneError(field, _describe(sel), "selects no particle")
    return idx, w


def _describe(sel: Selection) -> dict:
    return {k: v for k, v in sel.__dict__.items() if v is not None}
