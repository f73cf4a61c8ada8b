"""Eq. 1: the Gaussian kernel's normalisation, support and gradient."""
import numpy as np
from hypothesis import example, given, strategies as st
from scipy.integrate import quad

from sph_ref import kernel, operators
from helpers import lattice


@given(st.floats(0.05, 20.0))
def test_kernel_integrates_to_one(h):
    # int_0^{3h} 2 pi r W(r) dr = 1; quad is accurate to ~1e-12 on this smooth integrand
    val, err = quad(lambda r: 2 * np.pi * r * kernel.W(r, h), 0, 3 * h, epsabs=1e-13, epsrel=1e-12)
    assert abs(val - 1.0) < 1e-9


def test_kernel_vanishes_at_and_beyond_support():
    h = 0.7
    assert abs(float(kernel.W(3 * h, h))) < 1e-15          # continuous at the cut-off (C0 shift)
    assert float(kernel.W(3 * h * (1 + 1e-9), h)) == 0.0
    assert np.all(kernel.W(np.linspace(0, 3 * h, 50), h) >= 0)
    assert np.all(np.diff(kernel.W(np.linspace(0, 3 * h, 50), h)) < 0)  # decreasing


@given(st.floats(1.0, 2.0), st.floats(0.0, 0.3), st.integers(0, 1000))
@example(1.954963114855645, 0.08776432229459309, 367)   # the worst of a 3 000-case scan
def test_lattice_unity(h_dx, jitter, seed):
    # sum_j W(x - x_j) dx^2 at interior points of a (jittered) lattice: the midpoint rule of a
    # smooth integrand. Regular lattice: error ~ exp(-(pi h/dx)^2), below 1e-3 for h/dx >= 1.
    # Jitter: moving particles by delta changes the sum by ~ grad W . delta dx^2, a random sum
    # whose spread scales as jitter (dx/h)^2. A seeded scan of 3 000 configurations (2026-12-12)
    # found at most 1.52 jitter (dx/h)^2 (the @example; an earlier 180-case scan said 1.16),
    # so 2 jitter (dx/h)^2 bounds it with 30 % margin.
    dx = 1.0
    x = lattice(30, 30, dx, jitter, seed)
    pts = np.random.default_rng(seed).uniform(12, 18, (20, 2))
    s = operators.sum_W(pts, x, np.full(len(x), dx * dx), h_dx * dx)
    tol = 2e-3 + 2.0 * jitter / h_dx**2
    assert np.all(np.abs(s - 1.0) < tol)


@given(st.floats(0.1, 5.0), st.lists(st.floats(-10, 10), min_size=2, max_size=2))
def test_grad_antisymmetric_and_matches_derivative(h, v):
    r = np.array([v])
    g = kernel.grad_W(r, h)
    assert np.allclose(kernel.grad_W(-r, h), -g, atol=0, rtol=0)
    # against a central finite difference of W along each axis
    eps = 1e-6 * h
    for k in range(2):
        e = np.zeros(2); e[k] = eps
        fd = (kernel.W(np.linalg.norm(r + e), h) - kernel.W(np.linalg.norm(r - e), h)) / (2 * eps)
        scale = kernel.norm(h) / h
        assert abs(g[0, k] - fd) < 1e-6 * scale


def test_grad_points_from_i_to_j():
    # r_ij = r_i - r_j = (+1, 0): j lies at -x from i, the gradient must point to -x
    g = kernel.grad_W(np.array([[1.0, 0.0]]), 1.0)
    assert g[0, 0] < 0 and g[0, 1] == 0


def test_radial_integral_is_the_kernel_moment():
    """kernel.radial_integral(r) = int_0^r W(q) q dq: against adaptive quadrature (accurate
    to ~1e-13 on this smooth integrand), and 2 pi times it at the cut-off 3h is the unit
    integral of eq. 1."""
    from sph_ref.kernel import SUPPORT, W, radial_integral
    h = 0.37
    for r in np.linspace(0.0, SUPPORT * h, 7):
        ref, _ = quad(lambda q: float(W(q, h)) * q, 0.0, r, epsabs=1e-14, epsrel=1e-13)
        assert abs(radial_integral(r, h) - ref) < 1e-11
    assert abs(2 * np.pi * radial_integral(SUPPORT * h, h) - 1.0) < 1e-14
