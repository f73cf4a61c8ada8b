"""Numba twin of :mod:`sph_ref.free_surface`: eq. 6-7 and the scan region.

Same algorithm, same conventions and constants (imported from the reference, see
its module docstring): lambda = min eigenvalue of the un-inverted M_i (eq. 6),
thresholds 0.2 / 0.75, the eq. 7 normal and the scan conditions (A), (B) of
DESIGN.md section 3, boundary particles counted as neighbours.

Two parallel gathers over the fluid particles (``prange``: particle i writes only
its own rows) on the cell list of :mod:`sph_fast.cells` (cells of side 3h/NSUB)
built over the sources [fluid; boundary], sources copied into cell order:

1. :func:`_step1`: per particle one visit of its neighbours, a branch-free loop
   (the support cut r^2 <= T is a 0/1 factor) summing e V_j r_ij (x) r_ij and
   e V_j r_ij with e = exp(-r^2/h^2) from the polynomial :func:`exp_neg_lo`
   (cheaper than libm's exp; measured, see the benchmark);
2. :func:`_step2`: lambda, B and the eq. 7 normal in closed form; only a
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


@njit(cache=True, parallel=True, fastmath=FASTMATH)
def _step1(X0, X1, VV, FL, cell_start, origin, ncx, ncy, inv_cell, h, nsub):
    """Eq. 6 and the eq. 7 sum for the fluid targets (FL[k] = 1) of cell-sorted sources.

    Returns S (ns, 5): sum_j e V_j (rx^2, rx ry, ry^2, rx, ry), e = exp(-r^2/h^2),
    r_ij = (rx, ry), over sources with r <= 3h (the exact cut r^2 <= T). The self
    pair and coincident sources have r_ij = 0 and add exactly 0, as in sph_ref.
    Branch-free inner loop (the cut is a 0/1 factor on V_j).
    """
    ns = X0.shape[0]
    T = cells.r2_cut(h)
    inv_h2 = 1.0 / (h * h)
    S = np.zeros((ns, 5))
    for k in prange(ns):
        if FL[k] == 0:
            continue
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
        S[k, 0] = s00
        S[k, 1] = s01
        S[k, 2] = s11
        S[k, 3] = g0
        S[k, 4] = g1
    return S


@njit(cache=True, parallel=True)
def _step2(S, X0, X1, FL, order, cell_start, origin, ncx, ncy, inv_cell, n, h, nsub):
    """lambda (eq. 6), the eq. 7 normal and the scan region (A), (B) from the sums S.

    Returns lam (n,), normal (n,2) [eq. 7 where lam <= 0.75], flags (n,) int8 (bit 0
    surface, bit 1 candidate, bit 2 B = I fallback), at the original indices.
    """
    ns = X0.shape[0]
    T = cells.r2_cut(h)
    cw = 2.0 * norm(h) / (h * h)      # -W'(r)/r = cw exp(-r^2/h^2) (eq. 1)
    lim = h * (1.0 - SCAN_MARGIN)
    rsplit = SQRT2 * h
    lam = np.zeros(n)
    normal = np.zeros((n, 2))
    flags = np.zeros(n, dtype=np.int8)
    for k in prange(ns):
        if FL[k] == 0:
            continue
        i = order[k]
        # eq. 6: M = sum gradW (x) (r_j - r_i) V_j = cw S_rr; sum gradW V_j = -cw S_r
        m00 = cw * S[k, 0]
        m01 = cw * S[k, 1]
        m11 = cw * S[k, 2]
        g0 = -cw * S[k, 3]
        g1 = -cw * S[k, 4]
        half = 0.5 * (m00 - m11)
        li = 0.5 * (m00 + m11) - np.sqrt(half * half + m01 * m01)
        if li < 0.0:
            li = 0.0
        lam[i] = li
        det = m00 * m11 - m01 * m01
        fl = 0
        if not (det > DET_M_MIN):
            fl |= 4
        if li > LAM_INTERIOR:
            flags[i] = fl
            continue
        # eq. 7 with the guarded inverse B = M^-1 (B = I where det <= DET_M_MIN)
        if fl & 4:
            v0 = -g0
            v1 = -g1
        else:
            v0 = -(m11 * g0 - m01 * g1) / det
            v1 = -(m00 * g1 - m01 * g0) / det
        vn = np.sqrt(v0 * v0 + v1 * v1)
        n0 = 0.0
        n1 = 0.0
        ok = vn * h > V_MIN
        if ok:
            n0 = v0 / vn
            n1 = v1 / vn
        normal[i, 0] = n0
        normal[i, 1] = n1
        if li <= LAM_SURFACE:
            flags[i] = fl | 1
            continue
        fl |= 2
        if not ok:
            flags[i] = fl
            continue
        # step 2: look for a neighbour in the scan region (A) or (B); stop at the first
        px = X0[k]
        py = X1[k]
        tx = px + h * n0
        ty = py + h * n1
        cy0, cy1, cx0, cx1 = cells.row_ranges_sub(px, py, cell_start, origin, ncx, ncy,
                                                  inv_cell, nsub)
        found = False
        for cy in range(cy0, cy1 + 1):
            if found:
                break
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
                    found = True
                    break
        if not found:
            fl |= 1
        flags[i] = fl
    return lam, normal, flags


@njit(cache=True, parallel=True)
def _detect(x, xs, Vs, h, nsub):
    """Steps 1-2 of section 3 for fluid x (the first n sources) over sources xs, volumes Vs."""
    n = x.shape[0]
    ns = xs.shape[0]
    order, cell_start, origin, ncx, ncy, inv_cell = cells.build_sub(xs, h, nsub)
    # sources copied into cell order: a neighbour visit reads contiguous runs
    X0 = np.empty(ns)
    X1 = np.empty(ns)
    VV = np.empty(ns)
    FL = np.empty(ns, dtype=np.int8)
    for k in prange(ns):
        j = order[k]
        X0[k] = xs[j, 0]
        X1[k] = xs[j, 1]
        VV[k] = Vs[j]
        FL[k] = 1 if j < n else 0
    S = _step1(X0, X1, VV, FL, cell_start, origin, ncx, ncy, inv_cell, h, nsub)
    return _step2(S, X0, X1, FL, order, cell_start, origin, ncx, ncy, inv_cell, n, h, nsub)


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
