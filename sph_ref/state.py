"""Particle containers shared by both backends, and the source stacking.

``Fluid`` holds the evolved fields of the fluid particles. ``Boundary`` holds
the fixed boundary particles of the paper's section 4 (built by
:mod:`sph_ref.boundary`) and the fields they receive at every stage by
mirroring (``u, rho, p, grad_rho``). Every SPH sum runs over the sources
[fluid; boundary] stacked by :func:`sources`.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np


@dataclass
class Fluid:
    """Fluid particles: positions x (N,2), velocities u (N,2), density rho (N,), mass m (N,)."""

    x: np.ndarray
    u: np.ndarray
    rho: np.ndarray
    m: np.ndarray

    @property
    def V(self) -> np.ndarray:
        """Volumes V_i = m_i / rho_i (the V_j of every sum of eq. 1-7)."""
        return self.m / self.rho

    @property
    def n(self) -> int:
        return len(self.m)

    def copy(self) -> "Fluid":
        return Fluid(self.x.copy(), self.u.copy(), self.rho.copy(), self.m.copy())


def _empty2():
    return np.zeros((0, 2))


def _empty1():
    return np.zeros(0)


@dataclass
class Boundary:
    """Fixed boundary particles (four layers outside the fluid, paper section 4).

    Geometry (fixed): x (M,2), V (M,) the particle's cell area (ds^2 on a straight
    wall; corner fills and curved walls differ, sph_ref.boundary), normal (M,2) out of
    the fluid, node (M,2) interpolation node inside the fluid (the mirror image
    2 r_s - r_b, except in acute-corner fills and where that image fell on the solid
    side and was pulled back along its ray, sph_ref.boundary), d (M,) distance
    of the particle from the wall, slip (M,) True for free slip, u_wall (M,2).
    Mirrored fields (each stage): u, rho, p, grad_rho, and sparse (M,) True where the
    node's fit fell back to Shepard with a fluid kernel sum below
    sph_ref.boundary.AMBIENT_GAMMA (the node sees only a droplet; empty: none).
    """

    x: np.ndarray = field(default_factory=_empty2)
    V: np.ndarray = field(default_factory=_empty1)
    normal: np.ndarray = field(default_factory=_empty2)
    node: np.ndarray = field(default_factory=_empty2)
    d: np.ndarray = field(default_factory=_empty1)
    slip: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    u_wall: np.ndarray = field(default_factory=_empty2)
    u: np.ndarray = field(default_factory=_empty2)
    rho: np.ndarray = field(default_factory=_empty1)
    p: np.ndarray = field(default_factory=_empty1)
    grad_rho: np.ndarray = field(default_factory=_empty2)
    sparse: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))

    @property
    def n(self) -> int:
        return len(self.V)

    def with_fields(self, u, rho, p, grad_rho, sparse=None) -> "Boundary":
        if sparse is None:
            sparse = np.zeros(len(self.V), dtype=bool)
        return replace(self, u=u, rho=rho, p=p, grad_rho=grad_rho, sparse=sparse)

    def no_pull(self, phys) -> np.ndarray:
        """(M,) bool: the boundary particles whose pairs are clipped at p_i + p_b >= 0
        (all with ``wall_suction = False``; the sparse ones with ``sparse_suction =
        False``; none in the paper's scheme)."""
        if not phys.wall_suction:
            return np.ones(self.n, dtype=bool)
        if phys.sparse_suction or len(self.sparse) != self.n:
            return np.zeros(self.n, dtype=bool)
        return np.asarray(self.sparse, dtype=bool)


@dataclass
class Particles:
    """What ``Scene.particles()`` returns: the fluid and the boundary particles."""

    fluid: Fluid
    boundary: Boundary


def sources(fluid, boundary=None):
    """The source arrays [fluid; boundary] of every SPH sum: each fluid array (N, ...) with
    its boundary twin (M, ...) stacked below it, so that source j >= N is boundary
    particle j - N.

    ``fluid``: a tuple of arrays; ``boundary``: None or a tuple of as many arrays (extra
    ones are ignored). Returns a tuple of float64 arrays; the fluid arrays themselves when
    there is no boundary particle.
    """
    fluid = tuple(np.asarray(a, dtype=float) for a in fluid)
    if boundary is None or len(boundary[0]) == 0:
        return fluid
    return tuple(np.concatenate([a, np.asarray(b, dtype=float).reshape((-1,) + a.shape[1:])])
                 for a, b in zip(fluid, boundary))
