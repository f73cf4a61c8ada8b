"""Numba twin of :mod:`sph_ref.free_surface`: eq. 6-7 and the scan region.

Same algorithm, same conventions and constants (imported from the reference, see
its module docstring): lambda = min eigenvalue of the un-inverted M_i (eq. 6),
thresholds 0.2 / 0.75, the eq. 7 normal and the scan conditions (A), (B) of
DESIGN.md section 3, boundary particles counted as neighbours.

One parallel gather over the fluid particles (``prange``: particle i writes only
its own rows) on the cell list of :mod:`sph_fast.cells` built over the sources
[fluid; boundary]: each particle sums M_i and sum_j grad_i W_ij V_j in one visit
of its neighbours (one exp per pair), takes lambda, B and the normal in closed
form, and only a candidate (0.2 < lambda <= 0.75, a few per cent of the
particles) visits its neighbours a second time to look for one in the scan
region, stopping at the first. Sums run in cell order, not sph_ref's index
order, so lambda and the normals agree with sph_ref to round-off; the margins of
the reference (SCAN_MARGIN, V_MIN) keep the flags identical.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from sph_ref.free_surface import (LAM_INTERIOR, LAM_SURFACE, SCAN_MARGIN, SQRT2, V_MIN,
                                  Detection)
from sph_ref.operators import DET_M_MIN

from . import cells
from .kernel import norm, wf


@njit(cache=True, parallel=True)
def _detect(x, xs, Vs, h):
    """Steps 1-2 of section 3 (eq. 6, eq. 7, scan region) for fluid x over sources xs.

    Returns lam (n,), normal (n,2) [eq. 7 where lam <= 0.75], flags (n,) int8:
    bit 0 surface, bit 1 candidate, bit 2 B = I fallback.
    """
    n = x.shape[0]
    order, cell_start, origin, ncx, ncy, inv_cell = cells.build(xs, h)
    R, R2lo, R2hi = cells.support_bounds(h)
    inv_h2 = 1.0 / (h * h)
    nrm = norm(h)
    lim = h * (1.0 - SCAN_MARGIN)
    rsplit = SQRT2 * h
    lam = np.zeros(n)
    normal = np.zeros((n, 2))
    flags = np.zeros(n, dtype=np.int8)
    for i in prange(n):
        px = x[i, 0]
        py = x[i, 1]
        cy0, cy1, cx0, cx1 = cells.row_ranges(px, py, cell_start, origin, ncx, ncy, inv_cell)
        m00 = 0.0
        m01 = 0.0
        m10 = 0.0
        m11 = 0.0
        g0 = 0.0
        g1 = 0.0
        for cy in range(cy0, cy1 + 1):
            row = cy * ncx
            for k in range(cell_start[row + cx0], cell_start[row + cx1 + 1]):
                j = order[k]
                if j == i:
                    continue
                rx = px - xs[j, 0]
                ry = py - xs[j, 1]
                r2 = rx * rx + ry * ry
                if not cells.in_support(r2, R, R2lo, R2hi):
                    continue
                _, f, _ = wf(r2, inv_h2, nrm)
                gx = f * rx * Vs[j]          # grad_i W_ij V_j
                gy = f * ry * Vs[j]
                m00 += gx * (-rx)            # eq. 6: gradW (x) (r_j - r_i) V_j
                m01 += gx * (-ry)
                m10 += gy * (-rx)
                m11 += gy * (-ry)
                g0 += gx
                g1 += gy
        # step 1: min eigenvalue of the symmetric M_i
        b = 0.5 * (m01 + m10)
        half = 0.5 * (m00 - m11)
        li = 0.5 * (m00 + m11) - np.sqrt(half * half + b * b)
        if li < 0.0:
            li = 0.0
        lam[i] = li
        det = m00 * m11 - m01 * m10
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
            v0 = -(m11 / det * g0 + (-m01 / det) * g1)
            v1 = -((-m10 / det) * g0 + m00 / det * g1)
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
        # step 2: look for a neighbour in the scan region (A) or (B)
        tx = px + h * n0
        ty = py + h * n1
        found = False
        for cy in range(cy0, cy1 + 1):
            if found:
                break
            row = cy * ncx
            for k in range(cell_start[row + cx0], cell_start[row + cx1 + 1]):
                j = order[k]
                if j == i:
                    continue
                rx = px - xs[j, 0]
                ry = py - xs[j, 1]
                r2 = rx * rx + ry * ry
                if not cells.in_support(r2, R, R2lo, R2hi):
                    continue
                d0 = xs[j, 0] - tx
                d1 = xs[j, 1] - ty
                if np.sqrt(r2) >= rsplit:
                    hit = np.sqrt(d0 * d0 + d1 * d1) < lim                      # (A)
                else:
                    dn = d0 * n0 + d1 * n1
                    dt = -d0 * n1 + d1 * n0
                    hit = abs(dn) + abs(dt) < lim                               # (B)
                if hit:
                    found = True
                    break
        if not found:
            fl |= 1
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
    lam, scan_normal, flags = _detect(x, xs, Vs, float(h))
    is_surface = (flags & 1).astype(bool)
    normal = np.where(is_surface[:, None], scan_normal, 0.0)
    return Detection(lam, normal, is_surface, (flags & 2).astype(bool), scan_normal,
                     (flags & 4).astype(bool))
