"""Time integration: the time-step rule and classical 4th-order Runge-Kutta.

The paper does not say how it integrates; the same group uses RK4
(docs/physics.md, time stepping). The evolved state is (x, u, rho); masses are constant.

    dt = CFL * min( h / (c0 + |u|max),  0.25 * sqrt(h / |a|max) )

The first bound is the acoustic (CFL) condition, the second the body-force /
acceleration condition. The largest stable CFL is measured in book chapter 04.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from .state import Fluid

#: f(fluid, t) -> (drho, du, dx): the right-hand side of eq. 5 at a stage
Derivative = Callable[[Fluid, float], tuple]


def time_step(h: float, c0: float, u, a, cfl: float) -> float:
    """The time-step rule (docs/physics.md, time stepping): dt = CFL min(h/(c0 + |u|max), 0.25 sqrt(h/|a|max))."""
    umax = float(np.sqrt(np.max(np.einsum("nk,nk->n", u, u)))) if len(u) else 0.0
    amax = float(np.sqrt(np.max(np.einsum("nk,nk->n", a, a)))) if len(a) else 0.0
    dt = h / (c0 + umax)
    if amax > 0.0:
        dt = min(dt, 0.25 * np.sqrt(h / amax))
    return cfl * dt


def advance(f: Fluid, k, c: float) -> Fluid:
    """f + c k for the state (x, u, rho), the input of an RK4 sub-stage; k = (drho, du, dx)."""
    drho, du, dx = k
    return Fluid(f.x + c * dx, f.u + c * du, f.rho + c * drho, f.m)


def combine(f: Fluid, k1, k2, k3, k4, dt: float) -> Fluid:
    """RK4's update y_n + dt/6 (k1 + 2 k2 + 2 k3 + k4), the four terms added to y_n in
    that order (each k = (drho, du, dx))."""
    w = dt / 6.0
    out = f.copy()
    for k, c in ((k1, w), (k2, 2 * w), (k3, 2 * w), (k4, w)):
        out.rho += c * k[0]
        out.u += c * k[1]
        out.x += c * k[2]
    return out


def rk4_step(f: Fluid, t: float, dt: float, deriv: Derivative, k1=None, advance=advance,
             combine=combine) -> Fluid:
    """One classical RK4 step for dy/dt = deriv(y, t), y = (x, u, rho) (docs/physics.md,
    time stepping: the paper does not say; its group uses RK4).

    y_{n+1} = y_n + dt/6 (k1 + 2 k2 + 2 k3 + k4). ``k1`` may be passed in when
    the caller already evaluated it (it is needed for the time-step rule); ``advance``
    and ``combine``: the state updates (:func:`advance`, :func:`combine`, or a backend's
    twins).
    """
    k1 = deriv(f, t) if k1 is None else k1
    k2 = deriv(advance(f, k1, 0.5 * dt), t + 0.5 * dt)
    k3 = deriv(advance(f, k2, 0.5 * dt), t + 0.5 * dt)
    k4 = deriv(advance(f, k3, dt), t + dt)
    return combine(f, k1, k2, k3, k4, dt)


def time_step_limit(h: float, c0: float, u, a, cfl: float) -> tuple[float, str, int]:
    """The time-step rule of :func:`time_step` (same dt, bitwise) and what set it.

    dt = CFL min(h/(c0 + |u|max), 0.25 sqrt(h/|a|max)). Returns (dt, criterion, index):
    criterion "acoustic" (the first bound, index = argmax |u|) or "force" (the second,
    index = argmax |a|); index -1 when there are no particles. A tie goes to "acoustic".
    """
    return _rule(h, c0, cfl, *_extremes(u, a))


def _extremes(u, a):
    """(iu, umax, ia, amax): argmax and max of |u| and |a| (-1 and 0 for no particle)."""
    u2 = np.einsum("nk,nk->n", u, u) if len(u) else None
    a2 = np.einsum("nk,nk->n", a, a) if len(a) else None
    iu = int(np.argmax(u2)) if u2 is not None else -1
    ia = int(np.argmax(a2)) if a2 is not None else -1
    umax = float(np.sqrt(u2[iu])) if u2 is not None else 0.0
    amax = float(np.sqrt(a2[ia])) if a2 is not None else 0.0
    return iu, umax, ia, amax


def _rule(h, c0, cfl, iu, umax, ia, amax):
    """(dt, criterion, index) of :func:`time_step_limit` from the extremes."""
    dt, which, idx = h / (c0 + umax), "acoustic", iu
    if amax > 0.0:
        df = 0.25 * np.sqrt(h / amax)
        if df < dt:
            dt, which, idx = df, "force", ia
    return cfl * dt, which, idx


def neighbour_count(x, i: int, h: float) -> int:
    """Fluid neighbours of particle i within 3h (eq. 1's support), itself left out."""
    d = x - x[i]
    return int(np.count_nonzero(np.einsum("nk,nk->n", d, d) <= (3.0 * h) ** 2)) - 1


def step_bounds(h: float, c0: float, u, a, x, cfl: float) -> tuple:
    """:func:`time_step_limit` with what the driver's dt statistics read from the same
    pass: (dt, criterion, index, iu, umax, ia, amax, nb_u, nb_a), iu and ia the argmax of
    |u| and |a|, nb_u and nb_a their fluid neighbours within 3h (:func:`neighbour_count`;
    -1 with no particle)."""
    iu, umax, ia, amax = _extremes(u, a)
    nb_u = neighbour_count(x, iu, h) if iu >= 0 else -1
    nb_a = neighbour_count(x, ia, h) if ia >= 0 else -1
    return (*_rule(h, c0, cfl, iu, umax, ia, amax), iu, umax, ia, amax, nb_u, nb_a)
