"""Eq. 3 (difference gradient), eq. 6 (renormalisation) and MLS exactness."""
import numpy as np
from hypothesis import given, example, strategies as st

from sph_ref import neighbors, operators
from helpers import lattice

coef = st.floats(-100, 100, allow_nan=False)


@given(st.floats(0.0, 0.45), st.integers(0, 10**6), st.floats(-1e3, 1e3), st.floats(1.0, 2.0))
def test_null_gradient_of_constants(jitter, seed, c, h_dx):
    # eq. 3 sums (f_j - f_i) = 0 exactly for a constant: the result is exactly zero
    x = lattice(12, 12, 1.0, jitter, seed)
    V = np.random.default_rng(seed).uniform(0.5, 1.5, len(x))
    P = neighbors.pairs(x, h_dx)
    f = np.full(len(x), c)
    assert np.all(operators.gradient(P, f, f, V, h_dx, len(x)) == 0.0)


@given(st.floats(0.0, 0.45), st.integers(0, 10**6), coef, coef, coef)
def test_renormalised_and_mls_gradients_exact_for_linear_fields(jitter, seed, a, b, c):
    # both corrections reproduce a linear field's gradient to round-off (relative 1e-9 covers
    # the condition number of M and of the MLS moment matrix on jittered lattices)
    h = 1.33
    x = lattice(12, 12, 1.0, jitter, seed)
    V = np.random.default_rng(seed + 1).uniform(0.7, 1.3, len(x))
    f = a + b * x[:, 0] + c * x[:, 1]
    exact = np.array([b, c])
    scale = 1e-9 * (abs(a) + abs(b) + abs(c) + 1) * 12
    g, bad = operators.density_gradient(x, f, V, h, kind="renorm")
    assert not bad.any()
    assert np.abs(g - exact).max() < scale
    g, bad = operators.density_gradient(x, f, V, h, kind="mls")
    assert not bad.any()
    assert np.abs(g - exact).max() < scale
    val, grad, bad = operators.mls_interpolate(x[:5] + 0.3, x, f, V, h)
    assert np.abs(val - (a + b * (x[:5, 0] + 0.3) + c * (x[:5, 1] + 0.3))).max() < scale


def test_matrix_on_lattice_and_surface_eigenvalues():
    # M ~ I in the bulk; half-space rows: lambda ~ 0.50, 0.77, 0.97 (docs/physics.md), the
    # values follow from integrals of the Gaussian over a half plane, not from this code
    x = lattice(30, 15, 1.0)
    V = np.ones(len(x))
    M = operators.matrix_M(x, V, 1.33)
    lam = np.linalg.eigvalsh(M).min(axis=1)
    top = x[:, 1].max()
    mid = np.abs(x[:, 0] - 15) < 5
    for row, expect in ((0, 0.50), (1, 0.77), (2, 0.97)):
        sel = mid & np.isclose(x[:, 1], top - row)
        assert np.allclose(lam[sel], expect, atol=0.01)


def test_guarded_inverse_falls_back_for_isolated_particles():
    x = np.array([[0.0, 0.0], [100.0, 0.0], [100.5, 0.0]])
    M = operators.matrix_M(x, np.ones(3), 1.0)
    B, bad = operators.guarded_inverse(M)
    assert bad.all() and np.allclose(B, np.eye(2)) and np.isfinite(B).all()


def test_mls_fallback_is_shepard_and_dry_is_zero():
    x = np.array([[0.0, 0.0], [0.2, 0.0]])  # collinear: singular moment matrix
    f = np.array([2.0, 4.0])
    val, grad, bad = operators.mls_interpolate(np.array([[0.1, 0.0], [50.0, 50.0]]), x, f, np.ones(2), 1.0)
    assert bad.all()
    assert abs(val[0] - 3.0) < 1e-12      # equal weights by symmetry: the mean
    assert val[1] == 0.0 and np.all(grad == 0)


def test_operators_with_no_pairs_at_all():
    # a single isolated particle: every sum is empty; results are zeros of the right shape
    # and dtype (np.bincount returns integers for empty input unless told otherwise)
    x = np.array([[0.0, 0.0]])
    P = neighbors.pairs(x, 1.0)
    assert len(P) == 0
    M = operators.renorm_matrix(P, np.ones(1), 1.0, 1)
    assert M.shape == (1, 2, 2) and M.dtype == float and not M.any()
    val, grad, bad = operators.mls_fit(P, np.array([3.0]), np.ones(1), 1.0, 1,
                                       self_f=np.array([3.0]), self_V=np.ones(1))
    assert bad.all() and val[0] == 3.0 and not grad.any()


def test_sources_stacks_fluid_over_boundary():
    """state.sources: fluid rows first, boundary rows after, field by field; the fluid arrays
    themselves without a boundary (no copy), extra boundary fields ignored."""
    from sph_ref.state import sources
    x, V = np.arange(6.0).reshape(3, 2), np.array([1.0, 2.0, 3.0])
    xb, Vb, rb = np.array([[9.0, 8.0]]), np.array([7.0]), np.array([5.0])
    xs, Vs = sources((x, V), (xb, Vb, rb))
    assert xs.shape == (4, 2) and np.array_equal(xs[:3], x) and np.array_equal(xs[3], xb[0])
    assert np.array_equal(Vs, [1.0, 2.0, 3.0, 7.0])
    a, b = sources((x, V), None)
    assert a is x and b is V
    a, b = sources((x, V), (np.zeros((0, 2)), np.zeros(0)))
    assert a is x and b is V
    # a flat boundary coordinate list is reshaped like the fluid's
    assert sources((x,), (np.array([1.0, 2.0]),))[0].shape == (4, 2)
