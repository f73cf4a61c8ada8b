"""Cell-linked lists by counting sort: the neighbour search of every sph_fast loop.

The plane is cut into square cells of side >= 3h (the support of eq. 1; finer cells of
3h/nsub for the hot loops), sources are bucketed by a stable counting sort and cells are
numbered row-major, so the cells of one row of a neighbour block are one contiguous index
range. All functions are ``@njit(cache=True)`` and take arrays and scalars only.

* :func:`build` / :func:`build_sub`: (order, cell_start, origin, ncx, ncy, inv_cell);
  :func:`row_ranges` / :func:`row_ranges_sub`: the block of cells around a point.
* :func:`support_bounds` + :func:`in_support`, or :func:`r2_cut`: the exact cut of
  :func:`sph_ref.neighbors.pairs`, sqrt(r2) <= 3h, so pair sets are bitwise sph_ref's.
* :func:`sort_cells_by_x` + :func:`x_window`: rows sorted by x, and the x-window of a row
  that can hold sources within 3h (fewer wasted candidates in the vector loops).
* :func:`build_strips` + :func:`row_span` / :func:`row_window`: thin cells with padded
  rows for the vector loops of sph_fast.free_surface.
* :func:`pair_list`: an explicit pair list, same content as sph_ref.neighbors.pairs.
* :func:`near`: the sources that can lie within 3h of a set of points (a gather over a
  few points needs only these in cells).

Sources are visited by cell, then by index, not in sph_ref's order: sums agree to
round-off, not bitwise; they do not depend on the number of threads. Non-finite sources
belong to no cell (nobody's neighbour); a particle thrown far away enlarges the cells
(the grid never exceeds 4 Ns + 4096 cells), which stays correct, only slower.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from sph_ref.kernel import SUPPORT

#: relative margin added to the cell side 3h (see module docstring)
CELL_MARGIN = 1e-9


@njit(cache=True)
def near(x, pts, h):
    """Indices (increasing) of the points of x that can lie within 3h (eq. 1's support) of
    a point of pts: those in the 3 x 3 block of cells of side >= 3h around a cell holding
    a point of pts, on a grid over pts' bounding box with one cell of margin. Non-finite
    points of x or pts are left out; all finite points of x when that grid would exceed
    4 N + 4096 cells (pts thrown far apart)."""
    n = x.shape[0]
    xmin, xmax, ymin, ymax = finite_bbox(pts)
    side = SUPPORT * h * (1.0 + CELL_MARGIN)
    inv = 1.0 / side
    ox = xmin - side
    oy = ymin - side
    nx = np.int64((xmax - xmin) * inv) + 3
    ny = np.int64((ymax - ymin) * inv) + 3
    every = nx * ny > 4 * n + 4096
    mark = np.zeros(1 if every else nx * ny, dtype=np.bool_)
    if not every:
        for b in range(pts.shape[0]):
            if not (np.isfinite(pts[b, 0]) and np.isfinite(pts[b, 1])):
                continue
            cx = np.int64((pts[b, 0] - ox) * inv)
            cy = np.int64((pts[b, 1] - oy) * inv)
            for a in range(cy - 1, cy + 2):
                for c in range(cx - 1, cx + 2):
                    mark[a * nx + c] = True
    keep = np.empty(n, dtype=np.int64)
    m = 0
    for j in range(n):
        if not (np.isfinite(x[j, 0]) and np.isfinite(x[j, 1])):
            continue
        fx = (x[j, 0] - ox) * inv
        fy = (x[j, 1] - oy) * inv
        if every or (fx >= 0.0 and fy >= 0.0 and fx < nx and fy < ny
                     and mark[np.int64(fy) * nx + np.int64(fx)]):
            keep[m] = j
            m += 1
    return keep[:m]


@njit(cache=True)
def build(x_src, h):
    """Counting-sort cell list of the sources x_src (Ns,2), cell side >= 3h (the support of eq. 1).

    Returns (order, cell_start, origin, ncx, ncy, inv_cell); see the module docstring.
    """
    return build_sub(x_src, h, 1)


@njit(cache=True)
def finite_bbox(x):
    """(xmin, xmax, ymin, ymax) of the finite points of x (N,2); all 0 when there are none
    (non-finite sources belong to no cell: nobody's neighbour)."""
    xmin = np.inf
    ymin = np.inf
    xmax = -np.inf
    ymax = -np.inf
    for i in range(x.shape[0]):
        a = x[i, 0]
        b = x[i, 1]
        if np.isfinite(a) and np.isfinite(b):
            xmin = min(xmin, a)
            xmax = max(xmax, a)
            ymin = min(ymin, b)
            ymax = max(ymax, b)
    if xmin > xmax:
        return 0.0, 0.0, 0.0, 0.0
    return xmin, xmax, ymin, ymax


@njit(cache=True)
def build_sub(x_src, h, nsub):
    """:func:`build` with cells of side 3h/nsub (use :func:`row_ranges_sub` with the same nsub).

    nsub = 1 is the 3h cell list; a finer grid (nsub = 2, 3) visits fewer
    candidates per pair (block (2 nsub + 1)^2 cells of side 3h/nsub), which the
    hot loops of sph_fast.scheme use.
    """
    n = x_src.shape[0]
    xmin, xmax, ymin, ymax = finite_bbox(x_src)
    origin = np.zeros(2)
    origin[0] = xmin
    origin[1] = ymin
    cell = SUPPORT * h / nsub * (1.0 + CELL_MARGIN)
    wx = xmax - xmin
    wy = ymax - ymin
    max_cells = 4.0 * n + 4096.0
    if (wx / cell + 1.0) * (wy / cell + 1.0) > max_cells:
        # grow the cell until the grid fits: (wx/c + 1)(wy/c + 1) <= max_cells
        lo = cell
        hi = max(wx, wy) + cell
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if (wx / mid + 1.0) * (wy / mid + 1.0) > max_cells:
                lo = mid
            else:
                hi = mid
        cell = hi
    inv_cell = 1.0 / cell
    ncx = np.int64(wx * inv_cell) + 1
    ncy = np.int64(wy * inv_cell) + 1
    nc = ncx * ncy

    cid = np.empty(n, dtype=np.int64)
    counts = np.zeros(nc + 2, dtype=np.int64)
    for i in range(n):
        a = x_src[i, 0]
        b = x_src[i, 1]
        c = nc  # the extra bucket, never visited: non-finite positions
        if np.isfinite(a) and np.isfinite(b):
            fx = (a - xmin) * inv_cell
            fy = (b - ymin) * inv_cell
            cx = min(np.int64(fx), ncx - 1)
            cy = min(np.int64(fy), ncy - 1)
            c = cy * ncx + cx
        cid[i] = c
        counts[c + 1] += 1
    cell_start = np.empty(nc + 2, dtype=np.int64)
    cell_start[0] = 0
    for c in range(nc + 1):
        cell_start[c + 1] = cell_start[c] + counts[c + 1]
    fill = cell_start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):  # stable: within a cell, increasing source index
        c = cid[i]
        order[fill[c]] = i
        fill[c] += 1
    return order, cell_start, origin, ncx, ncy, inv_cell


@njit(cache=True, inline="always")
def row_ranges(px, py, cell_start, origin, ncx, ncy, inv_cell):
    """Cells (rows cy0..cy1, columns cx0..cx1) that can hold sources within 3h of (px, py).

    Sources of row cy are ``order[cell_start[cy*ncx+cx0] : cell_start[cy*ncx+cx1+1]]``.
    Empty (cy0 > cy1) for a point more than one cell outside the grid or non-finite.
    """
    return row_ranges_sub(px, py, cell_start, origin, ncx, ncy, inv_cell, 1)


@njit(cache=True, inline="always")
def row_ranges_sub(px, py, cell_start, origin, ncx, ncy, inv_cell, nsub):
    """:func:`row_ranges` for a grid from :func:`build_sub` (reach nsub cells each way)."""
    fx = (px - origin[0]) * inv_cell
    fy = (py - origin[1]) * inv_cell
    if not (fx > -nsub and fx < ncx + nsub and fy > -nsub and fy < ncy + nsub):
        return np.int64(0), np.int64(-1), np.int64(0), np.int64(-1)
    cx = np.int64(np.floor(fx))
    cy = np.int64(np.floor(fy))
    cx0 = max(cx - nsub, 0)
    cx1 = min(cx + nsub, ncx - 1)
    cy0 = max(cy - nsub, 0)
    cy1 = min(cy + nsub, ncy - 1)
    if cx0 > cx1:
        return np.int64(0), np.int64(-1), np.int64(0), np.int64(-1)
    return cy0, cy1, cx0, cx1


@njit(cache=True, inline="always")
def support_bounds(h):
    """(R, R2lo, R2hi) for :func:`in_support`: R = 3h, the support of eq. 1."""
    R = SUPPORT * h
    return R, (R * (1.0 - 1e-12)) ** 2, (R * (1.0 + 1e-12)) ** 2


@njit(cache=True, inline="always")
def in_support(r2, R, R2lo, R2hi):
    """sqrt(r2) <= R exactly as sph_ref.neighbors.pairs cuts (eq. 1 support), sqrt only near R."""
    if r2 <= R2lo:
        return True
    if r2 > R2hi:
        return False
    return np.sqrt(r2) <= R


@njit(cache=True)
def r2_cut(h):
    """Largest T with sqrt(T) <= 3h: ``r2 <= T`` is exactly the cut of eq. 1's support."""
    R = SUPPORT * h
    v = R * R
    while np.sqrt(np.nextafter(v, np.inf)) <= R:
        v = np.nextafter(v, np.inf)
    while np.sqrt(v) > R:
        v = np.nextafter(v, -np.inf)
    return v


@njit(cache=True)
def pair_count(x_tgt, x_src, h, same, order, cell_start, origin, ncx, ncy, inv_cell):
    """Number of sources within 3h of each target (self excluded when ``same``)."""
    R, R2lo, R2hi = support_bounds(h)
    nt = x_tgt.shape[0]
    cnt = np.zeros(nt, dtype=np.int64)
    for i in range(nt):
        px = x_tgt[i, 0]
        py = x_tgt[i, 1]
        cy0, cy1, cx0, cx1 = row_ranges(px, py, cell_start, origin, ncx, ncy, inv_cell)
        c = 0
        for cy in range(cy0, cy1 + 1):
            row = cy * ncx
            for k in range(cell_start[row + cx0], cell_start[row + cx1 + 1]):
                j = order[k]
                if same and j == i:
                    continue
                dx = px - x_src[j, 0]
                dy = py - x_src[j, 1]
                if in_support(dx * dx + dy * dy, R, R2lo, R2hi):
                    c += 1
        cnt[i] = c
    return cnt


@njit(cache=True)
def _pair_fill(x_tgt, x_src, h, same, order, cell_start, origin, ncx, ncy, inv_cell, start):
    R, R2lo, R2hi = support_bounds(h)
    nt = x_tgt.shape[0]
    pi = np.empty(start[nt], dtype=np.int64)
    pj = np.empty(start[nt], dtype=np.int64)
    for i in range(nt):
        px = x_tgt[i, 0]
        py = x_tgt[i, 1]
        cy0, cy1, cx0, cx1 = row_ranges(px, py, cell_start, origin, ncx, ncy, inv_cell)
        p = start[i]
        for cy in range(cy0, cy1 + 1):
            row = cy * ncx
            for k in range(cell_start[row + cx0], cell_start[row + cx1 + 1]):
                j = order[k]
                if same and j == i:
                    continue
                dx = px - x_src[j, 0]
                dy = py - x_src[j, 1]
                if in_support(dx * dx + dy * dy, R, R2lo, R2hi):
                    pi[p] = i
                    pj[p] = j
                    p += 1
        pj[start[i]:p].sort()  # sph_ref order: by i, then j
    return pi, pj


def pair_list(x_tgt, x_src, h, same=False):
    """Directed pairs (i, j), |x_tgt[i] - x_src[j]| <= 3h, sorted by i then j.

    The content of ``sph_ref.neighbors.pairs(x_tgt, h, y=x_src)`` (``same=False``)
    or ``pairs(x, h)`` (``same=True``, x_tgt is x_src, self pairs left out).
    Python wrapper (allocates); njit code uses :func:`build` and the loop pattern.
    """
    x_tgt = np.ascontiguousarray(x_tgt, dtype=np.float64).reshape(-1, 2)
    x_src = x_tgt if same else np.ascontiguousarray(x_src, dtype=np.float64).reshape(-1, 2)
    h = float(h)
    same = bool(same)
    cl = build(x_src, h)
    cnt = pair_count(x_tgt, x_src, h, same, *cl)
    start = np.zeros(len(cnt) + 1, dtype=np.int64)
    np.cumsum(cnt, out=start[1:])
    return _pair_fill(x_tgt, x_src, h, same, *cl, start)


@njit(cache=True, parallel=True)
def sort_cells_by_x(order, cell_start, x_src):
    """Sort each cell's slice of ``order`` by x (stable: ties keep increasing index).

    Cells of a row are in x order, so after this a whole row range
    ``order[cell_start[row+cx0]:cell_start[row+cx1+1]]`` is sorted by x and the
    sources of a row within |dx| <= w of a point form one contiguous sub-range
    (:func:`x_window`). Insertion sort (cells hold a handful of particles) on a copy of
    the keys in cell order, so that the sort reads contiguous memory; the cells are
    independent, sorted in parallel: the result does not depend on the thread count.
    """
    nc = cell_start.shape[0] - 2
    n = cell_start[nc]            # the finite sources; the non-finite bucket stays as built
    key = np.empty(n)
    for k in prange(n):
        key[k] = x_src[order[k], 0]
    for c in prange(nc):
        a = cell_start[c]
        b = cell_start[c + 1]
        for k in range(a + 1, b):
            j = order[k]
            v = key[k]
            q = k - 1
            while q >= a and key[q] > v:
                order[q + 1] = order[q]
                key[q + 1] = key[q]
                q -= 1
            order[q + 1] = j
            key[q + 1] = v


#: the hot loops run each x-window up to a multiple of VEC candidates (the vector width
#: of float64 on AVX2): whole vector iterations, no scalar remainder loop
VEC = 4


@njit(cache=True, inline="always")
def padded_end(lo, hi, lim):
    """End of the x-window [lo, hi) (uint64) stretched to lo + a multiple of VEC, not past lim.

    The loop over [lo, padded_end) masks q >= hi out (V = 0) the way it masks r > 3h: the
    extra candidates are real sources that lie elsewhere (further along the row, or the
    next rows) and contribute exact zeros. lim: the number of finite sources (the
    non-finite ones sit after them in cell order, see :func:`build_sub`), so that no
    non-finite position enters a sum.
    """
    q = lo + ((hi - lo + np.uint64(VEC - 1)) // np.uint64(VEC)) * np.uint64(VEC)
    return min(q, lim)


@njit(cache=True, inline="always")
def x_window(X0, cell_start, row, cx0, cx1, px, py, cy, origin, inv_cell, R):
    """Sub-range [lo, hi) of the row range ``cell_start[row+cx0] : cell_start[row+cx1+1]``,
    sorted by x (X0: x in cell order, see :func:`sort_cells_by_x`), that can hold sources
    within R of (px, py): |x - px| <= sqrt(R^2 - dy^2), dy the distance from py to the
    row's band of cells.

    The window is widened by a relative 1e-9 (and dy shrunk by 1e-7 cell) so that
    round-off never drops a pair; the exact cut is still r2 <= r2_cut(h). The ends are
    found inside the cells that hold px -+ w (the cell index is monotone in x) by a
    branch-free count over those two cells: a cell holds a handful of sources.
    """
    cell = 1.0 / inv_cell
    y0 = origin[1] + cy * cell
    dy = max(0.0, max(y0 - py, py - (y0 + cell)) - 1e-7 * cell)
    w2 = R * R - dy * dy
    if w2 < 0.0:
        w2 = 0.0
    w = np.sqrt(w2) * (1.0 + 1e-9) + 1e-9 * R
    lo_x = px - w
    hi_x = px + w
    fa = (lo_x - origin[0]) * inv_cell
    fb = (hi_x - origin[0]) * inv_cell
    ca = cx0
    if fa > cx0:
        ca = min(np.int64(fa), cx1)
    cb = cx1
    if fb < cx1:
        cb = max(np.int64(np.floor(fb)), cx0)
    # sources before cell ca are < lo_x and after cell cb are > hi_x (monotone cell
    # index); inside those two cells count, branch-free, how many fall short
    a0 = cell_start[row + ca]
    a1 = cell_start[row + ca + 1]
    lo = a0
    for q in range(a0, a1):
        lo += 1 if X0[q] < lo_x else 0
    b0 = cell_start[row + cb]
    b1 = cell_start[row + cb + 1]
    hi = b0
    for q in range(b0, b1):
        hi += 1 if X0[q] <= hi_x else 0
    if hi < lo:
        hi = lo
    return lo, hi


# ---------------------------------------------------------------------------
# strips: thin cells with padded rows, for the vector loops of sph_fast.free_surface
# ---------------------------------------------------------------------------

#: dummy sources after each grid row of :func:`build_strips`: a window rounded up to a
#: multiple of 4 (the vector width) stays in its row
PAD = 3


@njit(cache=True)
def build_strips(xs, h, nx, ny):
    """Counting-sort cell list of the sources xs (Ns,2): cells (3h/nx) x (3h/ny), PAD
    dummies after each grid row of cells.

    Returns (order, cs, origin, ncx, ncy, icw, ich): ``order`` (Np,) source index at
    each sorted position, -1 for a dummy; the sources of cell (cx, cy) are at
    positions ``cs[cy*(ncx+1) + cx] : cs[cy*(ncx+1) + cx + 1]`` and the dummies of row
    cy at ``cs[cy*(ncx+1) + ncx] : cs[(cy+1)*(ncx+1)]``; icw, ich = 1/cell width,
    1/cell height. Cells grow (same aspect) when the bounding box would need more than
    4 Ns + 4096 of them (a particle thrown far away), as in :func:`build_sub`;
    non-finite sources are in no cell (nobody's neighbour).
    """
    n = xs.shape[0]
    xmin, xmax, ymin, ymax = finite_bbox(xs)
    reach = SUPPORT * h * (1.0 + CELL_MARGIN)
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
