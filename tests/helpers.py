"""Particle configurations shared by the tests."""
from __future__ import annotations

import numpy as np


def lattice(nx: int, ny: int, dx: float = 1.0, jitter: float = 0.0, seed: int = 0, origin=(0.0, 0.0)):
    """Square lattice of nx*ny points (spacing dx), each moved by up to ``jitter*dx`` (uniform)."""
    gx = origin[0] + (np.arange(nx) + 0.5) * dx
    gy = origin[1] + (np.arange(ny) + 0.5) * dx
    X, Y = np.meshgrid(gx, gy)
    x = np.column_stack([X.ravel(), Y.ravel()])
    if jitter:
        x = x + np.random.default_rng(seed).uniform(-jitter, jitter, x.shape) * dx
    return x


def random_fields(n: int, seed: int = 0, rho0: float = 1000.0, drho: float = 10.0, du: float = 1.0):
    """Velocities, densities around rho0 and masses with volumes ~1 for n particles."""
    rng = np.random.default_rng(seed)
    u = rng.normal(0.0, du, (n, 2))
    rho = rho0 + rng.uniform(-drho, drho, n)
    m = rho * rng.uniform(0.9, 1.1, n)
    return u, rho, m
