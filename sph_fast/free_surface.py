"""Numba twin of :mod:`sph_ref.free_surface`: eq. 6-7 and the scan region.

Same algorithm, same conventions and constants (imported from the reference, see
its module docstring): lambda = min eigenvalue of the un-inverted M_i (eq. 6),
thresholds 0.2 / 0.75, the eq. 7 normal and the scan conditions (A), (B) of
DESIGN.md section 3, boundary particles counted as neighbours.

One parallel gather over the fluid particles (one ``prange`` region per call, outputs
allocated outside it; particle i writes only its own outputs, so the result does not
depend on the number of threads):

1. **Cells** (:func:`build_strips`): a counting sort of the sources [fluid; boundary]
   into cells 3h/NY tall and 3h/NX wide (thin in x), sources copied into cell
   order. A grid row of cells is then one contiguous run sorted by cell column,
   and in each of the 2 NY + 1 rows that can reach particle i the sources within
   3h lie in a column window computed from the row's distance to i
   (:func:`row_window`, integer arithmetic and one sqrt). With NY = 1 (three rows)
   that is about 1.9 candidates per pair of the support, against 2.2 for the square
   3h/2 block; finer rows waste fewer candidates but cost a loop each (measured:
   no faster). The windows of a particle are all computed before its first sum
   (:func:`_msum_rows`), so that their latency overlaps the sums.
2. **Step 1 (eq. 6)** (:func:`_msum`): M_i = cw sum_j e V_j r_ij (x) r_ij with
   e = exp(-r^2/h^2) (M is symmetric for the radial kernel: three sums), one
   branch-free vector loop per row. Each grid row is followed by PAD dummy sources
   (far away, V = 0), so a window can be rounded up to a multiple of the vector
   width (4 doubles) without reading past its row: no scalar remainder loop.
   exp is the polynomial :func:`exp_m32` (cheaper than libm's, vectorisable).
3. **Step 2** (:func:`_step2`) only where lambda <= 0.75 (a few per cent of the
   particles): a second visit for sum_j grad W_ij V_j (eq. 7), the normal, and for
   candidates (0.2 < lambda <= 0.75) the scan region (A), (B), stopping at the first
   neighbour inside.

:func:`matrix_M` returns step 1's M_i (same cells, windows and loop), for tests.

**From the rhs's moments** (``detect(..., moments=(M, gsum))``, the paper's "very low
cost if the renormalization matrix is already computed"): sph_fast.scheme.rhs(...,
moments=True) returns eq. 6's M_i and eq. 7's sum over the windows of its density-gradient
pass (sph_fast.operators._moments_pass, no cell list or windows of its own), so step 1 is free
and only step 2 runs: :func:`_classify_moments` (lambda, the normals where lambda <=
0.75; serial, one pass over M) and :func:`_scan_candidates` (the scan region, serial,
on cells of only the sources within reach of a candidate, :func:`_near_candidates`).
Same result as without moments (flags identical, lambda and normals to round-off).
The driver (sph2d.run) uses it at output times: the k1 rhs of the next step is the
rhs at the output state.

Agreement with sph_ref: sums run in cell order (re-associated by the vector loop)
and exp_m32 differs from exp by ~1e-12 relative, so lambda and the normals agree
with sph_ref to ~1e-12 (tests: 1e-10); the margins of the reference (SCAN_MARGIN,
V_MIN) keep the flags identical. Cost: see benchmarks/bench_free_surface.py
(issue 4 item 3).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from sph_ref.free_surface import (LAM_INTERIOR, LAM_SURFACE, SCAN_MARGIN, SQRT2, V_MIN,
                                  Detection)
from sph_ref.kernel import SUPPORT
from sph_ref.operators import DET_M_MIN

from . import cells
from .kernel import FASTMATH, norm

#: cells 3h/NX wide and 3h/NY tall (measured fastest at 80k particles: thin cells make
#: the column window of a row nearly exact, short rows cost a loop each)
NX = 16
NY = 1
#: dummy sources after each grid row: a window rounded up to a multiple of 4 stays in its row
PAD = 3
#: position of the dummies (r^2 ~ 1e300: finite, far outside the support)
FAR = 1e150


@njit(cache=True, inline="always", fastmath=FASTMATH)
def exp_m32(u):
    """exp(-32 u) for 0 <= u <= 9/32, i.e. exp(-r^2/h^2) of eq. 1 at u = r^2/(32 h^2), r <= 3h.

    [p(u)]^32 with p the degree-7 Chebyshev interpolant of exp(-u) on [0, 9/32]
    (error 3.5e-14 relative, times 32 through the five squarings), evaluated by
    Estrin's scheme (shorter dependency chain than Horner's: the loop is latency
    bound). Measured relative error 1.1e-12 on [0, 9/32] (tests: < 3e-12). Outside
    the support the result is not used (the loop masks it), whatever it is.
    """
    u2 = u * u
    a0 = 0.9999999999999737 + u * -0.999999999988039
    a1 = 0.49999999910742843 + u * -0.16666664124712557
    a2 = 0.04166631039497174 + u * -0.008330613535710957
    a3 = 0.0013773245206543238 + u * -0.0001724804718575428
    y = (a0 + u2 * a1) + (u2 * u2) * (a2 + u2 * a3)
    y = y * y
    y = y * y
    y = y * y
    y = y * y
    return y * y


@njit(cache=True)
def build_strips(xs, h, nx, ny):
    """Counting-sort cell list of the sources xs (Ns,2): cells (3h/nx) x (3h/ny), PAD
    dummies after each grid row of cells.

    Returns (order, cs, origin, ncx, ncy, icw, ich): ``order`` (Np,) source index at
    each sorted position, -1 for a dummy; the sources of cell (cx, cy) are at
    positions ``cs[cy*(ncx+1) + cx] : cs[cy*(ncx+1) + cx + 1]`` and the dummies of row
    cy at ``cs[cy*(ncx+1) + ncx] : cs[(cy+1)*(ncx+1)]``; icw, ich = 1/cell width,
    1/cell height. Cells grow (same aspect) when the bounding box would need more than
    4 Ns + 4096 of them (a particle thrown far away), as in sph_fast.cells.build_sub;
    non-finite sources are in no cell (nobody's neighbour).
    """
    n = xs.shape[0]
    xmin, xmax, ymin, ymax = cells.finite_bbox(xs)
    reach = SUPPORT * h * (1.0 + cells.CELL_MARGIN)
    cw = reach / nx
    ch = reach / ny
    wx = xmax - xmin
    wy = ymax - ymin
    max_cells = 4.0 * n + 4096.0
    if (wx / cw + 1.0) * (wy / ch + 1.0) > max_cells:
        lo = 1.0
        hi = max(wx / cw, wy / ch) + 2.0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if (wx / (cw * mid) + 1.0) * (wy / (ch * mid) + 1.0) > max_cells:
                lo = mid
            else:
                hi = mid
        cw *= hi
        ch *= hi
    icw = 1.0 / cw
    ich = 1.0 / ch
    ncx = np.int64(wx * icw) + 1
    ncy = np.int64(wy * ich) + 1
    stride = ncx + 1                      # slot ncx of a row: its dummies
    nslot = ncy * stride
    cid = np.empty(n, dtype=np.int64)
    cs = np.zeros(nslot + 1, dtype=np.int64)
    for i in range(n):
        a = xs[i, 0]
        b = xs[i, 1]
        c = -1
        if np.isfinite(a) and np.isfinite(b):
            cx = min(np.int64((a - xmin) * icw), ncx - 1)
            cy = min(np.int64((b - ymin) * ich), ncy - 1)
            c = cy * stride + cx
            cs[c + 1] += 1
        cid[i] = c
    for cy in range(ncy):
        cs[cy * stride + ncx + 1] = PAD
    for c in range(nslot):
        cs[c + 1] += cs[c]
    fill = cs[:-1].copy()
    order = np.full(cs[nslot], -1, dtype=np.int64)
    for i in range(n):  # stable: within a cell, increasing source index
        c = cid[i]
        if c >= 0:
            order[fill[c]] = i
            fill[c] += 1
    origin = np.empty(2)
    origin[0] = xmin
    origin[1] = ymin
    return order, cs, origin, ncx, ncy, icw, ich


@njit(cache=True, inline="always")
def row_span(py, oy, ncy, ich, R):
    """Grid rows r0..r1 that can hold sources within R of height py."""
    r0 = max(np.int64(np.floor((py - R - oy) * ich)), 0)
    r1 = min(np.int64(np.floor((py + R - oy) * ich)), ncy - 1)
    return r0, r1


@njit(cache=True, inline="always")
def row_window(px, py, r, cs, ox, oy, ncx, icw, ich, R):
    """Sorted positions [lo, hi) of the cells of grid row r that can hold sources within R
    of (px, py): the columns covering |x - px| <= sqrt(R^2 - dy^2), dy the distance from
    py to the row's band.

    The band is widened by 1e-7 of a cell and the half-width by a relative 1e-9 so that
    round-off in the cell index never drops a source; the exact cut is r^2 <= r2_cut(h)
    in the loops (the cell index is monotone in x, so every source of the row in that
    x range lies in these columns).
    """
    ch = 1.0 / ich
    y0 = oy + r * ch
    dy = max(0.0, max(y0 - py, py - (y0 + ch)) - 1e-7 * ch)
    w2 = R * R - dy * dy
    if w2 < 0.0:
        w2 = 0.0
    w = np.sqrt(w2) * (1.0 + 1e-9) + 1e-9 * R
    fa = (px - w - ox) * icw
    fb = (px + w - ox) * icw
    ca = np.int64(0)
    if fa > 0.0:
        ca = min(np.int64(fa), ncx - 1)
    cb = ncx - 1
    if fb < ncx - 1:
        cb = max(np.int64(np.floor(fb)), 0)
    base = r * (ncx + 1)
    return cs[base + ca], cs[base + cb + 1]


@njit(cache=True, fastmath=FASTMATH)
def _msum(px, py, X0, X1, VV, lo, hi, T, cu):
    """Eq. 6 sums over one row window: sum_j e V_j (rx^2, rx ry, ry^2), r_ij = (rx, ry),
    e = exp(-r^2/h^2), over the sources with r^2 <= T (the exact cut of sph_ref).

    The range is rounded up to a multiple of 4 (the row's dummies and the row's other
    sources beyond the window are outside the support: masked to exactly 0), so the
    vector loop has no remainder. Branch-free: the cut is a select on e V_j (the
    exp of a masked lane may be anything). r^2 = rx^2 + ry^2 is rounded as sph_ref
    rounds it (rx^2 and ry^2 are needed by the sums, so fastmath's contraction does not
    fuse them into an FMA), hence the cut is bitwise sph_ref's. The self pair and
    coincident sources have r_ij = 0 and add exactly 0, as in sph_ref.
    """
    s00 = 0.0
    s01 = 0.0
    s11 = 0.0
    m = (hi - lo + 3) & ~3
    for q in range(np.uint64(lo), np.uint64(lo + m)):
        rx = px - X0[q]
        ry = py - X1[q]
        rxx = rx * rx
        ryy = ry * ry
        rxy = rx * ry
        r2 = rxx + ryy
        e = exp_m32(r2 * cu) * VV[q]
        w = e if r2 <= T else 0.0
        s00 += w * rxx
        s01 += w * rxy
        s11 += w * ryy
    return s00, s01, s11


@njit(cache=True)
def _gsum(px, py, X0, X1, VV, lo, hi, T, inv_h2):
    """The eq. 7 sum over one row window: sum_j e V_j r_ij over r^2 <= T (libm exp, no
    fastmath: this second visit is only for lambda <= 0.75)."""
    g0 = 0.0
    g1 = 0.0
    for q in range(lo, hi):
        rx = px - X0[q]
        ry = py - X1[q]
        r2 = rx * rx + ry * ry
        w = np.exp(-min(r2 * inv_h2, 10.0)) * VV[q]
        w = w if r2 <= T else 0.0
        g0 += w * rx
        g1 += w * ry
    return g0, g1


@njit(cache=True)
def _in_umbrella(px, py, n0, n1, X0, X1, lo, hi, T, h):
    """Step 2: is one of the sources [lo, hi) within 3h in the scan region (A) or (B) of
    DESIGN section 3 (strict inequalities with the margin SCAN_MARGIN, as sph_ref)?"""
    lim = h * (1.0 - SCAN_MARGIN)
    rsplit = SQRT2 * h
    tx = px + h * n0
    ty = py + h * n1
    for q in range(lo, hi):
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
            return True
    return False


@njit(cache=True, inline="always")
def _msum_rows(px, py, r0, r1, X0, X1, VV, cs, ox, oy, ncx, icw, ich, R, T, cu):
    """Step 1 sums (eq. 6's M_i and eq. 7's sum) of one target over its rows r0..r1. Up to three rows (NY = 1) the
    windows are all computed before the first sum, so that their integer work overlaps
    instead of stalling each row's vector loop."""
    s00 = 0.0
    s01 = 0.0
    s11 = 0.0
    if r1 - r0 <= 2:
        la, ha = row_window(px, py, r0, cs, ox, oy, ncx, icw, ich, R)
        lb, hb = row_window(px, py, min(r0 + 1, r1), cs, ox, oy, ncx, icw, ich, R)
        lc, hc = row_window(px, py, r1, cs, ox, oy, ncx, icw, ich, R)
        if r1 == r0:
            hb = lb
            hc = lc
        elif r1 == r0 + 1:
            hc = lc
        a, b, c = _msum(px, py, X0, X1, VV, la, ha, T, cu)
        s00 += a
        s01 += b
        s11 += c
        a, b, c = _msum(px, py, X0, X1, VV, lb, hb, T, cu)
        s00 += a
        s01 += b
        s11 += c
        a, b, c = _msum(px, py, X0, X1, VV, lc, hc, T, cu)
        s00 += a
        s01 += b
        s11 += c
        return s00, s01, s11
    for r in range(r0, r1 + 1):
        lo, hi = row_window(px, py, r, cs, ox, oy, ncx, icw, ich, R)
        a, b, c = _msum(px, py, X0, X1, VV, lo, hi, T, cu)
        s00 += a
        s01 += b
        s11 += c
    return s00, s01, s11


@njit(cache=True, inline="always")
def _lambda(s00, s01, s11, cw):
    """Eq. 6 from the sums: M = sum gradW (x) (r_j - r_i) V_j = cw S_rr, its minimum
    eigenvalue lambda (clipped at 0) and det M."""
    m00 = cw * s00
    m01 = cw * s01
    m11 = cw * s11
    half = 0.5 * (m00 - m11)
    li = 0.5 * (m00 + m11) - np.sqrt(half * half + m01 * m01)
    return max(li, 0.0), m00 * m11 - m01 * m01


@njit(cache=True)
def _step2(k, li, det, s00, s01, s11, X0, X1, VV, cs, ox, oy, ncx, ncy, icw, ich, R, T, h,
           cw, inv_h2):
    """For sorted target k with lambda <= 0.75: the eq. 7 normal (a second visit of the
    windows for sum_j grad W_ij V_j) and, for a candidate, the scan region.

    Returns (n0, n1, flags): flags bit 0 surface, bit 1 candidate, bit 2 B = I fallback;
    the normal is the eq. 7 one where defined, else 0.
    """
    fl = 0 if det > DET_M_MIN else 4
    px = X0[k]
    py = X1[k]
    r0, r1 = row_span(py, oy, ncy, ich, R)
    g0 = 0.0
    g1 = 0.0
    for r in range(r0, r1 + 1):
        lo, hi = row_window(px, py, r, cs, ox, oy, ncx, icw, ich, R)
        a, b = _gsum(px, py, X0, X1, VV, lo, hi, T, inv_h2)
        g0 += a
        g1 += b
    # sum gradW V_j = -cw S_r; eq. 7 with the guarded B = M^-1 (B = I: fallback)
    g0 = -cw * g0
    g1 = -cw * g1
    m00 = cw * s00
    m01 = cw * s01
    m11 = cw * s11
    if fl & 4:
        v0 = -g0
        v1 = -g1
    else:
        v0 = -(m11 * g0 - m01 * g1) / det
        v1 = -(m00 * g1 - m01 * g0) / det
    vn = np.sqrt(v0 * v0 + v1 * v1)
    if not vn * h > V_MIN:            # no direction: not flagged (sph_ref docstring)
        return 0.0, 0.0, fl | (1 if li <= LAM_SURFACE else 2)
    n0 = v0 / vn
    n1 = v1 / vn
    if li <= LAM_SURFACE:
        return n0, n1, fl | 1
    for r in range(r0, r1 + 1):       # the scan region: stop at the first neighbour inside
        lo, hi = row_window(px, py, r, cs, ox, oy, ncx, icw, ich, R)
        if _in_umbrella(px, py, n0, n1, X0, X1, lo, hi, T, h):
            return n0, n1, fl | 2
    return n0, n1, fl | 3


@njit(cache=True)
def _outputs(n):
    """lam = 0, normal = 0, flags = 5 (isolated) for n particles, allocated outside the
    parallel region (numba would make each array fill a parallel region of its own)."""
    return np.zeros(n), np.zeros((n, 2)), np.full(n, 5, dtype=np.int8)


@njit(cache=True)
def _in_cell_order(xs, Vs, order):
    """Source coordinates and volumes in cell order (order[k] = -1: a row's dummy source,
    placed at FAR with zero volume). Serial: a parallel region costs more than the copy."""
    npos = order.shape[0]
    X0 = np.empty(npos)
    X1 = np.empty(npos)
    VV = np.empty(npos)
    for k in range(npos):
        j = order[k]
        X0[k] = xs[j, 0] if j >= 0 else FAR
        X1[k] = xs[j, 1] if j >= 0 else FAR
        VV[k] = Vs[j] if j >= 0 else 0.0
    return X0, X1, VV


@njit(cache=True, parallel=True)
def _detect(xs, Vs, n, h, nx, ny):
    """Steps 1-2 of section 3 for the fluid (the first n of the sources xs, volumes Vs).

    Returns lam (n,), normal (n,2) [eq. 7 where lam <= 0.75], flags (n,) int8 (see
    :func:`_step2`).
    """
    order, cs, origin, ncx, ncy, icw, ich = build_strips(xs, h, nx, ny)
    X0, X1, VV = _in_cell_order(xs, Vs, order)
    npos = order.shape[0]
    T = cells.r2_cut(h)
    inv_h2 = 1.0 / (h * h)
    cu = inv_h2 / 32.0
    cw = 2.0 * norm(h) * inv_h2       # -W'(r)/r = cw exp(-r^2/h^2) (eq. 1)
    R = SUPPORT * h * (1.0 + 1e-9)
    ox = origin[0]
    oy = origin[1]
    # a non-finite fluid particle is in no cell: no neighbour, lambda = 0, flagged with
    # no normal and B = I, as sph_ref's isolated particle
    lam, normal, flags = _outputs(n)
    # targets in cell order: neighbouring targets share rows in cache
    for k in prange(npos):
        i = order[k]
        if i < 0 or i >= n:           # a dummy or a boundary particle: a source only
            continue
        px = X0[k]
        py = X1[k]
        r0, r1 = row_span(py, oy, ncy, ich, R)
        s00, s01, s11 = _msum_rows(px, py, r0, r1, X0, X1, VV, cs, ox, oy, ncx, icw, ich, R,
                                   T, cu)
        li, det = _lambda(s00, s01, s11, cw)
        lam[i] = li
        if li > LAM_INTERIOR:         # interior: no normal
            flags[i] = 0 if det > DET_M_MIN else 4
        else:
            n0, n1, fl = _step2(k, li, det, s00, s01, s11, X0, X1, VV, cs, ox, oy, ncx, ncy,
                                icw, ich, R, T, h, cw, inv_h2)
            normal[i, 0] = n0
            normal[i, 1] = n1
            flags[i] = fl
    return lam, normal, flags


@njit(cache=True)
def _near_candidates(xs, flags, h):
    """Indices of the sources xs that can lie within 3h of a candidate (flags bit 3):
    those in the candidates' cells or the 8 around them, on a grid of cells slightly
    wider than 3h over the candidates' bounding box (so every source within 3h of a
    candidate is kept). All sources when that grid would exceed 4 Ns + 4096 cells."""
    ns = xs.shape[0]
    n = flags.shape[0]
    cmin0 = np.inf
    cmin1 = np.inf
    cmax0 = -np.inf
    cmax1 = -np.inf
    for i in range(n):
        if flags[i] & 8:
            cmin0 = min(cmin0, xs[i, 0])
            cmin1 = min(cmin1, xs[i, 1])
            cmax0 = max(cmax0, xs[i, 0])
            cmax1 = max(cmax1, xs[i, 1])
    side = SUPPORT * h * (1.0 + 1e-6)
    inv = 1.0 / side
    ox = cmin0 - side
    oy = cmin1 - side
    nx = np.int64((cmax0 - cmin0) / side) + 3
    ny = np.int64((cmax1 - cmin1) / side) + 3
    if nx * ny > 4 * ns + 4096:
        return np.arange(ns)
    mark = np.zeros(nx * ny, dtype=np.bool_)
    for i in range(n):
        if flags[i] & 8:
            cx = np.int64((xs[i, 0] - ox) * inv)
            cy = np.int64((xs[i, 1] - oy) * inv)
            for a in range(cy - 1, cy + 2):
                for b in range(cx - 1, cx + 2):
                    mark[a * nx + b] = True
    keep = np.empty(ns, dtype=np.int64)
    m = 0
    for j in range(ns):
        fx = (xs[j, 0] - ox) * inv
        fy = (xs[j, 1] - oy) * inv
        if fx >= 0.0 and fy >= 0.0 and fx < nx and fy < ny:   # False for NaN
            if mark[np.int64(fy) * nx + np.int64(fx)]:
                keep[m] = j
                m += 1
    return keep[:m]


@njit(cache=True)
def _classify_moments(n, h, MM, GS):
    """Step 1's classification and the eq. 7 normals from precomputed eq. 6 M_i (MM
    (n,2,2)) and eq. 7 sums (GS (n,2)), e.g. those of sph_fast.scheme.rhs(...,
    moments=True): lambda and det from M (the arithmetic of :func:`_lambda`), the normal
    where lambda <= 0.75 (that of :func:`_step2`). Serial: ~0.4 ms at 80k particles on one
    core, less than what a parallel region costs on a loaded machine (measured: 2 threads
    took 7 ms of CPU time).

    Returns lam, normal, flags (as :func:`_detect`, with bit 3 set on the candidates
    whose scan region :func:`_scan_candidates` still has to test) and their number.
    """
    lam, normal, flags = _outputs(n)
    ncand = 0
    for i in range(n):
        m00 = MM[i, 0, 0]
        m01 = 0.5 * (MM[i, 0, 1] + MM[i, 1, 0])
        m11 = MM[i, 1, 1]
        half = 0.5 * (m00 - m11)
        li = max(0.5 * (m00 + m11) - np.sqrt(half * half + m01 * m01), 0.0)
        det = m00 * m11 - m01 * m01
        fl = 0 if det > DET_M_MIN else 4
        if li > LAM_INTERIOR:         # interior (the common case)
            lam[i] = li
            flags[i] = fl
            continue
        if not (np.isfinite(m00) and np.isfinite(m01) and np.isfinite(m11)):
            continue                  # a non-finite particle: isolated (flags 5), as _detect
        lam[i] = li
        g0 = GS[i, 0]
        g1 = GS[i, 1]
        if fl & 4:
            v0 = -g0
            v1 = -g1
        else:
            v0 = -(m11 * g0 - m01 * g1) / det
            v1 = -(m00 * g1 - m01 * g0) / det
        vn = np.sqrt(v0 * v0 + v1 * v1)
        if not vn * h > V_MIN:
            flags[i] = fl | (1 if li <= LAM_SURFACE else 2)
            continue
        normal[i, 0] = v0 / vn
        normal[i, 1] = v1 / vn
        if li <= LAM_SURFACE:
            flags[i] = fl | 1
        else:
            flags[i] = fl | 8         # candidate with a direction: the scan decides
            ncand += 1
    return lam, normal, flags, ncand


@njit(cache=True)
def _scan_candidates(xs, h, normal, flags):
    """The scan region (A), (B) of section 3 for the candidates (flags bit 3) of
    :func:`_classify_moments`, on cells (:func:`build_strips`, 3h wide) of the sources
    that can lie within 3h of a candidate only (:func:`_near_candidates`). Serial:
    candidates are a few per cent of the particles. Sets flags to those of _step2."""
    near = xs[_near_candidates(xs, flags, h)]
    order, cs, origin, ncx, ncy, icw, ich = build_strips(near, h, 1, 1)
    X0, X1, _ = _in_cell_order(near, np.zeros(near.shape[0]), order)
    T = cells.r2_cut(h)
    R = SUPPORT * h * (1.0 + 1e-9)
    ox = origin[0]
    oy = origin[1]
    for i in range(flags.shape[0]):
        if (flags[i] & 8) == 0:
            continue
        px = xs[i, 0]
        py = xs[i, 1]
        n0 = normal[i, 0]
        n1 = normal[i, 1]
        r0, r1 = row_span(py, oy, ncy, ich, R)
        hit = False
        for r in range(r0, r1 + 1):   # the scan region: stop at the first neighbour inside
            lo, hi = row_window(px, py, r, cs, ox, oy, ncx, icw, ich, R)
            if _in_umbrella(px, py, n0, n1, X0, X1, lo, hi, T, h):
                hit = True
                break
        flags[i] = (flags[i] & 4) | (2 if hit else 3)


@njit(cache=True)
def _zeros3(n):
    """np.zeros((n, 2, 2)) outside the parallel region (see :func:`_outputs`)."""
    return np.zeros((n, 2, 2))


@njit(cache=True, parallel=True)
def _matrix_M(xs, Vs, n, h, nx, ny):
    """Eq. 6 M_i (n,2,2) of the first n sources through the cells, windows and loop of
    :func:`_detect` (the same step 1, returned instead of classified)."""
    order, cs, origin, ncx, ncy, icw, ich = build_strips(xs, h, nx, ny)
    X0, X1, VV = _in_cell_order(xs, Vs, order)
    npos = order.shape[0]
    T = cells.r2_cut(h)
    cu = 1.0 / (h * h) / 32.0
    cw = 2.0 * norm(h) / (h * h)
    R = SUPPORT * h * (1.0 + 1e-9)
    M = _zeros3(n)
    for k in prange(npos):
        i = order[k]
        if i < 0 or i >= n:
            continue
        r0, r1 = row_span(X1[k], origin[1], ncy, ich, R)
        s00, s01, s11 = _msum_rows(X0[k], X1[k], r0, r1, X0, X1, VV, cs, origin[0], origin[1],
                                   ncx, icw, ich, R, T, cu)
        M[i, 0, 0] = cw * s00
        M[i, 0, 1] = cw * s01
        M[i, 1, 0] = cw * s01
        M[i, 1, 1] = cw * s11
    return M


def _sources(x, V, boundary):
    x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1, 2)
    V = np.ascontiguousarray(V, dtype=np.float64).reshape(-1)
    if boundary is not None and len(boundary[0]):
        xs = np.vstack([x, np.asarray(boundary[0], float).reshape(-1, 2)])
        Vs = np.concatenate([V, np.asarray(boundary[1], float).reshape(-1)])
        return x, V, xs, Vs
    return x, V, x, V


def matrix_M(x, V, h: float, boundary=None, nx: int = NX, ny: int = NY):
    """Eq. 6 (un-inverted) M_i at fluid particles x, as step 1 of :func:`detect` computes it
    (same cells, windows and polynomial exp; nx, ny: the cell shape, for tests).

    Twin of sph_ref.operators.matrix_M (boundary: None or (xb, Vb)).
    """
    x, V, xs, Vs = _sources(x, V, boundary)
    if len(x) == 0:
        return np.zeros((0, 2, 2))
    return _matrix_M(xs, Vs, len(x), float(h), int(nx), int(ny))


@njit(cache=True)
def _unpack(flags, scan_normal):
    """(normal, is_surface, candidate, scan_normal, fallback) of Detection from the flags."""
    n = flags.shape[0]
    normal = np.zeros((n, 2))
    surf = np.empty(n, dtype=np.bool_)
    cand = np.empty(n, dtype=np.bool_)
    fall = np.empty(n, dtype=np.bool_)
    for i in range(n):
        f = flags[i]
        surf[i] = (f & 1) != 0
        cand[i] = (f & 2) != 0
        fall[i] = (f & 4) != 0
        if f & 1:
            normal[i, 0] = scan_normal[i, 0]
            normal[i, 1] = scan_normal[i, 1]
    return normal, surf, cand, scan_normal, fall


def detect(x, V, h: float, boundary=None, moments=None) -> Detection:
    """Free-surface particles and normals (section 3, eq. 6-7, scan region); twin of
    :func:`sph_ref.free_surface.detect`, same signature and result.

    ``moments``: None (steps 1 and 2 here), or (M (N,2,2), gsum (N,2)), eq. 6's
    un-inverted M_i and eq. 7's sum_j grad_i W_ij V_j over the same sources [fluid;
    boundary], as sph_fast.scheme.rhs(..., moments=True) returns them in
    info["moments"]: then only step 2 runs (the paper's "very low cost if the
    renormalization matrix is already computed"); same result to round-off."""
    if moments is not None:
        n = len(np.asarray(V).reshape(-1))
        M = np.ascontiguousarray(moments[0], dtype=np.float64).reshape(n, 2, 2)
        G = np.ascontiguousarray(moments[1], dtype=np.float64).reshape(n, 2)
        lam, scan_normal, flags, ncand = _classify_moments(n, float(h), M, G)
        if ncand:  # the sources only when a scan region is tested
            _scan_candidates(_sources(x, V, boundary)[2], float(h), scan_normal, flags)
        return Detection(lam, *_unpack(flags, scan_normal))
    x, V, xs, Vs = _sources(x, V, boundary)
    if len(x) == 0:
        e2, e1 = np.zeros((0, 2)), np.zeros(0, dtype=bool)
        return Detection(np.zeros(0), e2, e1, e1.copy(), e2.copy(), e1.copy())
    lam, scan_normal, flags = _detect(xs, Vs, len(x), float(h), NX, NY)
    return Detection(lam, *_unpack(flags, scan_normal))
