"""Numba twin of :mod:`sph_ref.free_surface`: eq. 6-7 and the scan region.

Same algorithm, same conventions and constants (imported from the reference, see
its module docstring): lambda = min eigenvalue of the un-inverted M_i (eq. 6),
thresholds 0.2 / 0.75, the eq. 7 normal and the scan conditions (A), (B) of
DESIGN.md section 3, boundary particles counted as neighbours.

One parallel gather over the fluid particles (``prange``: particle i writes only
its own rows) on the cell list of :mod:`sph_fast.cells` (cells of side 3h/NSUB)
built over the sources [fluid; boundary], sources copied into cell order. For
each particle:

1. :func:`_sums`: one visit of its neighbours, a branch-free loop (the support
   cut r^2 <= T is a 0/1 factor) summing e V_j r_ij (x) r_ij and e V_j r_ij with
   e = exp(-r^2/h^2) from the polynomial :func:`exp_neg_lo` (cheaper than libm's);
2. :func:`_classify`: lambda, B and the eq. 7 normal in closed form; only a
   candidate (0.2 < lambda <= 0.75, a few per cent of the particles) visits its
   neighbours a second time, looking for one in the scan region, stopping at
   the first.

Agreement with sph_ref: sums run in cell order (re-associated by the vector
loop) and exp_neg_lo differs from exp by < 1e-11 relative, so lambda and the
normals agree with sph_ref to ~1e-12 (tests: 1e-10); the margins of the
reference (SCAN_MARGIN, V_MIN) keep the flags identical. Cost: see
benchmarks/bench_free_surface.py (issue 4 item 3).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from sph_ref.free_surface import (LAM_INTERIOR, LAM_SURFACE, SCAN_MARGIN, SQRT2, V_MIN,
                                  Detection)
from sph_ref.operators import DET_M_MIN

from . import cells
from .kernel import FASTMATH, norm


#: cells of side 3h/NSUB (sph_fast.cells.build_sub): a (2 NSUB + 1)^2 block, measured
#: fastest for this loop (as for sph_fast.scheme)
NSUB = 2


@njit(cache=True, inline="always", fastmath=FASTMATH)
def exp_neg_lo(t):
    """exp(-t) for 0 <= t <= 10 (t = r^2/h^2 of eq. 1), vectorisable, relative error < 1e-11.

    exp(-t) = [exp(-t/256)]^256: Taylor polynomial of degree 6 at u = -t/256
    (|u| <= 0.04, truncation < 3e-14), then eight squarings (each doubles the
    relative error: 256 x 3e-14 ~ 8e-12 at most; measured 3.5e-12 on [0, 9]). Cheaper
    than sph_fast.kernel.exp_neg (1e-14): detection needs lambda and n to 1e-10 only,
    and this loop is all exp (issue 4 item 3).
    """
    u = t * (-1.0 / 256.0)
    y = 1.0 + u * (1.0 + u * (1.0 / 2 + u * (1.0 / 6 + u * (1.0 / 24 + u * (
        1.0 / 120 + u * (1.0 / 720))))))
    y = y * y
    y = y * y
    y = y * y
    y = y * y
    y = y * y
    y = y * y
    y = y * y
    return y * y


@njit(cache=True, fastmath=FASTMATH)
def _sums(k, X0, X1, VV, cell_start, origin, ncx, ncy, inv_cell, T, inv_h2, nsub):
    """Eq. 6 and the eq. 7 sum for the cell-sorted source k (a fluid particle).

    Returns sum_j e V_j (rx^2, rx ry, ry^2, rx, ry), e = exp(-r^2/h^2),
    r_ij = (rx, ry), over sources with r <= 3h (the exact cut r^2 <= T). The self
    pair and coincident sources have r_ij = 0 and add exactly 0, as in sph_ref.
    Branch-free inner loop (the cut is a 0/1 factor on V_j).
    """
    px = X0[k]
    py = X1[k]
    cy0, cy1, cx0, cx1 = cells.row_ranges_sub(px, py, cell_start, origin, ncx, ncy,
                                              inv_cell, nsub)
    s00 = 0.0
    s01 = 0.0
    s11 = 0.0
    g0 = 0.0
    g1 = 0.0
    for cy in range(cy0, cy1 + 1):
        row = cy * ncx
        # unsigned indices: no negative-index wrap-around test in the loop
        for q in range(np.uint64(cell_start[row + cx0]), np.uint64(cell_start[row + cx1 + 1])):
            rx = px - X0[q]
            ry = py - X1[q]
            r2 = rx * rx + ry * ry
            e = exp_neg_lo(min(r2 * inv_h2, 10.0)) * VV[q] * (1.0 if r2 <= T else 0.0)
            ex = e * rx
            ey = e * ry
            s00 += ex * rx
            s01 += ex * ry
            s11 += ey * ry
            g0 += ex
            g1 += ey
    return s00, s01, s11, g0, g1


@njit(cache=True)
def _classify(k, s00, s01, s11, g0, g1, X0, X1, cell_start, origin, ncx, ncy, inv_cell,
              T, h, cw, nsub):
    """lambda (eq. 6), the eq. 7 normal and the scan region (A), (B) for source k from its
    sums. Returns (lambda, n0, n1, flags): flags bit 0 surface, bit 1 candidate,
    bit 2 B = I fallback; the normal is the eq. 7 one where lambda <= 0.75, else 0."""
    # eq. 6: M = sum gradW (x) (r_j - r_i) V_j = cw S_rr; sum gradW V_j = -cw S_r
    m00 = cw * s00
    m01 = cw * s01
    m11 = cw * s11
    g0 = -cw * g0
    g1 = -cw * g1
    half = 0.5 * (m00 - m11)
    li = 0.5 * (m00 + m11) - np.sqrt(half * half + m01 * m01)
    if li < 0.0:
        li = 0.0
    det = m00 * m11 - m01 * m01
    fl = 0
    if not (det > DET_M_MIN):
        fl |= 4
    if li > LAM_INTERIOR:
        return li, 0.0, 0.0, fl
    # eq. 7 with the guarded inverse B = M^-1 (B = I where det <= DET_M_MIN)
    if fl & 4:
        v0 = -g0
        v1 = -g1
    else:
        v0 = -(m11 * g0 - m01 * g1) / det
        v1 = -(m00 * g1 - m01 * g0) / det
    vn = np.sqrt(v0 * v0 + v1 * v1)
    if not vn * h > V_MIN:                   # no direction: not flagged (module docstring)
        return li, 0.0, 0.0, fl | (1 if li <= LAM_SURFACE else 2)
    n0 = v0 / vn
    n1 = v1 / vn
    if li <= LAM_SURFACE:
        return li, n0, n1, fl | 1
    fl |= 2
    # step 2: look for a neighbour in the scan region (A) or (B); stop at the first
    lim = h * (1.0 - SCAN_MARGIN)
    rsplit = SQRT2 * h
    px = X0[k]
    py = X1[k]
    tx = px + h * n0
    ty = py + h * n1
    cy0, cy1, cx0, cx1 = cells.row_ranges_sub(px, py, cell_start, origin, ncx, ncy,
                                              inv_cell, nsub)
    for cy in range(cy0, cy1 + 1):
        row = cy * ncx
        for q in range(cell_start[row + cx0], cell_start[row + cx1 + 1]):
            if q == k:
                continue
            rx = px - X0[q]
            ry = py - X1[q]
            r2 = rx * rx + ry * ry
            if not r2 <= T:
                continue
            d0 = X0[q] - tx
            d1 = X1[q] - ty
            if np.sqrt(r2) >= rsplit:
                hit = np.sqrt(d0 * d0 + d1 * d1) < lim                      # (A)
            else:
                hit = abs(d0 * n0 + d1 * n1) + abs(-d0 * n1 + d1 * n0) < lim  # (B)
            if hit:
                return li, n0, n1, fl
    return li, n0, n1, fl | 1


@njit(cache=True, parallel=True)
def _detect(x, xs, Vs, h, nsub):
    """Steps 1-2 of section 3 for fluid x (the first n sources) over sources xs, volumes Vs.

    Returns lam (n,), normal (n,2) [eq. 7 where lam <= 0.75], flags (n,) int8.
    """
    n = x.shape[0]
    ns = xs.shape[0]
    order, cell_start, origin, ncx, ncy, inv_cell = cells.build_sub(xs, h, nsub)
    # sources copied into cell order (serial: a parallel region costs more than the copy):
    # a neighbour visit then reads contiguous runs
    X0 = np.empty(ns)
    X1 = np.empty(ns)
    VV = np.empty(ns)
    for k in range(ns):
        j = order[k]
        X0[k] = xs[j, 0]
        X1[k] = xs[j, 1]
        VV[k] = Vs[j]
    T = cells.r2_cut(h)
    inv_h2 = 1.0 / (h * h)
    cw = 2.0 * norm(h) * inv_h2       # -W'(r)/r = cw exp(-r^2/h^2) (eq. 1)
    lam = np.zeros(n)
    normal = np.zeros((n, 2))
    flags = np.zeros(n, dtype=np.int8)
    for k in prange(ns):              # one parallel region; targets in cell order
        i = order[k]
        if i >= n:                    # a boundary particle: a source, not a target
            continue
        s00, s01, s11, g0, g1 = _sums(k, X0, X1, VV, cell_start, origin, ncx, ncy, inv_cell,
                                      T, inv_h2, nsub)
        li, n0, n1, fl = _classify(k, s00, s01, s11, g0, g1, X0, X1, cell_start, origin, ncx,
                                   ncy, inv_cell, T, h, cw, nsub)
        lam[i] = li
        normal[i, 0] = n0
        normal[i, 1] = n1
        flags[i] = fl
    return lam, normal, flags


def detect(x, V, h: float, boundary=None) -> Detection:
    """Free-surface particles and normals (section 3, eq. 6-7, scan region); twin of
    :func:`sph_ref.free_surface.detect`, same signature and result."""
    x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1, 2)
    V = np.ascontiguousarray(V, dtype=np.float64).reshape(-1)
    if boundary is not None and len(boundary[0]):
        xs = np.ascontiguousarray(np.vstack([x, np.asarray(boundary[0], float).reshape(-1, 2)]))
        Vs = np.ascontiguousarray(np.concatenate([V, np.asarray(boundary[1], float).reshape(-1)]))
    else:
        xs, Vs = x, V
    if len(x) == 0:
        e2, e1 = np.zeros((0, 2)), np.zeros(0, dtype=bool)
        return Detection(np.zeros(0), e2, e1, e1.copy(), e2.copy(), e1.copy())
    lam, scan_normal, flags = _detect(x, xs, Vs, float(h), NSUB)
    is_surface = (flags & 1).astype(bool)
    normal = np.where(is_surface[:, None], scan_normal, 0.0)
    return Detection(lam, normal, is_surface, (flags & 2).astype(bool), scan_normal,
                     (flags & 4).astype(bool))
