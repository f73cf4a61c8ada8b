"""Numba twin of :mod:`sph_ref.free_surface`: eq. 6-7 and the scan region.

Same algorithm, conventions and constants as the reference (imported from it). One
parallel gather over the fluid particles; particle i writes only its own outputs, so the
result does not depend on the number of threads:

1. **Cells**: :func:`sph_fast.cells.build_strips`, thin cells (3h/NX wide, 3h/NY tall)
   with padded rows, so that in each row that can reach particle i the sources within 3h
   lie in one column window (:func:`sph_fast.cells.row_window`).
2. **Step 1 (eq. 6)** (:func:`_msum`): M_i from three branch-free vector sums per row
   (M is symmetric for the radial kernel), with the polynomial exponential
   :func:`sph_fast.kernel.exp_m32`.
3. **Step 2** (:func:`_step2`) only where lambda <= 0.75: the eq. 7 normal (:func:`_eq7`)
   and, for a candidate, the scan region (A), (B), stopping at the first neighbour inside.

**From the rhs's moments** (``detect(..., moments=(M, gsum))``, the paper's "very low
cost if the renormalization matrix is already computed"): sph_fast.scheme.rhs(...,
moments=True) returns M_i and the eq. 7 sum, so only step 2 runs (:func:`_classify_moments`,
:func:`_scan_candidates`); same flags, lambda and normals to round-off.

Sums run in cell order and exp_m32 differs from exp by ~1e-12 relative, so lambda and
the normals agree with sph_ref to ~1e-12 (tests: 1e-10); the reference's margins
(SCAN_MARGIN, V_MIN) keep the flags identical.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from sph_ref.free_surface import (LAM_INTERIOR, LAM_SURFACE, SCAN_MARGIN, SQRT2, V_MIN,
                                  Detection)
from sph_ref.kernel import SUPPORT
from sph_ref.operators import DET_M_MIN
from sph_ref.state import sources

from . import cells
from .kernel import FASTMATH, exp_m32, norm

#: cells 3h/NX wide and 3h/NY tall (sph_fast.cells.build_strips): thin cells make the
#: column window of a row nearly exact, while every extra row costs a loop
NX = 16
NY = 1
#: position of the dummy sources of cells.build_strips (r^2 ~ 1e300: finite, far outside
#: the support)
FAR = 1e150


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
    the paper's section 3 (strict inequalities with the margin SCAN_MARGIN, as sph_ref)?"""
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
    """Step 1 sums (eq. 6's M_i) of one target over its rows r0..r1. Up to three rows
    (NY = 1) the windows are all computed before the first sum, so that their integer
    work overlaps instead of stalling each row's vector loop."""
    s00 = 0.0
    s01 = 0.0
    s11 = 0.0
    if r1 - r0 <= 2:
        la, ha = cells.row_window(px, py, r0, cs, ox, oy, ncx, icw, ich, R)
        lb, hb = cells.row_window(px, py, min(r0 + 1, r1), cs, ox, oy, ncx, icw, ich, R)
        lc, hc = cells.row_window(px, py, r1, cs, ox, oy, ncx, icw, ich, R)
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
        lo, hi = cells.row_window(px, py, r, cs, ox, oy, ncx, icw, ich, R)
        a, b, c = _msum(px, py, X0, X1, VV, lo, hi, T, cu)
        s00 += a
        s01 += b
        s11 += c
    return s00, s01, s11


@njit(cache=True, inline="always")
def _min_eig(m00, m01, m11):
    """Eq. 6: the minimum eigenvalue lambda (clipped at 0) and the det of the symmetric M."""
    half = 0.5 * (m00 - m11)
    li = 0.5 * (m00 + m11) - np.sqrt(half * half + m01 * m01)
    return max(li, 0.0), m00 * m11 - m01 * m01


@njit(cache=True, inline="always")
def _lambda(s00, s01, s11, cw):
    """Eq. 6 from the sums: M = sum gradW (x) (r_j - r_i) V_j = cw S_rr; (lambda, det M)."""
    return _min_eig(cw * s00, cw * s01, cw * s11)


@njit(cache=True, inline="always")
def _eq7(m00, m01, m11, det, fallback, g0, g1, h):
    """Eq. 7: v = -B g with g = sum_j grad_i W_ij V_j and B = M^-1 (B = I on a fallback),
    n = v / |v|. Returns (n0, n1, ok); ok False (n = 0) where |v| h <= V_MIN."""
    if fallback:
        v0 = -g0
        v1 = -g1
    else:
        v0 = -(m11 * g0 - m01 * g1) / det
        v1 = -(m00 * g1 - m01 * g0) / det
    vn = np.sqrt(v0 * v0 + v1 * v1)
    if not vn * h > V_MIN:
        return 0.0, 0.0, False
    return v0 / vn, v1 / vn, True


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
    r0, r1 = cells.row_span(py, oy, ncy, ich, R)
    g0 = 0.0
    g1 = 0.0
    for r in range(r0, r1 + 1):
        lo, hi = cells.row_window(px, py, r, cs, ox, oy, ncx, icw, ich, R)
        a, b = _gsum(px, py, X0, X1, VV, lo, hi, T, inv_h2)
        g0 += a
        g1 += b
    # sum gradW V_j = -cw S_r
    n0, n1, ok = _eq7(cw * s00, cw * s01, cw * s11, det, (fl & 4) != 0, -cw * g0, -cw * g1, h)
    if not ok:                        # no direction: not flagged (sph_ref docstring)
        return 0.0, 0.0, fl | (1 if li <= LAM_SURFACE else 2)
    if li <= LAM_SURFACE:
        return n0, n1, fl | 1
    for r in range(r0, r1 + 1):       # the scan region: stop at the first neighbour inside
        lo, hi = cells.row_window(px, py, r, cs, ox, oy, ncx, icw, ich, R)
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
    order, cs, origin, ncx, ncy, icw, ich = cells.build_strips(xs, h, nx, ny)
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
        r0, r1 = cells.row_span(py, oy, ncy, ich, R)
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
    sph_fast.cells.near of the candidates."""
    nc = 0
    for i in range(flags.shape[0]):
        if flags[i] & 8:
            nc += 1
    pts = np.empty((nc, 2))
    k = 0
    for i in range(flags.shape[0]):
        if flags[i] & 8:
            pts[k, 0] = xs[i, 0]
            pts[k, 1] = xs[i, 1]
            k += 1
    return cells.near(xs, pts, h)


@njit(cache=True)
def _classify_moments(n, h, MM, GS):
    """Step 1's classification and the eq. 7 normals from precomputed eq. 6 M_i (MM
    (n,2,2)) and eq. 7 sums (GS (n,2)), e.g. those of sph_fast.scheme.rhs(...,
    moments=True): lambda and det from M (the arithmetic of :func:`_lambda`), the normal
    where lambda <= 0.75 (that of :func:`_step2`). Serial: one cheap pass over M costs
    less than starting a parallel region.

    Returns lam, normal, flags (as :func:`_detect`, with bit 3 set on the candidates
    whose scan region :func:`_scan_candidates` still has to test) and their number.
    """
    lam, normal, flags = _outputs(n)
    ncand = 0
    for i in range(n):
        m00 = MM[i, 0, 0]
        m01 = 0.5 * (MM[i, 0, 1] + MM[i, 1, 0])
        m11 = MM[i, 1, 1]
        li, det = _min_eig(m00, m01, m11)
        fl = 0 if det > DET_M_MIN else 4
        if li > LAM_INTERIOR:         # interior (the common case)
            lam[i] = li
            flags[i] = fl
            continue
        if not (np.isfinite(m00) and np.isfinite(m01) and np.isfinite(m11)):
            continue                  # a non-finite particle: isolated (flags 5), as _detect
        lam[i] = li
        n0, n1, ok = _eq7(m00, m01, m11, det, (fl & 4) != 0, GS[i, 0], GS[i, 1], h)
        if not ok:
            flags[i] = fl | (1 if li <= LAM_SURFACE else 2)
            continue
        normal[i, 0] = n0
        normal[i, 1] = n1
        if li <= LAM_SURFACE:
            flags[i] = fl | 1
        else:
            flags[i] = fl | 8         # candidate with a direction: the scan decides
            ncand += 1
    return lam, normal, flags, ncand


@njit(cache=True)
def _scan_candidates(xs, h, normal, flags):
    """The scan region (A), (B) of section 3 for the candidates (flags bit 3) of
    :func:`_classify_moments`, on cells (:func:`sph_fast.cells.build_strips`, 3h wide) of the sources
    that can lie within 3h of a candidate only (:func:`_near_candidates`). Serial:
    candidates are a few per cent of the particles. Sets flags to those of _step2."""
    near = xs[_near_candidates(xs, flags, h)]
    order, cs, origin, ncx, ncy, icw, ich = cells.build_strips(near, h, 1, 1)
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
        r0, r1 = cells.row_span(py, oy, ncy, ich, R)
        hit = False
        for r in range(r0, r1 + 1):   # the scan region: stop at the first neighbour inside
            lo, hi = cells.row_window(px, py, r, cs, ox, oy, ncx, icw, ich, R)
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
    order, cs, origin, ncx, ncy, icw, ich = cells.build_strips(xs, h, nx, ny)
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
        r0, r1 = cells.row_span(X1[k], origin[1], ncy, ich, R)
        s00, s01, s11 = _msum_rows(X0[k], X1[k], r0, r1, X0, X1, VV, cs, origin[0], origin[1],
                                   ncx, icw, ich, R, T, cu)
        M[i, 0, 0] = cw * s00
        M[i, 0, 1] = cw * s01
        M[i, 1, 0] = cw * s01
        M[i, 1, 1] = cw * s11
    return M


@njit(cache=True)
def _splash_lambda(x, rho, m, h, rho0, nx, ny):
    """:func:`splash_lambda` in one compiled pass: the tense particles first, then the
    other fluid that can lie within 3h of one (sph_fast.cells.near), eq. 6 through
    :func:`_matrix_M`, lambda with sph_ref.free_surface.min_eigenvalue's arithmetic."""
    n = x.shape[0]
    lam = np.ones(n)
    nt = 0
    for i in range(n):
        nt += rho[i] < rho0
    if nt == 0:
        return lam
    it = np.empty(nt, dtype=np.int64)
    k = 0
    for i in range(n):
        if rho[i] < rho0:
            it[k] = i
            k += 1
    xt = np.empty((nt, 2))
    for k in range(nt):
        xt[k, 0] = x[it[k], 0]
        xt[k, 1] = x[it[k], 1]
    sel = cells.near(x, xt, h)
    ns = nt
    for q in range(sel.shape[0]):
        ns += not (rho[sel[q]] < rho0)
    xs = np.empty((ns, 2))
    Vs = np.empty(ns)
    for k in range(nt):
        xs[k, 0] = xt[k, 0]
        xs[k, 1] = xt[k, 1]
        Vs[k] = m[it[k]] / rho[it[k]]
    k = nt
    for q in range(sel.shape[0]):
        j = sel[q]
        if not (rho[j] < rho0):
            xs[k, 0] = x[j, 0]
            xs[k, 1] = x[j, 1]
            Vs[k] = m[j] / rho[j]
            k += 1
    M = _matrix_M(xs, Vs, nt, h, nx, ny)
    for k in range(nt):
        a = M[k, 0, 0]
        d = M[k, 1, 1]
        b = 0.5 * (M[k, 0, 1] + M[k, 1, 0])
        half = 0.5 * (a - d)
        v = 0.5 * (a + d) - np.sqrt(half * half + b * b)
        lam[it[k]] = 0.0 if v < 0.0 else v
    return lam


def splash_lambda(x, rho, m, h: float, rho0: float):
    """Twin of sph_ref.free_surface.splash_lambda (eq. 6's lambda over the fluid at the
    particles in tension, 1 elsewhere)."""
    x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1, 2)
    return _splash_lambda(x, np.ascontiguousarray(rho, dtype=np.float64),
                          np.ascontiguousarray(m, dtype=np.float64), float(h), float(rho0),
                          NX, NY)


def _sources(x, V, boundary):
    """(x, V, xs, Vs): the fluid arrays, contiguous, and the sources [fluid; boundary]."""
    x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1, 2)
    V = np.ascontiguousarray(V, dtype=np.float64).reshape(-1)
    return (x, V) + sources((x, V), boundary)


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
