"""Which bonds a line or a segment cuts: one rule for weaken lines, section probes and notches.

A bond i-j is cut when its end points lie on different sides of the line. A point exactly on the line
(within `tol`) belongs to the positive side, so a line through particle centres, or through a bond's
end, still cuts the bonds that cross it (half-open rule: for x = a the positive side is x >= a, the
cut falls between the column at a and the one before it). A bond lying along the line is not cut.

For a segment from A to B, with t = (B - A)/|B - A| and the right-hand normal n = (t_y, -t_x), the
signed distance is s(X) = n.(X - A); the crossing point X* = P + (Q - P) s_P / (s_P - s_Q) must lie
on the segment: 0 <= t.(X* - A) <= |B - A| (within tol). A segment pointing along +y gives n = +x,
so it splits like the line x = a.
"""
from __future__ import annotations

import numpy as np

from .scene.schema import SceneError

LINE_TOL = 1e-9      # a bond end within LINE_TOL * spacing of a line lies on it


def line_cuts(ci: np.ndarray, cj: np.ndarray, at: float, tol: float) -> np.ndarray:
    """Mask of bonds with end coordinates ci, cj (normal to the line) cut by the line coordinate = at."""
    return (np.asarray(ci) >= at - tol) != (np.asarray(cj) >= at - tol)


def segment_cuts(xi: np.ndarray, xj: np.ndarray, a: tuple[float, float], b: tuple[float, float],
                 tol: float) -> np.ndarray:
    """Mask of bonds with end points xi, xj (n x 2) cut by the segment a-b (rule in the module doc)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    length = float(np.hypot(*(b - a)))
    if length <= tol:
        return np.zeros(len(xi), bool)
    t = (b - a) / length
    n = np.array([t[1], -t[0]])
    si, sj = (xi - a) @ n, (xj - a) @ n
    cut = (si >= -tol) != (sj >= -tol)
    frac = np.divide(si, si - sj, out=np.zeros_like(si), where=cut)
    along = (xi - a + (xj - xi) * frac[:, None]) @ t
    return cut & (along >= -tol) & (along <= length + tol)


def bond_ends(x: np.ndarray, i: np.ndarray, r0: np.ndarray, e: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Coordinate k of the two ends of bonds i -> i + r0 e (an image bond's far end is the image)."""
    ci = x[i, k]
    return ci, ci + r0 * e


def require_cut(cut: np.ndarray, ci: np.ndarray, cj: np.ndarray, at: float, tol: float, field: str,
                centres: np.ndarray | None = None) -> np.ndarray:
    """Refuse a line that cuts no bond, naming the nearest positions that do (the particle centres
    below and above `at` that are a bond's far end), else return the mask unchanged. With `centres`
    (the particles' coordinates normal to the line), a line with particles on both sides is kept even
    if it cuts no bond: the bonds there were removed (a notch), so its value is a true zero."""
    if cut.any():
        return cut
    if centres is not None and np.any(centres < at - tol) and np.any(centres >= at - tol):
        return cut
    lo, hi = np.minimum(ci, cj), np.maximum(ci, cj)
    valid = np.unique(hi[hi > lo + tol])
    below, above = valid[valid < at], valid[valid > at]
    near = [f"{v:.6g}" for v in (below[-1:].tolist() + above[:1].tolist())]
    raise SceneError(field, at, "cuts no bond (a line on a face or outside the bodies); "
                     f"nearest positions that do: {' or '.join(near) if near else 'none'}")


def bonds_cut_by_line(x: np.ndarray, i: np.ndarray, r0: np.ndarray, ex: np.ndarray, ey: np.ndarray, axis: str,
                      at: float, spacing: float, field: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(mask of the bonds i -> i + r0 e cut by the line axis = at, coordinate of their i ends); with
    `field`, a line that cuts none is refused under that name (`require_cut`)."""
    k = 0 if axis == "x" else 1
    ci, cj = bond_ends(x, i, r0, ex if k == 0 else ey, k)
    tol = LINE_TOL * spacing
    cut = line_cuts(ci, cj, at, tol)
    if field is not None:
        require_cut(cut, ci, cj, at, tol, field, x[:, k])
    return cut, ci
