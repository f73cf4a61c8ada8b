"""Numba twin of :mod:`sph_ref.scheme`: the right-hand side of eq. 4-5.

    Drho_i/Dt = -rho_i sum_j (u_j - u_i).gradW V_j + xi h c0 sum_j psi_ij.gradW V_j
    Du_i/Dt   = -(1/rho_i) sum_j (p_i + p_j) gradW V_j + f
                + alpha h c0 (rho0/rho_i) sum_j pi_ij gradW V_j
                - chi h (rho0 c0^2 / (L rho_i)) sum_j F_ij gradW V_j
    Dr_i/Dt   = u_i + eps sum_j (u_j - u_i) W_ij V_j                        (XSPH)

(signs, guard and switches exactly as sph_ref.scheme, see its docstring).

How it is fast (one :func:`rhs` call = a few NumPy copies + one njit call):

* one cell list (sph_fast.cells) over the sources [fluid; boundary] per call,
  shared by the density-gradient pass and the main pass;
* the sources are copied into cell order, so the three index ranges of a
  neighbour visit read contiguous memory; outputs are written back at the
  original index (each target writes only its own row);
* every term of eq. 5 is fused in one pair loop, W and grad W share one
  exp(-r^2/h^2), and exp(-8 r^2/h^2) of F_ij is that exp to the 8th power
  (three squarings), so a pair costs one exp;
* ``prange`` over targets with private accumulators (a gather, no atomics):
  bitwise the same result for any number of threads.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from sph_ref.kernel import C0
from sph_ref.scheme import GUARD, Physics, eos  # noqa: F401  (Physics re-exported)

from . import cells
from .kernel import norm
from .operators import density_gradient_at, grad_kind_code


@njit(cache=True, parallel=True)
def _rhs_core(xs, us, rs, ps, Vs, gb, n, h, c0, rho0, alpha, xi, chi, eps, L, fx, fy,
              kind, delta_boundary):
    """Eq. 5 for the n fluid targets (the first n of the sources xs...; the rest boundary).

    gb (Ns-n, 2): mirrored boundary density gradients (used when xi != 0).
    Returns (drho (n,), du (n,2), dx (n,2), number of density-gradient fallbacks).
    """
    ns = xs.shape[0]
    order, cell_start, origin, ncx, ncy, inv_cell = cells.build(xs, h)
    # sources in cell order (k = sorted position, order[k] = original index)
    X = np.empty((ns, 2))
    U = np.empty((ns, 2))
    RH = np.empty(ns)
    P = np.empty(ns)
    VV = np.empty(ns)
    for k in prange(ns):
        j = order[k]
        X[k, 0] = xs[j, 0]
        X[k, 1] = xs[j, 1]
        U[k, 0] = us[j, 0]
        U[k, 1] = us[j, 1]
        RH[k] = rs[j]
        P[k] = ps[j]
        VV[k] = Vs[j]
    ident = np.arange(ns)  # identity "order" over the sorted copies
    do_delta = xi != 0.0
    G = np.zeros((ns, 2))
    badk = np.zeros(ns, dtype=np.int64)
    if do_delta:
        for k in prange(ns):
            j = order[k]
            if j >= n:
                G[k, 0] = gb[j - n, 0]
                G[k, 1] = gb[j - n, 1]
            else:
                gx, gy, b = density_gradient_at(X[k, 0], X[k, 1], RH[k], X, RH, VV, ident,
                                                cell_start, origin, ncx, ncy, inv_cell, h, kind)
                G[k, 0] = gx
                G[k, 1] = gy
                badk[k] = 1 if b else 0
    R, R2lo, R2hi = cells.support_bounds(h)
    nrm = norm(h)
    h2 = h * h
    inv_h2 = 1.0 / h2
    guard = GUARD * h2
    c_delta = xi * h * c0
    c_visc = alpha * h * c0 * rho0
    c_clump = chi * h * rho0 * c0 * c0 / L
    do_visc = alpha != 0.0
    do_clump = chi != 0.0
    do_xsph = eps != 0.0
    drho = np.empty(n)
    du = np.empty((n, 2))
    dx = np.empty((n, 2))
    for k in prange(ns):
        i = order[k]
        if i >= n:
            continue
        xi_ = X[k, 0]
        yi_ = X[k, 1]
        uxi = U[k, 0]
        uyi = U[k, 1]
        rhoi = RH[k]
        pi_ = P[k]
        gxi = G[k, 0]
        gyi = G[k, 1]
        cy0, cy1, cx0, cx1 = cells.row_ranges(xi_, yi_, cell_start, origin, ncx, ncy, inv_cell)
        div = 0.0
        dsum = 0.0
        apx = 0.0
        apy = 0.0
        avx = 0.0
        avy = 0.0
        acx = 0.0
        acy = 0.0
        xsx = 0.0
        xsy = 0.0
        for cy in range(cy0, cy1 + 1):
            row = cy * ncx
            for q in range(cell_start[row + cx0], cell_start[row + cx1 + 1]):
                if q == k:
                    continue  # no self pair (fluid-fluid pairs of sph_ref.neighbors.pairs)
                rx = xi_ - X[q, 0]
                ry = yi_ - X[q, 1]
                r2 = rx * rx + ry * ry
                if not cells.in_support(r2, R, R2lo, R2hi):
                    continue
                e = np.exp(-r2 * inv_h2)
                vj = VV[q]
                fv = -2.0 * e * inv_h2 * nrm * vj   # W'(r)/r V_j (eq. 1)
                gwx = fv * rx                        # grad_i W_ij V_j
                gwy = fv * ry
                dux = U[q, 0] - uxi
                duy = U[q, 1] - uyi
                div += dux * gwx + duy * gwy
                ir2 = 1.0 / (r2 + guard)
                if do_delta and (delta_boundary or order[q] < n):
                    s = 2.0 * (RH[q] - rhoi) * ir2
                    psx = -s * rx - (gxi + G[q, 0])
                    psy = -s * ry - (gyi + G[q, 1])
                    dsum += psx * gwx + psy * gwy
                pp = pi_ + P[q]
                apx += pp * gwx
                apy += pp * gwy
                if do_visc:
                    piv = -(dux * rx + duy * ry) * ir2
                    avx += piv * gwx
                    avy += piv * gwy
                if do_clump:
                    e2 = e * e
                    e4 = e2 * e2
                    F = h2 * ir2 * (e4 * e4)
                    acx += F * gwx
                    acy += F * gwy
                if do_xsph:
                    wv = (e - C0) * nrm * vj
                    xsx += dux * wv
                    xsy += duy * wv
        d = -rhoi * div
        if do_delta:
            d += c_delta * dsum
        drho[i] = d
        ax = -apx / rhoi
        ay = -apy / rhoi
        if do_visc:
            ax += c_visc / rhoi * avx
            ay += c_visc / rhoi * avy
        if do_clump:
            ax -= c_clump / rhoi * acx
            ay -= c_clump / rhoi * acy
        du[i, 0] = ax + fx
        du[i, 1] = ay + fy
        dx[i, 0] = uxi + eps * xsx if do_xsph else uxi
        dx[i, 1] = uyi + eps * xsy if do_xsph else uyi
    nbad = 0
    for k in range(ns):
        nbad += badk[k]
    return drho, du, dx, nbad


def _c2(a):
    return np.ascontiguousarray(a, dtype=np.float64).reshape(-1, 2)


def rhs(x, u, rho, m, phys: Physics, boundary=None):
    """Eq. 4-5 for fluid particles (x, u, rho, m) and optional mirrored boundary.

    Twin of :func:`sph_ref.scheme.rhs` (same arguments, same numbers to round-off).
    Returns (drho, du, dx, info) with info["grad_fallback"] the number of fluid
    particles whose density gradient fell back (0 when xi = 0).
    """
    x = _c2(x)
    u = _c2(u)
    rho = np.ascontiguousarray(rho, dtype=np.float64).reshape(-1)
    m = np.ascontiguousarray(m, dtype=np.float64).reshape(-1)
    n = len(m)
    V = m / rho
    p = eos(rho, phys.c0, phys.rho0)
    if boundary is not None and boundary.n:
        xs = np.vstack([x, _c2(boundary.x)])
        us = np.vstack([u, _c2(boundary.u)])
        rs = np.concatenate([rho, np.asarray(boundary.rho, float)])
        ps = np.concatenate([p, np.asarray(boundary.p, float)])
        Vs = np.concatenate([V, np.asarray(boundary.V, float)])
        gb = _c2(boundary.grad_rho) if phys.xi != 0.0 else np.zeros((len(Vs) - n, 2))
    else:
        xs, us, rs, ps, Vs = x, u, rho, p, V
        gb = np.zeros((0, 2))
    gx, gy = (float(c) for c in phys.g)
    drho, du, dx, nbad = _rhs_core(
        xs, us, rs, ps, Vs, gb, n, float(phys.h), float(phys.c0), float(phys.rho0),
        float(phys.alpha), float(phys.xi), float(phys.chi), float(phys.epsilon), float(phys.L),
        gx, gy, grad_kind_code(phys.grad_kind), bool(phys.delta_boundary))
    return drho, du, dx, {"grad_fallback": int(nbad)}
