"""Numba twin of :mod:`sph_ref.scheme`: the right-hand side of eq. 4-5.

    Drho_i/Dt = -rho_i sum_j (u_j - u_i).gradW V_j + xi h c0 sum_j psi_ij.gradW V_j
    Du_i/Dt   = -(1/rho_i) sum_j (p_i + p_j) gradW V_j + f
                + alpha h c0 (rho0/rho_i) sum_j pi_ij gradW V_j
                - chi h (rho0 c0^2 / (L rho_i)) sum_j F_ij gradW V_j
    Dr_i/Dt   = u_i + eps sum_j (u_j - u_i) W_ij V_j                        (XSPH)

(signs, guard and switches exactly as sph_ref.scheme, see its docstring).

How it is fast: one cell list over the sources [fluid; boundary] per call (cells of
3h/NSUB, x-sorted rows, one set of x-windows per target shared by the density-gradient
pass and the main pass); sources copied into cell order; every term of eq. 5 fused in one
branch-free pair loop that shares one polynomial exp(-r^2/h^2) among W, grad W and F_ij
(its 8th power): sph_fast.kernel.exp_m32, the shorter of the two (about 1e-12 relative,
far inside the 1e-10 parity; its argument clamped so that a far candidate, cut anyway,
stays finite); a zero coefficient zeroes its term;
error_model="numpy" drops the zero-divisor check of the guarded 1/|r|^2, which would
block vectorisation. ``prange``
over targets with private accumulators (a gather, no atomics): bitwise the same result
for any number of threads. Each pair is evaluated from both sides: evaluating it once and
adding it to both particles (deterministically, by coloured stripes) is no faster at the
scenes' sizes, benchmarks/pair_once.py.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from sph_ref.kernel import C0
from sph_ref.scheme import GUARD, Physics, eos  # noqa: F401  (Physics re-exported)
from sph_ref.state import sources

from . import cells
from .kernel import FASTMATH, SUPPORT, exp_m32, norm
from .boundary import _fluid_in_cells
from .operators import (NCHUNK, NSUB, _f1, _f2, block_size, _grad_pass, _moments_pass, _windows,
                        grad_kind_code)


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def _pair(q, qb, xi_, yi_, uxi, uyi, rhoi, pi_, gxi, gyi, X0, X1, U0, U1, RH, P, VV, G0, G1,
          DM, PLO, T, inv_h2, h2, guard, c_visc, c_clump):
    """One pair (target i, source q) of eq. 5 for _main_pass, branch-free: a source outside
    the support (or past the window, q >= qb) gets V = 0 (exact cut r2 <= T); the self
    pair (r = 0, u_j = u_i) adds exact zeros. With fv = exp(-r^2/h^2) V_q (grad W V_j =
    cg fv r_ij), returns (rx, ry, dux, duy, dv, ds, c, w): dv = (u_j - u_i).r_ij fv,
    ds = psi_ij.r_ij fv (delta mask), c = fv [-(p_i + p_j) + alpha h c0 rho0 pi_ij
    - chi h rho0 c0^2/L F_ij] (the clipped pressure pair), w = W_ij V_j / nrm."""
    rx = xi_ - X0[q]
    ry = yi_ - X1[q]
    r2 = rx * rx + ry * ry
    e = exp_m32(min(r2 * inv_h2, 10.0) * (1.0 / 32.0))
    v = VV[q] if (r2 <= T and q < qb) else 0.0
    fv = e * v
    dux = U0[q] - uxi
    duy = U1[q] - uyi
    dur = dux * rx + duy * ry                # (u_j - u_i).r_ij
    ir2 = 1.0 / (r2 + guard)                 # guarded 1/|r_ij|^2
    # psi_ij.r_ij = -2 (rho_j - rho_i) |r|^2/(|r|^2+g) - (grad_i + grad_j).r_ij
    ps = -2.0 * (RH[q] - rhoi) * ir2 * r2 - ((gxi + G0[q]) * rx + (gyi + G1[q]) * ry)
    e2 = e * e
    e4 = e2 * e2
    c = fv * (-max(pi_ + P[q], PLO[q]) - c_visc * dur * ir2 - c_clump * h2 * ir2 * (e4 * e4))
    w = (e - C0) * v
    return rx, ry, dux, duy, dur * fv, ps * fv * DM[q], c, w


@njit(cache=True, parallel=True, fastmath=FASTMATH, error_model="numpy")
def _main_pass(X0, X1, U0, U1, RH, P, VV, G0, G1, DM, PLO, FL, CB, order, WIN, lim, n, h, c0,
               rho0, alpha, xi, chi, eps, L, fx, fy, wp, FBX, FBY, WR):
    """Every term of eq. 5 for the fluid targets, one fused pair loop (see module docstring).

    Outputs are written at the original index order[k] of each fluid target.
    PLO[q]: lower bound of p_i + p_q (0 for a boundary source when walls may not pull,
    -inf otherwise; sph_ref.scheme "Walls that do not pull"). lim: the number of finite
    sources (each window runs to a whole number of vector iterations up to at most lim,
    sph_fast.cells.padded_end).

    wp: also the walls' sums on each fluid target i from its fluid-boundary pairs, for
    the walls' power (sph_ref.scheme.wall_power) and the loads on bodies
    (sph_ref.scheme.boundary_forces, summed over i instead of b): FBX[i], FBY[i] = F_i,
    the boundary particles' force on i (m_i times their share of Du_i/Dt), WR[i] = V_i
    p_i/rho_i sum_b c_ib (zeros given, n entries when wp; a target without boundary
    sources leaves 0). CB[k]: the number of boundary sources before sorted position k, so
    that a target whose windows hold none runs the plain loop; the others run the same
    loop that also sums the boundary sources' share (1 - FL[q]) of ax, ay and the
    divergence.
    """
    ns = X0.shape[0]
    T = cells.r2_cut(h)
    nrm = norm(h)
    h2 = h * h
    inv_h2 = 1.0 / h2
    cg = -2.0 * inv_h2 * nrm           # grad_i W_ij = cg exp(-r^2/h^2) r_ij
    guard = GUARD * h2
    c_delta = xi * h * c0
    c_visc = alpha * h * c0 * rho0
    c_clump = chi * h * rho0 * c0 * c0 / L
    drho = np.empty(n)
    du = np.empty((n, 2))
    dx = np.empty((n, 2))
    nrw = WIN.shape[1]
    bs = block_size(ns)
    nblk = (ns + bs - 1) // bs
    for ch in prange(NCHUNK):   # blocks ch, ch + NCHUNK, ...: equal shares per thread
        for blk in range(ch, nblk, NCHUNK):
            for k in range(blk * bs, min(ns, (blk + 1) * bs)):
                if FL[k] == 0:
                    continue
                xi_ = X0[k]
                yi_ = X1[k]
                uxi = U0[k]
                uyi = U1[k]
                rhoi = RH[k]
                pi_ = P[k]
                gxi = G0[k]
                gyi = G1[k]
                div = 0.0
                dsum = 0.0
                ax = 0.0
                ay = 0.0
                sx = 0.0
                sy = 0.0
                walls = False
                if wp:
                    for rw in range(nrw):
                        walls = walls or CB[WIN[k, rw, 1]] > CB[WIN[k, rw, 0]]
                if not walls:
                    for rw in range(nrw):
                        qa = np.uint64(WIN[k, rw, 0])
                        qb = np.uint64(WIN[k, rw, 1])
                        qe = cells.padded_end(qa, qb, np.uint64(lim))
                        for q in range(qa, qe):
                            rx, ry, dux, duy, dv, ds, c, w = _pair(
                                q, qb, xi_, yi_, uxi, uyi, rhoi, pi_, gxi, gyi, X0, X1, U0, U1, RH, P,
                                VV, G0, G1, DM, PLO, T, inv_h2, h2, guard, c_visc, c_clump)
                            div += dv
                            dsum += ds
                            ax += c * rx
                            ay += c * ry
                            sx += dux * w
                            sy += duy * w
                else:
                    bx = 0.0
                    by = 0.0
                    bd = 0.0
                    for rw in range(nrw):
                        qa = np.uint64(WIN[k, rw, 0])
                        qb = np.uint64(WIN[k, rw, 1])
                        qe = cells.padded_end(qa, qb, np.uint64(lim))
                        for q in range(qa, qe):
                            rx, ry, dux, duy, dv, ds, c, w = _pair(
                                q, qb, xi_, yi_, uxi, uyi, rhoi, pi_, gxi, gyi, X0, X1, U0, U1, RH, P,
                                VV, G0, G1, DM, PLO, T, inv_h2, h2, guard, c_visc, c_clump)
                            div += dv
                            dsum += ds
                            ax += c * rx
                            ay += c * ry
                            sx += dux * w
                            sy += duy * w
                            bm = 1.0 - FL[q]
                            bx += c * bm * rx
                            by += c * bm * ry
                            bd += dv * bm
                    # f_ib = m_i (b's part of Du_i/Dt) = V_i cg c r_ib; c_ib = -rho_i cg fv dur
                    i = order[k]
                    FBX[i] = VV[k] * cg * bx
                    FBY[i] = VV[k] * cg * by
                    WR[i] = -VV[k] * pi_ * cg * bd
                i = order[k]
                d = -rhoi * cg * div
                if xi != 0.0:
                    d += c_delta * cg * dsum
                drho[i] = d
                du[i, 0] = cg * ax / rhoi + fx
                du[i, 1] = cg * ay / rhoi + fy
                if eps != 0.0:
                    dx[i, 0] = uxi + eps * nrm * sx
                    dx[i, 1] = uyi + eps * nrm * sy
                else:
                    dx[i, 0] = uxi
                    dx[i, 1] = uyi
    return drho, du, dx


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _split_loads(k, kb, X0, X1, U0, U1, RH, P, VV, G0, G1, DM, PLO, FL, BI, WIN, lim, h, c0,
                 rho0, alpha, chi, L):
    """(Fx, Fy) of fluid target k (sorted position) on the boundary particles of body kb
    alone: _main_pass's boundary share for a target near several bodies (a second visit)."""
    T = cells.r2_cut(h)
    h2 = h * h
    inv_h2 = 1.0 / h2
    cg = -2.0 * inv_h2 * norm(h)
    guard = GUARD * h2
    c_visc = alpha * h * c0 * rho0
    c_clump = chi * h * rho0 * c0 * c0 / L
    bx = 0.0
    by = 0.0
    for rw in range(WIN.shape[1]):
        qa = np.uint64(WIN[k, rw, 0])
        qb = np.uint64(WIN[k, rw, 1])
        for q in range(qa, qb):
            if FL[q] == 0 and BI[q] == kb:
                rx, ry, dux, duy, dv, ds, c, w = _pair(
                    q, qb, X0[k], X1[k], U0[k], U1[k], RH[k], P[k], G0[k], G1[k], X0, X1, U0, U1,
                    RH, P, VV, G0, G1, DM, PLO, T, inv_h2, h2, guard, c_visc, c_clump)
                bx += c * rx
                by += c * ry
    return -VV[k] * cg * bx, -VV[k] * cg * by


@njit(cache=True, parallel=True)
def _body_of_targets(X0, X1, FL, CB, BI, WIN, order, h, nbody, BK, KS):
    """With several bodies: BK[i] = the one body whose boundary particles lie within 3h of
    fluid target i = order[k] (BI[q]: body of source q), -1 for none, -2 for several (KS[i]
    = k then, for :func:`_split_loads`); BK given as -1. A scan without kernel sums over
    the targets whose windows hold boundary sources (CB, as _main_pass)."""
    T = cells.r2_cut(h)
    nrw = WIN.shape[1]
    for k in prange(X0.shape[0]):
        if FL[k] == 0:
            continue
        walls = False
        for rw in range(nrw):
            walls = walls or CB[WIN[k, rw, 1]] > CB[WIN[k, rw, 0]]
        if not walls:
            continue
        kmin = nbody
        kmax = -1
        for rw in range(nrw):
            for q in range(WIN[k, rw, 0], WIN[k, rw, 1]):
                if FL[q] == 0:
                    rx = X0[k] - X0[q]
                    ry = X1[k] - X1[q]
                    if rx * rx + ry * ry <= T:
                        kmin = min(kmin, BI[q])
                        kmax = max(kmax, BI[q])
        i = order[k]
        BK[i] = -1 if kmax < 0 else (kmin if kmin == kmax else -2)
        KS[i] = k


@njit(cache=True)
def _reduce_loads(xs, n, FBX, FBY, BK, KS, CP, X0, X1, U0, U1, RH, P, VV, G0, G1, DM, PLO, FL,
                  BI, WIN, lim, h, c0, rho0, alpha, chi, L):
    """(K,3) force and moment of the fluid on each body (sph_ref.scheme.loads_of) from the
    per-target forces of _main_pass (on each body: minus the walls' force on the target),
    summed serially in fluid index order (the same for any thread count). A pair force
    lies along r_ib, so its moment about CP[kb] is taken at x_i: (x_i - CP[kb]) x F. One
    body: every target's force is its (zero without boundary sources); several: BK, KS of
    :func:`_body_of_targets`."""
    nb = CP.shape[0]
    LD = np.zeros((nb, 3))
    for i in range(n):
        kb = 0 if nb == 1 else BK[i]
        if kb == -1:
            continue
        ax = xs[i, 0]
        ay = xs[i, 1]
        if kb >= 0:
            fx = -FBX[i]
            fy = -FBY[i]
            LD[kb, 0] += fx
            LD[kb, 1] += fy
            LD[kb, 2] += (ax - CP[kb, 0]) * fy - (ay - CP[kb, 1]) * fx
        else:
            for b in range(nb):
                fx, fy = _split_loads(KS[i], b, X0, X1, U0, U1, RH, P, VV, G0, G1, DM, PLO, FL,
                                      BI, WIN, lim, h, c0, rho0, alpha, chi, L)
                LD[b, 0] += fx
                LD[b, 1] += fy
                LD[b, 2] += (ax - CP[b, 0]) * fy - (ay - CP[b, 1]) * fx
    return LD


@njit(cache=True)
def _alloc(ns, nsub, windows, nm, nb, nw, nl):
    """The work arrays of _rhs_core, allocated outside its parallel region (in a
    parallel function every np.zeros becomes a parallel region of its own); the first:
    the gradient pass's moment sums, then after BAD: CB, WU, WR (nb entries, and nw = n
    when the walls' sums are asked for, else 0), WIN, the free-surface moments (nm rows:
    n when asked for, else 0), and the loads' BI (ns entries), FBX, FBY (nw), BK, KS (nl =
    n when the loads are asked for, else 0)."""
    WIN = np.zeros((ns if windows else 0, 2 * nsub + 1, 2), dtype=np.int64)
    S = np.empty((ns if windows else 0, 5))
    return (S, np.empty(ns), np.empty(ns), np.empty(ns), np.empty(ns), np.empty(ns), np.empty(ns),
            np.empty(ns), np.zeros(ns), np.zeros(ns), np.empty(ns), np.empty(ns),
            np.empty(ns, dtype=np.int8), np.zeros(ns, dtype=np.int8),
            np.zeros(nb, dtype=np.int64), np.zeros(nw), np.zeros(nw), WIN,
            np.empty((nm, 2, 2)), np.empty((nm, 2)),
            np.full(ns if nl else 0, -1, dtype=np.int64), np.zeros(nw), np.zeros(nw),
            np.full(nl, -1, dtype=np.int64), np.zeros(nl, dtype=np.int64))


@njit(cache=True, parallel=True)
def _rhs_core(xs, us, rs, ps, Vs, gb, n, h, c0, rho0, alpha, xi, chi, eps, L, fx, fy,
              kind, delta_boundary, nopull, nsub, moments, wp, bl, body, CP):
    """Eq. 5 for the n fluid targets (the first n of the sources xs...; the rest boundary).

    gb (Ns-n, 2): mirrored boundary density gradients (used when xi != 0); nopull (Ns-n,)
    the boundary particles whose pressure pairs are clipped at p_i + p_b >= 0.
    moments (with xi != 0): also eq. 6's M_i and the
    eq. 7 sum (sph_fast.operators._moments_pass, from the gradient pass's windows and sums).
    wp: also the walls' power on each fluid target (_main_pass's walls sums, WU[i] =
    u_i.F_i).
    bl: also the loads on the bodies, body (Ns-n,) the body index of each boundary
    particle, CP (K,2) the moment points (_reduce_loads).
    Returns (drho (n,), du (n,2), dx (n,2), number of density-gradient fallbacks,
    M (n,2,2), eq. 7 sum (n,2), WU (n,), WR (n,), loads (K,3)), M and the eq. 7 sum with
    0 rows unless computed, WU and WR unless wp, loads zeros unless bl.
    """
    ns = xs.shape[0]
    order, cell_start, origin, ncx, ncy, inv_cell = cells.build_sub(xs, h, nsub)
    cells.sort_cells_by_x(order, cell_start, xs)  # rows sorted by x: see cells.x_window
    # sources in cell order, one array per component (k: sorted position)
    wl = wp or bl
    (S, X0, X1, U0, U1, RH, P, VV, G0, G1, DM, PLO, FL, BAD, CB, WU, WR, WIN, MM, GS,
     BI, FBX, FBY, BK, KS) = _alloc(ns, nsub, xi != 0.0, n if (moments and xi != 0.0) else 0,
                                    ns + 1 if wl else 1, n if wl else 0, n if bl else 0)
    for k in prange(ns):
        j = order[k]
        X0[k] = xs[j, 0]
        X1[k] = xs[j, 1]
        U0[k] = us[j, 0]
        U1[k] = us[j, 1]
        RH[k] = rs[j]
        P[k] = ps[j]
        VV[k] = Vs[j]
        fl = j < n
        FL[k] = 1 if fl else 0
        DM[k] = 1.0 if (fl or delta_boundary) else 0.0
        PLO[k] = -np.inf if (fl or not nopull[j - n]) else 0.0
        if not fl and xi != 0.0:
            G0[k] = gb[j - n, 0]
            G1[k] = gb[j - n, 1]
        if bl and not fl:
            BI[k] = body[j - n]
    if xi != 0.0:  # the gradient pass also fills the x-windows
        _grad_pass(X0, X1, RH, VV, FL, G0, G1, BAD, WIN, S, cell_start, origin, ncx, ncy,
                   inv_cell, h, kind, nsub)
        if MM.shape[0] > 0:
            _moments_pass(X0, X1, VV, FL, WIN, S, h, kind, order, MM, GS)
    else:
        WIN = _windows(X0, X1, FL, cell_start, origin, ncx, ncy, inv_cell, h, nsub)
    lim = cell_start[cell_start.shape[0] - 2]   # the finite sources come first in cell order
    if wl:
        for k in range(ns):
            CB[k + 1] = CB[k] + 1 - FL[k]
    drho, du, dx = _main_pass(X0, X1, U0, U1, RH, P, VV, G0, G1, DM, PLO, FL, CB, order, WIN,
                              lim, n, h, c0, rho0, alpha, xi, chi, eps, L, fx, fy, wl, FBX, FBY, WR)
    if wp:   # u_i.F_i of the walls' power
        for i in range(n):
            WU[i] = us[i, 0] * FBX[i] + us[i, 1] * FBY[i]
    nbad = 0
    for k in range(ns):
        nbad += BAD[k]
    LD = np.zeros((CP.shape[0], 3))
    if bl:
        if CP.shape[0] > 1:
            _body_of_targets(X0, X1, FL, CB, BI, WIN, order, h, CP.shape[0], BK, KS)
        LD = _reduce_loads(xs, n, FBX, FBY, BK, KS, CP, X0, X1, U0, U1, RH, P, VV, G0, G1, DM,
                           PLO, FL, BI, WIN, lim, h, c0, rho0, alpha, chi, L)
    return drho, du, dx, nbad, MM, GS, WU, WR, LD


def _c2(a):
    return np.ascontiguousarray(a, dtype=np.float64).reshape(-1, 2)


def rhs(x, u, rho, m, phys: Physics, boundary=None, moments: bool = False,
        wall_power: bool = False, body_loads=None):
    """Eq. 4-5 for fluid particles (x, u, rho, m) and optional mirrored boundary.

    Twin of :func:`sph_ref.scheme.rhs` (same arguments, same numbers to round-off).
    Returns (drho, du, dx, info) with info["grad_fallback"] the number of fluid
    particles whose density gradient fell back (0 when xi = 0).

    ``moments=True``: info["moments"] = (M (N,2,2), gsum (N,2)), eq. 6's un-inverted
    M_i and eq. 7's sum_j grad_i W_ij V_j over the sources [fluid; boundary], from the
    density-gradient pass (section 3 "very low cost if the renormalization matrix is
    already computed"): the input of sph_fast.free_surface.detect(..., moments=...).
    None when xi = 0 (no such pass: detect the plain way). Without the flag the pass
    does not compute them.

    ``wall_power=True``: info["wall_power"] = (P_u, P_rho), what :func:`wall_power` gives
    (the walls' power on the fluid's kinetic and elastic energy), from the fluid-boundary
    pairs of this call's pair loop: per fluid particle, then summed in particle order
    (the same for any thread count); (0.0, 0.0) without boundary.

    ``body_loads=(body, points)``: info["body_loads"] (K,3), what
    sph_ref.scheme.loads_of(boundary_forces(...), boundary.x, body, points) gives (force
    and moment of the fluid on each body), from the same pair loop: per fluid particle,
    then summed in particle order (:func:`_reduce_loads`); zeros without boundary.
    """
    x = _c2(x)
    u = _c2(u)
    rho = np.ascontiguousarray(rho, dtype=np.float64).reshape(-1)
    m = np.ascontiguousarray(m, dtype=np.float64).reshape(-1)
    n = len(m)
    V = m / rho
    p = eos(rho, phys.c0, phys.rho0)
    if boundary is not None and boundary.n:
        xs, us, rs, ps, Vs = sources((x, u, rho, p, V), (boundary.x, boundary.u, boundary.rho,
                                                          boundary.p, boundary.V))
        gb = _c2(boundary.grad_rho) if phys.xi != 0.0 else np.zeros((len(Vs) - n, 2))
        nopull = np.ascontiguousarray(boundary.no_pull(phys), dtype=np.bool_)
    else:
        xs, us, rs, ps, Vs = x, u, rho, p, V
        gb = np.zeros((0, 2))
        nopull = np.zeros(0, dtype=np.bool_)
    gx, gy = (float(c) for c in phys.g)
    wp = bool(wall_power) and len(Vs) > n
    bl = body_loads is not None and len(Vs) > n
    if body_loads is not None:
        body = np.ascontiguousarray(body_loads[0], dtype=np.int64).reshape(-1)
        CP = _c2(body_loads[1])
    else:
        body, CP = np.zeros(0, dtype=np.int64), np.zeros((0, 2))
    drho, du, dx, nbad, MM, GS, WU, WR, LD = _rhs_core(
        xs, us, rs, ps, Vs, gb, n, float(phys.h), float(phys.c0), float(phys.rho0),
        float(phys.alpha), float(phys.xi), float(phys.chi), float(phys.epsilon), float(phys.L),
        gx, gy, grad_kind_code(phys.grad_kind), bool(phys.delta_boundary),
        nopull, NSUB, bool(moments), wp, bl, body, CP)
    info = {"grad_fallback": int(nbad)}
    if moments:
        info["moments"] = (MM, GS) if phys.xi != 0.0 else None
    if wall_power:
        info["wall_power"] = (float(np.sum(WU)), float(np.sum(WR))) if wp else (0.0, 0.0)
    if body_loads is not None:
        info["body_loads"] = LD
    return drho, du, dx, info


# ---------------------------------------------------------------------------
# loads on bodies and the walls' share of the energy budget: twins of
# sph_ref.scheme.boundary_forces / wall_power (a separate loop; rhs(..., wall_power=True)
# sums the same power inside its own pair loop)
# ---------------------------------------------------------------------------

@njit(cache=True)
def _zeros2(m, k):
    """np.zeros((m, k)) outside a parallel region (see _alloc)."""
    return np.zeros((m, k))


@njit(cache=True, parallel=True, fastmath=FASTMATH, error_model="numpy")
def _wall_sums(x, u, rho, m, xb, ub, Vb, pb, h, c0, rho0, alpha, chi, L, nopull):
    """Per boundary particle b: (F_b x, F_b y, sum_i u_i.f_ib, sum_i V_i p_i/rho_i c_ib), the
    force of the fluid on b and b's share of the walls' power on the fluid's kinetic and
    elastic energy (sph_ref.scheme.wall_power), from the pair terms of
    sph_ref.scheme._wall_pairs:

        f_ib = V_i V_b [-(p_i + p_b) + alpha h c0 rho0 pi_ib - chi h rho0 c0^2/L F_ib] grad_i W_ib
        c_ib = -rho_i V_b (u_b - u_i).grad_i W_ib

    (p_i + p_b clipped at 0 for the boundary particles that may not pull). prange over
    boundary particles (interleaved, sph_fast.operators.NCHUNK), fluid neighbours in
    their x-windows of a cell list over the fluid (cells of 3h/NSUB, x-sorted rows) by a
    branch-free vector loop, as the rhs's (a candidate outside the support or past its
    window gets V_i = 0; exp(-r^2/h^2) is sph_fast.kernel.exp_m32); each row summed by
    one thread, so the result does not depend on the thread count."""
    (cell_start, origin, ncx, ncy, inv_cell, X0, X1, VV, PP, RH, U0, U1) = _fluid_in_cells(
        x, u, rho, m, h, c0, rho0, NSUB, xb)
    lim = np.uint64(cell_start[cell_start.shape[0] - 2])   # number of finite sources
    R = SUPPORT * h
    T = cells.r2_cut(h)
    h2 = h * h
    inv_h2 = 1.0 / h2
    cg = -2.0 * inv_h2 * norm(h)       # grad_i W_ib = cg exp(-r^2/h^2) r_ib (eq. 1)
    guard = GUARD * h2
    c_visc = alpha * h * c0 * rho0
    c_clump = chi * h * rho0 * c0 * c0 / L
    M = xb.shape[0]
    out = _zeros2(M, 4)
    for c in prange(NCHUNK):   # b = c, c + NCHUNK, ...: threads get equal shares
        for b in range(c, M, NCHUNK):
            px = xb[b, 0]
            py = xb[b, 1]
            ubx = ub[b, 0]
            uby = ub[b, 1]
            pbb = pb[b]
            vb = Vb[b]
            plo = 0.0 if nopull[b] else -np.inf
            cy0, cy1, cx0, cx1 = cells.row_ranges_sub(px, py, cell_start, origin, ncx, ncy,
                                                      inv_cell, NSUB)
            fx = 0.0
            fy = 0.0
            pu = 0.0
            pr = 0.0
            for cy in range(cy0, cy1 + 1):
                row = cy * ncx
                lo, hi = cells.x_window(X0, cell_start, row, cx0, cx1, px, py, cy, origin,
                                        inv_cell, R)
                qa = np.uint64(lo)
                qb = np.uint64(hi)
                for q in range(qa, cells.padded_end(qa, qb, lim)):
                    dx = X0[q] - px                          # r_ib = x_i - x_b
                    dy = X1[q] - py
                    r2 = dx * dx + dy * dy
                    vi = VV[q] if (r2 <= T and q < qb) else 0.0
                    e = exp_m32(min(r2 * inv_h2, 10.0) * (1.0 / 32.0))
                    gw = cg * e * vb                         # grad_i W_ib V_b / r_ib
                    ir2 = 1.0 / (r2 + guard)
                    dur = (ubx - U0[q]) * dx + (uby - U1[q]) * dy   # (u_b - u_i).r_ib
                    e2 = e * e
                    e4 = e2 * e2
                    s = -max(PP[q] + pbb, plo) - c_visc * dur * ir2 - c_clump * h2 * ir2 * (e4 * e4)
                    a = vi * s * gw                          # f_ib = a r_ib
                    fx -= a * dx
                    fy -= a * dy
                    pu += (U0[q] * dx + U1[q] * dy) * a
                    pr -= vi * PP[q] * gw * dur              # V_i p_i/rho_i c_ib
            out[b, 0] = fx
            out[b, 1] = fy
            out[b, 2] = pu
            out[b, 3] = pr
    return out


def _wall_args(x, u, rho, m, phys: Physics, boundary):
    x, u = _c2(x), _c2(u)
    rho = np.ascontiguousarray(rho, dtype=np.float64).reshape(-1)
    m = np.ascontiguousarray(m, dtype=np.float64).reshape(-1)
    return (x, u, rho, m, _c2(boundary.x), _c2(boundary.u),
            np.ascontiguousarray(boundary.V, dtype=np.float64), np.ascontiguousarray(boundary.p, dtype=np.float64),
            float(phys.h), float(phys.c0), float(phys.rho0), float(phys.alpha), float(phys.chi),
            float(phys.L), np.ascontiguousarray(boundary.no_pull(phys), dtype=np.bool_))


def boundary_forces(x, u, rho, m, phys: Physics, boundary):
    """Twin of :func:`sph_ref.scheme.boundary_forces`: the force (M,2) of the fluid on each
    boundary particle from the fluid-boundary pair terms of eq. 5."""
    if boundary is None or boundary.n == 0 or len(m) == 0:
        return np.zeros((0 if boundary is None else boundary.n, 2))
    return _wall_sums(*_wall_args(x, u, rho, m, phys, boundary))[:, :2].copy()


def wall_power(x, u, rho, m, phys: Physics, boundary):
    """Twin of :func:`sph_ref.scheme.wall_power`: (P_u, P_rho), the walls' power on the
    fluid's kinetic and elastic energy (summed per boundary particle, then in order)."""
    if boundary is None or boundary.n == 0 or len(m) == 0:
        return 0.0, 0.0
    S = _wall_sums(*_wall_args(x, u, rho, m, phys, boundary))
    return float(np.sum(S[:, 2])), float(np.sum(S[:, 3]))


@njit(cache=True, parallel=True)
def _energies(x, u, rho, m, gx, gy, level, c0, rho0):
    """Per-chunk sums of :func:`energies` (NCHUNK chunks of consecutive particles, each
    summed serially, then added in chunk order: independent of the thread count)."""
    n = rho.shape[0]
    S = np.zeros((NCHUNK, 3))
    size = (n + NCHUNK - 1) // NCHUNK
    for c in prange(NCHUNK):
        ke = 0.0
        pe = 0.0
        el = 0.0
        for i in range(c * size, min(n, (c + 1) * size)):
            ke += m[i] * (u[i, 0] * u[i, 0] + u[i, 1] * u[i, 1])
            pe += m[i] * (level - (x[i, 0] * gx + x[i, 1] * gy))
            q = rho0 / rho[i]
            el += m[i] * (-np.log(q) + q - 1.0)
        S[c, 0] = ke
        S[c, 1] = pe
        S[c, 2] = el
    ke = 0.0
    pe = 0.0
    el = 0.0
    for c in range(NCHUNK):
        ke += S[c, 0]
        pe += S[c, 1]
        el += S[c, 2]
    return 0.5 * ke, pe, c0 * c0 * el


def energies(x, u, rho, m, g, level: float, c0: float, rho0: float):
    """Twin of :func:`sph_ref.scheme.energies` (kinetic, potential, elastic; one pass)."""
    g = np.asarray(g, float)
    ke, pe, el = _energies(_f2(x), _f2(u), _f1(rho), _f1(m), float(g[0]), float(g[1]),
                           float(level), float(c0), float(rho0))
    return float(ke), float(pe), float(el)
