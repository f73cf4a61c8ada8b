"""Numba twins of sph_ref.integrate's per-step work, the same numbers bitwise (no fastmath):

* :func:`step_bounds`: the time-step rule (docs/physics.md, time stepping) and the driver's
  dt statistics in two serial passes over the fluid (the extremes of |u| and |a|, then the
  neighbours of their two particles): |v|^2 = v0 v0 + v1 v1 as NumPy's einsum, the first
  index of a maximum (or of a NaN) as np.argmax;
* :func:`advance` and :func:`combine`: RK4's state updates, one pass over the particles
  each instead of NumPy's temporaries, the same operations in the same order.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from sph_ref.integrate import _rule
from sph_ref.state import Fluid


@njit(cache=True)
def _argmax2(v):
    """(argmax, max) of |v_i|^2 over the rows of v (N,2), np.argmax's rules (first index;
    the first NaN wins); (-1, 0) for no row."""
    n = v.shape[0]
    if n == 0:
        return -1, 0.0
    k = 0
    best = v[0, 0] * v[0, 0] + v[0, 1] * v[0, 1]
    if best != best:
        return 0, best
    for i in range(1, n):
        w = v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1]
        if w > best:
            k, best = i, w
        elif w != w:
            return i, w
    return k, best


@njit(cache=True)
def _bounds(u, a, x, h):
    """(iu, umax, ia, amax, nb_u, nb_a) of sph_ref.integrate.step_bounds; the two
    neighbour counts (within 3h, self left out; -1 for no particle) in one pass."""
    iu, u2 = _argmax2(u)
    ia, a2 = _argmax2(a)
    r2 = (3.0 * h) ** 2
    nb_u = -1
    nb_a = -1
    if iu >= 0:
        nb_u = 0
        nb_a = 0
        pu0, pu1, pa0, pa1 = x[iu, 0], x[iu, 1], x[ia, 0], x[ia, 1]
        for j in range(x.shape[0]):
            d0 = x[j, 0] - pu0
            d1 = x[j, 1] - pu1
            e0 = x[j, 0] - pa0
            e1 = x[j, 1] - pa1
            nb_u += d0 * d0 + d1 * d1 <= r2
            nb_a += e0 * e0 + e1 * e1 <= r2
        nb_u -= 1
        nb_a -= 1
    return iu, np.sqrt(u2), ia, np.sqrt(a2), nb_u, nb_a


def step_bounds(h: float, c0: float, u, a, x, cfl: float) -> tuple:
    """Twin of sph_ref.integrate.step_bounds: the dt rule and its statistics' inputs."""
    iu, umax, ia, amax, nb_u, nb_a = _bounds(np.ascontiguousarray(u, float),
                                             np.ascontiguousarray(a, float),
                                             np.ascontiguousarray(x, float), float(h))
    iu, ia = int(iu), int(ia)
    umax, amax = float(umax), float(amax)
    return (*_rule(h, c0, cfl, iu, umax, ia, amax), iu, umax, ia, amax, int(nb_u), int(nb_a))


@njit(cache=True)
def _advance(x, u, rho, drho, du, dx, c):
    n = rho.shape[0]
    x2 = np.empty((n, 2))
    u2 = np.empty((n, 2))
    r2 = np.empty(n)
    for i in range(n):
        x2[i, 0] = x[i, 0] + c * dx[i, 0]
        x2[i, 1] = x[i, 1] + c * dx[i, 1]
        u2[i, 0] = u[i, 0] + c * du[i, 0]
        u2[i, 1] = u[i, 1] + c * du[i, 1]
        r2[i] = rho[i] + c * drho[i]
    return x2, u2, r2


def advance(f: Fluid, k, c: float) -> Fluid:
    """Twin of sph_ref.integrate.advance: f + c k, one pass."""
    x, u, rho = _f64(f.x), _f64(f.u), _f64(f.rho)
    drho, du, dx = (_f64(a) for a in k)
    return Fluid(*_advance(x, u, rho, drho, du, dx, float(c)), f.m)


@njit(cache=True)
def _combine(x, u, rho, r1, u1, x1, r2, u2, x2, r3, u3, x3, r4, u4, x4, w):
    """y + w k1 + 2w k2 + 2w k3 + w k4 for y = (x, u, rho), added in that order
    (sph_ref.integrate.combine); k_s = (r_s, u_s, x_s)."""
    n = rho.shape[0]
    xo = np.empty((n, 2))
    uo = np.empty((n, 2))
    ro = np.empty(n)
    w2 = 2 * w
    for i in range(n):
        ro[i] = rho[i] + w * r1[i] + w2 * r2[i] + w2 * r3[i] + w * r4[i]
        for d in range(2):
            uo[i, d] = u[i, d] + w * u1[i, d] + w2 * u2[i, d] + w2 * u3[i, d] + w * u4[i, d]
            xo[i, d] = x[i, d] + w * x1[i, d] + w2 * x2[i, d] + w2 * x3[i, d] + w * x4[i, d]
    return xo, uo, ro


def combine(f: Fluid, k1, k2, k3, k4, dt: float) -> Fluid:
    """Twin of sph_ref.integrate.combine: y_n + dt/6 (k1 + 2 k2 + 2 k3 + k4), one pass."""
    ks = [_f64(a) for k in (k1, k2, k3, k4) for a in k]
    return Fluid(*_combine(_f64(f.x), _f64(f.u), _f64(f.rho), *ks, float(dt / 6.0)), f.m.copy())


def _f64(a):
    return np.ascontiguousarray(a, dtype=np.float64)
