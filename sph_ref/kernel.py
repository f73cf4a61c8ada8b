"""The compactly supported Gaussian kernel of the paper (eq. 1).

    W(r) = [exp(-(r/h)^2) - C0] / [pi h^2 (1 - C1)]   for r <= 3h, else 0
    C0 = exp(-9),  C1 = C0 (1 + 9)

Subtracting C0 makes W vanish continuously at the cut-off r = 3h; dividing by
(1 - C1) restores the unit integral over the disc of radius 3h:

    int_0^{3h} 2 pi r [exp(-(r/h)^2) - C0] dr = pi h^2 [1 - C0] - pi C0 (3h)^2
                                               = pi h^2 (1 - C0 (1 + 9)).

Conventions (docs/physics.md, kernel constants): r_ij = r_i - r_j and
grad_i W_ij = W'(r) r_ij / r, which points from i towards j because W' < 0.
"""
from __future__ import annotations

import numpy as np

#: support radius in units of h (the paper's delta)
SUPPORT = 3.0
C0 = float(np.exp(-SUPPORT**2))
C1 = C0 * (1.0 + SUPPORT**2)


def norm(h: float) -> float:
    """Normalisation 1 / (pi h^2 (1 - C1)) of eq. 1."""
    return 1.0 / (np.pi * h * h * (1.0 - C1))


def W(r, h: float):
    """Kernel value W(r) of eq. 1 for an array of distances r >= 0."""
    r = np.asarray(r, dtype=float)
    q2 = (r / h) ** 2
    w = (np.exp(-q2) - C0) * norm(h)
    return np.where(r <= SUPPORT * h, w, 0.0)


def dW_dr_over_r(r, h: float):
    """W'(r) / r for eq. 1: d/dr exp(-(r/h)^2) / r = -2 exp(-(r/h)^2) / h^2.

    Finite at r = 0 (the Gaussian is smooth there), zero beyond the support.
    """
    r = np.asarray(r, dtype=float)
    f = -2.0 * np.exp(-((r / h) ** 2)) / (h * h) * norm(h)
    return np.where(r <= SUPPORT * h, f, 0.0)


def grad_W(r_ij, h: float):
    """Gradient grad_i W_ij = W'(r) r_ij / r of eq. 1 for (N,2) vectors r_ij = r_i - r_j."""
    r_ij = np.asarray(r_ij, dtype=float)
    r = np.sqrt(np.einsum("...k,...k->...", r_ij, r_ij))
    return dW_dr_over_r(r, h)[..., None] * r_ij


def radial_integral(r, h: float):
    """int_0^r W(q) q dq of eq. 1 (r <= 3h): norm (h^2/2 (1 - exp(-r^2/h^2)) - C0 r^2 / 2),
    the radial part of the kernel's integral over a sector of the support."""
    return norm(h) * (0.5 * h * h * (1.0 - np.exp(-(r / h) ** 2)) - 0.5 * C0 * r * r)
