"""Conservation on the fast backend (the properties tests/test_scheme.py checks on sph_ref).

Without walls and body force, eq. 5 is a sum of pairwise terms
V_i V_j X_ij grad_i W_ij with X_ij symmetric (p_i + p_j, pi_ij, F_ij) and
grad_i W_ij = -grad_j W_ji parallel to r_ij, so

    sum_i m_i du_i = 0,   sum_i r_i x m_i du_i = 0,

and the diffusive term D_i = xi h c0 sum_j psi_ij.grad_i W_ij V_j has psi_ij = psi_ji,
so sum_i V_i D_i = 0. In floating point each identity holds to round-off of the
sums. The two members of a pair use bitwise the same exp (|r_ij|^2 is
symmetric) and the same symmetric factor, so what remains is the rounding of
the per-particle sums and of the factors m_i / rho_i: |sum| <= k eps sum_i m_i S_i
with S_i the sum of |terms| of particle i and k of the order of the neighbour
count (~50). We allow 1e-13 sum_i m_i S_i (~ 450 eps: k times a margin of ~10; measured
errors are ~1e-17, a genuinely non-conservative term gives ~1e-3).
"""
import numpy as np
from hypothesis import example, given, settings, strategies as st

import sph_fast.scheme as fs
import sph_ref.kernel as rk
import sph_ref.operators as ro
import sph_ref.scheme as rsch
from sph_ref.scheme import Physics

TOL = 1e-13


def cloud(seed, nx, ny, jitter, h_dx, n_dup, clump):
    rng = np.random.default_rng(seed)
    dx = 0.01
    g = np.stack(np.meshgrid(np.arange(nx), np.arange(ny)), -1).reshape(-1, 2) * dx
    x = g + rng.uniform(-jitter, jitter, g.shape) * dx
    if clump:
        x = np.vstack([x, x.mean(0) + rng.normal(0, 0.2 * dx, (8, 2))])
    if n_dup:
        x = np.vstack([x, x[rng.choice(len(x), n_dup, replace=False)]])
    n = len(x)
    rho = 1000.0 * (1 + 0.01 * rng.standard_normal(n))
    m = rho * dx * dx * rng.uniform(0.8, 1.2, n)
    u = rng.normal(0, 1, (n, 2))
    return x, u, rho, m, h_dx * dx


def abs_scales(x, u, rho, m, phys):
    """Per-particle sums of |terms| of the momentum and diffusive sums (sph_ref pairs)."""
    n, h = len(m), phys.h
    V = m / rho
    p = rsch.eos(rho, phys.c0, phys.rho0)
    P = rsch.fluid_pairs(x, h)
    i, j = P.i, P.j
    gw = np.linalg.norm(rk.grad_W(P.rij, h), axis=1) * V[j]
    ir2 = rsch.inv_r2(P.r, h)
    du = np.linalg.norm(u[j] - u[i], axis=1)
    s_u = (ro.gather(P, (np.abs(p[i]) + np.abs(p[j])) * gw, n) / rho
           + phys.alpha * h * phys.c0 * phys.rho0 / rho * ro.gather(P, du * P.r * ir2 * gw, n)
           + phys.chi * h * phys.rho0 * phys.c0 ** 2 / (phys.L * rho) * ro.gather(P, rsch.F_clump(P.r, h) * gw, n))
    g, _ = ro.density_gradient(x, rho, V, h, phys.grad_kind)
    gabs = np.linalg.norm(g, axis=1)
    s_d = phys.xi * h * phys.c0 * ro.gather(P, (2 * np.abs(rho[j] - rho[i]) * P.r * ir2 + gabs[i] + gabs[j]) * gw, n)
    s_c = rho * ro.gather(P, du * gw, n)
    return s_u, s_d, s_c


@settings(deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(3, 12), st.integers(2, 10), st.floats(0.0, 0.5),
       st.floats(1.0, 2.0), st.integers(0, 3), st.booleans(),
       st.sampled_from(["mls", "renorm"]), st.floats(1.0, 100.0))
@example(0, 6, 6, 0.0, 1.33, 0, False, "mls", 20.0)
@example(1, 5, 5, 0.4, 1.33, 3, True, "renorm", 50.0)
def test_fast_conserves_momentum_angular_momentum_and_volume_weighted_diffusion(
        seed, nx, ny, jitter, h_dx, n_dup, clump, kind, c0):
    x, u, rho, m, h = cloud(seed, nx, ny, jitter, h_dx, n_dup, clump)
    phys = Physics(h=h, c0=c0, L=0.1, g=(0.0, 0.0), grad_kind=kind)
    drho, du, dx, _ = fs.rhs(x, u, rho, m, phys)
    s_u, s_d, s_c = abs_scales(x, u, rho, m, phys)

    mom = (m[:, None] * du).sum(0)
    assert np.all(np.abs(mom) <= TOL * (m * s_u).sum())

    xc = x - x.mean(0)  # about the centroid: the identity is origin-free, round-off is not
    ang = (xc[:, 0] * m * du[:, 1] - xc[:, 1] * m * du[:, 0]).sum()
    assert abs(ang) <= TOL * (np.linalg.norm(xc, axis=1) * m * s_u).sum()

    # D alone: the continuity part is the same loop with the same sums when xi = 0
    drho0 = fs.rhs(x, u, rho, m, Physics(h=h, c0=c0, L=0.1, g=(0.0, 0.0), grad_kind=kind, xi=0.0))[0]
    V = m / rho
    D = drho - drho0
    assert abs((V * D).sum()) <= TOL * (V * (s_d + s_c)).sum()
    # and D is not trivially zero here (the test could fail)
    assert np.abs(D).max() > 1e3 * TOL * np.abs(s_d).max()
