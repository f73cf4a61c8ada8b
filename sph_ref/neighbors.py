"""Pair search: every pair (i, j) with |r_i - r_j| <= 3h, the support of eq. 1.

The reference backend uses scipy's k-d tree. Pairs are *directed*: both (i, j)
and (j, i) appear, so that every SPH sum in the code is a plain gather
``np.add.at(out, i, term)`` over the pair list. Self pairs (i, i) are left out:
they contribute nothing to any gradient. The sums that need W(0) (interpolation,
Shepard, MLS moments) get it from the two-set mode ``pairs(x, h, y=...)``, which
keeps the self pair, or (``operators.mls_fit(self_f=...)``) add it explicitly.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .kernel import SUPPORT


@dataclass
class Pairs:
    """Directed pairs between a target set (index i) and a source set (index j).

    ``rij = x_i - y_j`` and ``r = |rij|``, sorted by i then j so that the order
    of every sum is deterministic.
    """

    i: np.ndarray
    j: np.ndarray
    rij: np.ndarray
    r: np.ndarray

    def __len__(self) -> int:
        return len(self.i)


def pairs(x, h: float, y=None, radius: float | None = None) -> Pairs:
    """All pairs within ``radius`` (default 3h, the support of eq. 1).

    ``y is None``: pairs inside the set x, both directions, no self pairs.
    Otherwise: pairs from targets x (index i) to sources y (index j).
    """
    x = np.asarray(x, dtype=float).reshape(-1, 2)
    radius = SUPPORT * h if radius is None else radius
    same = y is None
    y = x if same else np.asarray(y, dtype=float).reshape(-1, 2)
    if len(x) == 0 or len(y) == 0:
        e = np.zeros(0, dtype=np.int64)
        return Pairs(e, e.copy(), np.zeros((0, 2)), np.zeros(0))
    # A tiny relative slack so that lattice neighbours at exactly 3h are not
    # lost to round-off in the tree; the final cut below is exact. query_pairs
    # (unlike sparse_distance_matrix) keeps coincident points, r = 0.
    rad = radius * (1 + 1e-12)
    if same:
        ij = cKDTree(x).query_pairs(rad, output_type="ndarray")
        i = np.concatenate([ij[:, 0], ij[:, 1]]).astype(np.int64)
        j = np.concatenate([ij[:, 1], ij[:, 0]]).astype(np.int64)
    else:
        # one tree over both sets; keep the pairs that join a target to a source
        n = len(x)
        ij = cKDTree(np.vstack([x, y])).query_pairs(rad, output_type="ndarray")
        a, b = ij[:, 0], ij[:, 1]  # a < b, so a target-source pair has a < n <= b
        cross = (a < n) & (b >= n)
        i, j = a[cross].astype(np.int64), (b[cross] - n).astype(np.int64)
    order = np.lexsort((j, i))
    i, j = i[order], j[order]
    rij = x[i] - y[j]
    r = np.sqrt(np.einsum("pk,pk->p", rij, rij))
    inside = r <= radius
    return Pairs(i[inside], j[inside], rij[inside], r[inside])
