"""Eq. 4-5: conservation, the anti-clumping sign, invariances, the 1/r^2 guard."""
import dataclasses

import numpy as np
import pytest
from hypothesis import given, example, strategies as st

from sph_ref import kernel, scheme
from helpers import lattice, random_fields

PH = scheme.Physics(h=1.33, c0=20.0, L=10.0)


def _config(seed, jitter=0.3, n=10):
    x = lattice(n, n, 1.0, jitter, seed)
    u, rho, m = random_fields(len(x), seed)
    return x, u, rho, m


def _scale(m, du):
    # round-off bound: the sums add O(N * neighbours) terms of size |m du|
    return 1e-12 * np.abs(m[:, None] * du).sum() + 1e-300


@given(st.integers(0, 10**6), st.floats(0.0, 0.45), st.sampled_from(["mls", "renorm"]))
def test_linear_and_angular_momentum_conserved(seed, jitter, kind):
    # without walls and body force every force is pairwise antisymmetric and central
    x, u, rho, m = _config(seed, jitter)
    ph = dataclasses.replace(PH, grad_kind=kind)
    _, du, _, _ = scheme.rhs(x, u, rho, m, ph)
    F = m[:, None] * du
    assert np.abs(F.sum(0)).max() < _scale(m, du)
    torque = (x[:, 0] * F[:, 1] - x[:, 1] * F[:, 0]).sum()
    assert abs(torque) < _scale(m, du) * np.abs(x).max() * 10


@given(st.integers(0, 10**6), st.floats(0.0, 0.45), st.sampled_from(["mls", "renorm"]))
def test_diffusive_term_conserves_mass(seed, jitter, kind):
    # psi_ij is symmetric in (i, j) and grad W antisymmetric: sum_i V_i D_i = 0
    x, u, rho, m = _config(seed, jitter)
    ph = dataclasses.replace(PH, grad_kind=kind)
    d_on = scheme.rhs(x, u, rho, m, ph)[0]
    d_off = scheme.rhs(x, u, rho, m, dataclasses.replace(ph, xi=0.0))[0]
    VD = (m / rho) * (d_on - d_off)
    assert abs(VD.sum()) < 1e-12 * np.abs(VD).sum() * 10


@given(st.floats(0.05, 1.2))
def test_two_particles_pushed_together_separate(r):
    # two particles at rest at reference density: only the anti-clumping term acts; it must
    # push them apart (docs/physics.md, the scheme), and with pressure too when compressed
    x = np.array([[0.0, 0.0], [r, 0.0]])
    u = np.zeros((2, 2))
    for rho in (1000.0, 1010.0):
        rr = np.full(2, rho)
        _, du, _, _ = scheme.rhs(x, u, rr, rr.copy(), PH)
        assert du[0, 0] < 0 < du[1, 0]


def test_printed_plus_sign_of_F_would_attract():
    # The paper prints "+ chi h rho0 c0^2/L sum F_ij grad_i W_ij V_j". F > 0 and grad_i W_ij
    # points from i to j, so that sign accelerates i TOWARDS j: attraction. We evaluate the
    # printed expression directly from the kernel to show it.
    h, r = 1.0, 0.4
    rij = np.array([[-r, 0.0]])                    # particle j at +r from i
    F = scheme.F_clump(np.array([r]), h)[0]
    printed = +PH.chi * h * 1000 * PH.c0 ** 2 / PH.L * F * kernel.grad_W(rij, h)[0]
    assert F > 0 and printed[0] > 0                # +x: towards j, attraction
    # and the implemented term (minus sign) pushes i away from j
    x = np.array([[0.0, 0.0], [r, 0.0]])
    ph = dataclasses.replace(PH, h=h, alpha=0, xi=0, epsilon=0)
    _, du, _, _ = scheme.rhs(x, np.zeros((2, 2)), np.full(2, 1000.0), np.full(2, 1000.0), ph)
    assert du[0, 0] < 0


def test_coincident_particles_give_finite_derivatives():
    # the guard |r|^2 + 0.01 h^2 keeps psi, pi and F finite at r = 0 (F(0) = 1/0.01 = 100)
    x = np.array([[0.0, 0.0], [0.0, 0.0], [0.5, 0.0]])
    u = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 0.0]])
    rho = np.array([1000.0, 1005.0, 1000.0])
    out = scheme.rhs(x, u, rho, rho.copy(), PH)
    assert all(np.isfinite(a).all() for a in out[:3])
    assert scheme.F_clump(np.array([0.0]), 1.0)[0] == pytest.approx(100.0)   # 1/eta^2, eta^2 = 0.01 h^2


@given(st.integers(0, 10**6))
def test_permutation_invariance(seed):
    x, u, rho, m = _config(seed)
    perm = np.random.default_rng(seed).permutation(len(x))
    a = scheme.rhs(x, u, rho, m, PH)
    b = scheme.rhs(x[perm], u[perm], rho[perm], m[perm], PH)
    for k in range(3):
        assert np.allclose(b[k], a[k][perm], rtol=1e-10, atol=1e-10 * np.abs(a[k]).max())


@given(st.integers(0, 10**6), st.floats(-1e3, 1e3), st.floats(-1e3, 1e3))
def test_translation_invariance(seed, sx, sy):
    # shifting every position changes rounding of r_ij only: relative 1e-9 of the terms
    x, u, rho, m = _config(seed)
    a = scheme.rhs(x, u, rho, m, PH)
    b = scheme.rhs(x + [sx, sy], u, rho, m, PH)
    for k in range(3):
        assert np.allclose(b[k], a[k], rtol=1e-8, atol=1e-8 * np.abs(a[k]).max())


def test_zero_coefficients_skip_terms():
    # with alpha = xi = chi = epsilon = 0 only pressure and gravity remain: the plain
    # eq. 4 scheme (continuity, pressure gradient, Dr/Dt = u)
    x, u, rho, m = _config(3)
    ph = dataclasses.replace(PH, alpha=0, xi=0, chi=0, epsilon=0, g=(0.0, -9.81))
    drho, du, dx, _ = scheme.rhs(x, u, rho, m, ph)
    assert np.array_equal(dx, u)
    # eq. 5 with those terms off, transcribed over all N^2 pairs (no neighbour list):
    #   Drho_i/Dt = -rho_i sum_j (u_j - u_i).grad_i W_ij V_j
    #   Du_i/Dt   = -(1/rho_i) sum_j (p_i + p_j) grad_i W_ij V_j + g
    V, p = m / rho, scheme.eos(rho, ph.c0, ph.rho0)
    gW = kernel.grad_W((x[:, None, :] - x[None, :, :]).reshape(-1, 2), ph.h).reshape(len(x), len(x), 2)
    div = np.einsum("ijk,ijk,j->i", u[None, :, :] - u[:, None, :], gW, V)
    force = np.einsum("ij,ijk,j->ik", p[:, None] + p[None, :], gW, V)
    assert np.allclose(drho, -rho * div, rtol=1e-12, atol=1e-12 * np.abs(rho * div).max())
    du_direct = -force / rho[:, None] + np.array([0.0, -9.81])
    assert np.allclose(du, du_direct, rtol=1e-12, atol=1e-12 * np.abs(du_direct).max())
    full = scheme.rhs(x, u, rho, m, dataclasses.replace(PH, g=(0.0, -9.81)))
    assert not np.allclose(full[1], du)


def test_sparse_suction_clips_only_sparse_nodes():
    # a particle in tension above a wall (the paper's formula pulls it in): with
    # sparse_suction = False only the pairs with boundary particles marked sparse (their
    # node saw nothing but a droplet) are clipped; unmarked ones pull as in the paper
    from sph_ref.state import Boundary
    xb = np.column_stack([np.arange(-5, 6) * 0.5, np.full(11, -0.25)])
    rho_f = 995.0
    bnd = Boundary(x=xb, V=np.full(11, 0.25), normal=np.tile([0.0, -1.0], (11, 1)),
                   node=xb * [1, -1], d=np.full(11, 0.25), slip=np.ones(11, bool),
                   u_wall=np.zeros((11, 2)), u=np.zeros((11, 2)), rho=np.full(11, rho_f),
                   p=scheme.eos(np.full(11, rho_f), PH.c0, 1000.0), grad_rho=np.zeros((11, 2)))
    x, u, rho = np.array([[0.0, 0.3]]), np.zeros((1, 2)), np.array([rho_f])
    base = dataclasses.replace(PH, h=0.5, alpha=0, xi=0, chi=0, epsilon=0, g=(0.0, 0.0))
    off = dataclasses.replace(base, sparse_suction=False)
    paper = scheme.rhs(x, u, rho, rho * 0.25, base, dataclasses.replace(bnd, sparse=np.ones(11, bool)))[1]
    dense = scheme.rhs(x, u, rho, rho * 0.25, off, dataclasses.replace(bnd, sparse=np.zeros(11, bool)))[1]
    sparse = scheme.rhs(x, u, rho, rho * 0.25, off, dataclasses.replace(bnd, sparse=np.ones(11, bool)))[1]
    half = scheme.rhs(x, u, rho, rho * 0.25, off, dataclasses.replace(bnd, sparse=xb[:, 0] < 0))[1]
    assert paper[0, 1] < 0 and np.array_equal(paper, dense)   # marks alone change nothing
    assert sparse[0, 1] == 0.0 and np.all(sparse == 0.0)      # no pull from a clipped wall
    # the unclipped right half still pulls: down and towards +x
    assert paper[0, 1] < half[0, 1] < 0 and half[0, 0] > 0


def test_wall_clip_option_removes_suction_only():
    # one fluid particle at negative pressure above a row of boundary particles: the paper's
    # formula (wall_suction = True) pulls it towards the wall; the clip gives no pull; with
    # positive pressure both push it away identically
    from sph_ref.state import Boundary
    xb = np.column_stack([np.arange(-5, 6) * 0.5, np.full(11, -0.25)])
    for p_sign, pulls in ((-1, True), (+1, False)):
        rho_f = 1000.0 + p_sign * 5.0
        bnd = Boundary(x=xb, V=np.full(11, 0.25), normal=np.tile([0.0, -1.0], (11, 1)),
                       node=xb * [1, -1], d=np.full(11, 0.25), slip=np.ones(11, bool),
                       u_wall=np.zeros((11, 2)), u=np.zeros((11, 2)), rho=np.full(11, rho_f),
                       p=scheme.eos(np.full(11, rho_f), PH.c0, 1000.0), grad_rho=np.zeros((11, 2)))
        x, u, rho = np.array([[0.0, 0.3]]), np.zeros((1, 2)), np.array([rho_f])
        base = dataclasses.replace(PH, h=0.5, alpha=0, xi=0, chi=0, epsilon=0)
        plain = scheme.rhs(x, u, rho, rho * 0.25, base, bnd)[1]
        clip = scheme.rhs(x, u, rho, rho * 0.25, dataclasses.replace(base, wall_suction=False), bnd)[1]
        if pulls:
            assert plain[0, 1] < 0 and clip[0, 1] == 0.0
        else:
            assert plain[0, 1] > 0 and np.array_equal(plain, clip)
