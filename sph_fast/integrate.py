"""Numba twin of :func:`sph_ref.integrate.step_bounds`: the time-step rule (docs/physics.md,
time stepping) and the driver's dt statistics in two serial passes over the fluid (the
extremes of |u| and |a|, then the neighbours of their two particles), the same numbers
bitwise: |v|^2 = v0 v0 + v1 v1 as NumPy's einsum, the first index of a maximum (or of a
NaN) as np.argmax, no fastmath.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from sph_ref.integrate import _rule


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
