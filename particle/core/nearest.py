"""The one rule by which a point picks a particle or a node, shared by every solver: the smallest distance,
and at a tie (within a tolerance) the candidate of smallest coordinates, x first, then y."""
from __future__ import annotations

import numpy as np


def nearest(dist: np.ndarray, coords: np.ndarray, tol: float) -> int:
    """Index of the smallest of `dist`; at a tie within `tol` the one of smallest `coords` (lexicographic)."""
    tied = np.flatnonzero(dist <= dist.min() + tol)
    return int(tied[np.lexsort(coords[tied].T[::-1])[0]])
