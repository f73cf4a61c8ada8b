"""The weakly-compressible delta-SPH scheme of eq. 4-5.

    p_i      = c0^2 (rho_i - rho0)                                          (EOS, eq. 4)
    Drho_i/Dt = -rho_i sum_j (u_j - u_i).gradW V_j + xi h c0 sum_j psi_ij.gradW V_j
    Du_i/Dt   = -(1/rho_i) sum_j (p_i + p_j) gradW V_j + f
                + alpha h c0 (rho0/rho_i) sum_j pi_ij gradW V_j
                - chi h (rho0 c0^2 / (L rho_i)) sum_j F_ij gradW V_j
    Dr_i/Dt   = u_i + eps sum_j (u_j - u_i) W_ij V_j                        (XSPH)

    psi_ij = 2 (rho_j - rho_i) r_ji / |r_ij|^2 - (<grad rho>_i + <grad rho>_j)
    pi_ij  = (u_j - u_i).r_ji / |r_ij|^2
    F_ij   = (h^2 / |r_ij|^2) exp(-8 |r_ij|^2 / h^2)

with gradW = grad_i W_ij, which points from i towards j (DESIGN.md section 3).

**The sign of the anti-clumping term.** The paper prints ``+ chi h ...``. Since
F_ij > 0 and gradW points from i to j, a plus sign pushes i *towards* j: it
attracts, like a negative pressure, and makes clumping worse. The term must
repel, so it enters with a minus sign, exactly like the pressure term with a
positive pressure. ``tests/test_scheme.py`` proves it on two particles.

**The guard.** Every 1/|r_ij|^2 is evaluated as 1/(|r_ij|^2 + GUARD h^2) with
GUARD = 0.01 (eta^2 = 0.01 h^2, the usual choice of Monaghan's viscosity), so
coincident particles give finite terms. In F_ij the guard also bounds the
repulsion at r = 0 to 100 (instead of infinity).

**Walls that do not pull (an option, off by default).** With ``wall_suction = False`` a
pair of a fluid particle i and a boundary particle b uses max(p_i + p_b, 0) in the pressure
term. Mirroring copies the fluid pressure onto the wall, and a weakly-compressible fluid
reaches negative pressures near free surfaces and under overhangs (the 45-degree undercut
of the paper's obstacle: p_b = p~ + 2 d rho~ g.n < 0 there, since g.n < 0 under a
ceiling); a negative p_i + p_b pulls particles onto the first boundary layer, where they
stick. Measured on dam-break-obstacle (fast backend, default everything else): with the
paper's plain formula (the default, ``wall_suction = True``) the runs at H/dx = 8, 10, 12
stopped at t sqrt(g/H) = 6.9, 7.7, 7.4 with a particle 0.51 dx behind the undercut face;
with the clip H/dx = 12 ran to 8, but at H/dx = 20 the clip lets particles at the knife
edge expand to 0.48 rho0 by t sqrt(g/H) = 2.06 (the continuity equation still sees the
separating wall while the momentum equation no longer does), and it disturbs still water at
c0 = 200 sqrt(gH), so it is not the default. At the paper's H/dx = 33.5 the plain formula
stops at t sqrt(g/H) = 3.69 (an isolated splash droplet at negative pressure sucked through
the left wall) and the clip reaches 7.31 (a particle again 0.51 dx behind the undercut).

A term whose coefficient is zero is not computed at all.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import operators
from .kernel import W, grad_W
from .neighbors import Pairs, pairs

#: 1/|r|^2 -> 1/(|r|^2 + GUARD h^2) for coincident particles
GUARD = 0.01


@dataclass(frozen=True)
class Physics:
    """Coefficients of eq. 4-5 and the switches that decide which terms run.

    h: smoothing length (m); c0: sound speed (m/s); rho0: reference density;
    alpha, xi, chi, epsilon: the coefficients of eq. 5 (paper: 0.01, 0.1, 0.1, 0.25);
    L: characteristic length of the anti-clumping term (m); g: body force (m/s^2);
    grad_kind: "mls" (paper) or "renorm" density gradient inside psi;
    delta_boundary: whether boundary particles enter the delta term;
    wall_suction: whether a fluid-boundary pair may pull (True: the paper; see
    "Walls that do not pull");
    mirror_ambient: a boundary particle whose node lies beyond the free surface takes
    the ambient pressure (sph_ref.boundary.mirror; False: DESIGN's Shepard value);
    mirror_clip: a boundary particle whose node lies beyond the free surface never takes
    a pressure below the ambient one, p_b >= 0 (sph_ref.boundary.mirror; False: as it is).
    """

    h: float
    c0: float
    rho0: float = 1000.0
    alpha: float = 0.01
    xi: float = 0.1
    chi: float = 0.1
    epsilon: float = 0.25
    L: float = 1.0
    g: tuple = (0.0, 0.0)
    grad_kind: str = "mls"
    delta_boundary: bool = True
    wall_suction: bool = True
    mirror_ambient: bool = False
    mirror_clip: bool = False


def eos(rho, c0: float, rho0: float):
    """Linear equation of state of eq. 4: p = c0^2 (rho - rho0)."""
    return c0 * c0 * (np.asarray(rho, float) - rho0)


def eos_inverse(p, c0: float, rho0: float):
    """Inverse of eq. 4: rho = rho0 + p / c0^2."""
    return rho0 + np.asarray(p, float) / (c0 * c0)


def inv_r2(r, h: float):
    """Guarded 1/|r_ij|^2 of psi, pi and F (eq. 5): 1 / (|r|^2 + GUARD h^2)."""
    return 1.0 / (r * r + GUARD * h * h)


def psi(rho_i, rho_j, r_ij, r, grad_i, grad_j, h: float):
    """psi_ij of eq. 5: 2 (rho_j - rho_i) r_ji / |r_ij|^2 - (<grad rho>_i + <grad rho>_j)."""
    return (2.0 * (rho_j - rho_i) * inv_r2(r, h))[:, None] * (-r_ij) - (grad_i + grad_j)


def pi_visc(u_i, u_j, r_ij, r, h: float):
    """pi_ij of eq. 5: (u_j - u_i).r_ji / |r_ij|^2."""
    return np.einsum("pk,pk->p", u_j - u_i, -r_ij) * inv_r2(r, h)


def F_clump(r, h: float):
    """F_ij of eq. 5: (h^2/|r_ij|^2) exp(-8 |r_ij|^2 / h^2), guarded at r = 0."""
    return h * h * inv_r2(r, h) * np.exp(-8.0 * r * r / (h * h))


def splash_reset(rho, lam, rho0: float, lam_splash: float = 0.2):
    """Splash particles carry no tension (a driver stage, not in the paper; sph2d.run).

    A particle whose eq. 6 matrix over FLUID neighbours has min eigenvalue lam <= 0.2
    (DESIGN.md section 3's class "splashes, isolated particles" of eq. 6, here without the
    boundary particles, so that a droplet or a one-particle film on a wall counts too) and
    whose density is below rho0 gets rho = rho0, i.e. p = 0 (eq. 4), the ambient pressure
    a detached droplet must have. Without it a droplet torn off in tension keeps its
    negative pressure for ever (no neighbours, no delta-diffusion), and at a wall the
    mirrored p_b ~ p_i < 0 pulls it in. Bulk particles next to a wall (lam ~ 0.5 over
    fluid alone, a half-space) and compressed splash particles are never touched.
    Returns (new rho, number reset).
    """
    rho = np.asarray(rho, float)
    reset = (np.asarray(lam) <= lam_splash) & (rho < rho0)
    return np.where(reset, rho0, rho), int(reset.sum())


def rhs_pairs(P: Pairs, n: int, x, u, rho, p, V, phys: Physics, grad_rho=None,
              delta_mask=None):
    """Time derivatives of eq. 5 from a pair list over sources ``[fluid; boundary]``.

    ``x, u, rho, p, V`` are source arrays (fluid first, the n targets); pairs
    join target i < n to source j. ``grad_rho`` (sources, 2) is needed when
    xi > 0; ``delta_mask`` (pairs,) selects the pairs that enter the delta
    term. Returns (drho (n,), du (n,2), dx (n,2)).
    """
    h, c0, rho0 = phys.h, phys.c0, phys.rho0
    i, j = P.i, P.j
    gw = grad_W(P.rij, h) * V[j][:, None]            # grad_i W_ij V_j
    rho_i = rho[:n]

    # continuity, eq. 5 first line
    div = np.einsum("pk,pk->p", u[j] - u[i], gw)
    drho = -rho_i * operators.gather(P, div, n)
    if phys.xi != 0.0:
        d = np.einsum("pk,pk->p", psi(rho[i], rho[j], P.rij, P.r, grad_rho[i], grad_rho[j], h), gw)
        if delta_mask is not None:
            d = d * delta_mask
        drho = drho + phys.xi * h * c0 * operators.gather(P, d, n)

    # momentum, eq. 5 second line
    pp = p[i] + p[j]
    if not phys.wall_suction:  # optional: walls do not pull (module docstring)
        pp = np.where(j >= n, np.maximum(pp, 0.0), pp)
    acc = -operators.gather(P, pp[:, None] * gw, n) / rho_i[:, None]
    if phys.alpha != 0.0:
        visc = operators.gather(P, pi_visc(u[i], u[j], P.rij, P.r, h)[:, None] * gw, n)
        acc += phys.alpha * h * c0 * (rho0 / rho_i)[:, None] * visc
    if phys.chi != 0.0:
        clump = operators.gather(P, F_clump(P.r, h)[:, None] * gw, n)
        acc -= phys.chi * h * (rho0 * c0 * c0 / (phys.L * rho_i))[:, None] * clump
    acc += np.asarray(phys.g, float)[None, :]

    # XSPH, eq. 5 last line
    dx = u[:n].copy()
    if phys.epsilon != 0.0:
        wv = W(P.r, h) * V[j]
        dx += phys.epsilon * operators.gather(P, (u[j] - u[i]) * wv[:, None], n)
    return drho, acc, dx


def rhs(x, u, rho, m, phys: Physics, boundary=None, moments: bool = False):
    """Eq. 4-5 for fluid particles (x, u, rho, m) and optional mirrored boundary.

    ``boundary``: a :class:`sph_ref.state.Boundary` whose u, rho, p, grad_rho
    were set by mirroring, or None. The density gradient inside psi comes from
    :func:`sph_ref.operators.density_gradient_pairs` (phys.grad_kind) over fluid and
    boundary particles. Returns (drho, du, dx, info) where info counts the
    gradient fallbacks.

    ``moments=True``: info["moments"] = (M (N,2,2), gsum (N,2)), eq. 6's un-inverted
    M_i and eq. 7's sum_j grad_i W_ij V_j over the sources [fluid; boundary], from this
    call's pair list (the input of free-surface detection, section 3); None when xi = 0,
    as in sph_fast.scheme.rhs, whose density-gradient pass provides them.
    """
    x, u, rho, m = (np.asarray(a, float) for a in (x, u, rho, m))
    n = len(m)
    V = m / rho
    p = eos(rho, phys.c0, phys.rho0)
    info = {"grad_fallback": 0}
    if boundary is not None and boundary.n:
        xs = np.vstack([x, boundary.x])
        us = np.vstack([u, boundary.u])
        rs = np.concatenate([rho, boundary.rho])
        ps = np.concatenate([p, boundary.p])
        Vs = np.concatenate([V, boundary.V])
    else:
        boundary = None
        xs, us, rs, ps, Vs = x, u, rho, p, V
    P = fluid_pairs(x, phys.h, None if boundary is None else boundary.x)
    grad = mask = None
    if phys.xi != 0.0:
        g, bad = operators.density_gradient_pairs(P, rs, Vs, phys.h, n, phys.grad_kind)
        info["grad_fallback"] = int(bad.sum())
        grad = g if boundary is None else np.vstack([g, boundary.grad_rho])
        if boundary is not None and not phys.delta_boundary:
            mask = (P.j < n).astype(float)
    drho, du, dx = rhs_pairs(P, n, xs, us, rs, ps, Vs, phys, grad, mask)
    if moments:
        info["moments"] = None
        if phys.xi != 0.0:
            gsum = operators.gather(P, grad_W(P.rij, phys.h) * Vs[P.j][:, None], n)
            info["moments"] = (operators.renorm_matrix(P, Vs, phys.h, n), gsum)
    return drho, du, dx, info


def fluid_pairs(x, h: float, xb=None) -> Pairs:
    """Pairs from fluid targets to sources [fluid; boundary] (j >= N: boundary), no self pairs."""
    x = np.asarray(x, float)
    n = len(x)
    Pff = pairs(x, h)
    if xb is None or len(xb) == 0:
        return Pff
    Pfb = pairs(x, h, y=xb)
    cat = lambda a, b: np.concatenate([a, b])
    i = cat(Pff.i, Pfb.i)
    j = cat(Pff.j, Pfb.j + n)
    order = np.lexsort((j, i))
    return Pairs(i[order], j[order], cat(Pff.rij, Pfb.rij)[order], cat(Pff.r, Pfb.r)[order])
