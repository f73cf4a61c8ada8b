"""Numba twin of :mod:`sph_ref.kernel`: the Gaussian kernel of eq. 1.

    W(r) = [exp(-(r/h)^2) - C0] / [pi h^2 (1 - C1)]   for r <= 3h, else 0

The public functions ``W(r, h)`` and ``grad_W(r_ij, h)`` have the signatures of
sph_ref's. Inside other njit code the pair loops call :func:`wf`, which returns
W and W'(r)/r from one exp(-(r/h)^2), evaluated from |r|^2 without a sqrt, or one of
two vectorisable polynomial exponentials: :func:`exp_neg` (exp(-t) on [0, 10], the
right-hand side's loops) and :func:`exp_m32` (exp(-r^2/h^2) inside the support only,
cheaper, the free-surface detection's step-1 loop).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from sph_ref.kernel import C0, C1, SUPPORT


@njit(cache=True, inline="always")
def norm(h):
    """Normalisation 1 / (pi h^2 (1 - C1)) of eq. 1."""
    return 1.0 / (np.pi * h * h * (1.0 - C1))


@njit(cache=True, inline="always")
def wf(r2, inv_h2, nrm):
    """Eq. 1 at |r|^2 = r2 inside the support: (W, W'(r)/r, e) with e = exp(-r2/h^2).

    W = (e - C0) nrm and W'/r = -2 e nrm / h^2 (so grad_i W_ij = (W'/r) r_ij).
    The caller has already cut r <= 3h (sph_fast.cells.in_support).
    """
    e = np.exp(-r2 * inv_h2)
    return (e - C0) * nrm, -2.0 * e * inv_h2 * nrm, e


@njit(cache=True)
def _W_flat(r, h):
    out = np.empty(r.shape[0])
    nrm = norm(h)
    R = SUPPORT * h
    for k in range(r.shape[0]):
        q = r[k] / h
        out[k] = (np.exp(-(q * q)) - C0) * nrm if r[k] <= R else 0.0
    return out


@njit(cache=True)
def _gradW_flat(rij, h):
    out = np.empty_like(rij)
    nrm = norm(h)
    R = SUPPORT * h
    for k in range(rij.shape[0]):
        a = rij[k, 0]
        b = rij[k, 1]
        r = np.sqrt(a * a + b * b)
        f = 0.0
        if r <= R:
            q = r / h
            f = -2.0 * np.exp(-(q * q)) / (h * h) * nrm
        out[k, 0] = f * a
        out[k, 1] = f * b
    return out


def W(r, h: float):
    """Kernel value W(r) of eq. 1 for an array of distances r >= 0 (any shape)."""
    r = np.asarray(r, dtype=float)
    return _W_flat(np.ascontiguousarray(r.reshape(-1)), float(h)).reshape(r.shape)


def grad_W(r_ij, h: float):
    """Gradient grad_i W_ij = W'(r) r_ij / r of eq. 1 for (...,2) vectors r_ij = r_i - r_j."""
    r_ij = np.asarray(r_ij, dtype=float)
    flat = np.ascontiguousarray(r_ij.reshape(-1, 2))
    return _gradW_flat(flat, float(h)).reshape(r_ij.shape)


#: fastmath flags of the hot loops: reassociation (vector partial sums) and FMA
#: contraction; no nnan/ninf, so NaN still propagates to the driver's checks.
FASTMATH = {"reassoc", "contract", "nsz", "arcp"}


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def exp_neg(t):
    """exp(-t) for 0 <= t <= 10 without a libm call (vectorisable), for eq. 1 in hot loops.

    exp(-t) = [exp(-t/64)]^64: Taylor polynomial of degree 10 at u = -t/64
    (|u| <= 0.16, truncation < 1e-17), then six squarings. Relative error
    <= 1e-14 on [0, 9] (measured against np.exp on 2e5 points; each squaring
    doubles the relative error of the polynomial, 64 x 1.1e-16 ~ 7e-15).
    """
    u = t * (-1.0 / 64.0)
    y = 1.0 + u * (1.0 + u * (1.0 / 2 + u * (1.0 / 6 + u * (1.0 / 24 + u * (
        1.0 / 120 + u * (1.0 / 720 + u * (1.0 / 5040 + u * (1.0 / 40320 + u * (
            1.0 / 362880 + u * (1.0 / 3628800))))))))))
    y = y * y
    y = y * y
    y = y * y
    y = y * y
    y = y * y
    y = y * y
    return y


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
