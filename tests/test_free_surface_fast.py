"""sph_fast.free_surface equals sph_ref.free_surface (issue 4 item 2, "fast equals ref").

lambda and normals agree to 1e-10: the two backends sum the same terms in a different
order (cell order vs index order), so they differ by round-off (~1e-15 here); flags
must be identical (the reference's margins make them robust to that round-off).
"""
from __future__ import annotations

import numpy as np
from hypothesis import example, given, strategies as st

import sph_fast.free_surface as ffs
from sph_ref import free_surface as fs
from test_free_surface import DX, H, build, rotation, shape_args, tank


def assert_same(a, b):
    np.testing.assert_array_equal(a.is_surface, b.is_surface)
    np.testing.assert_array_equal(a.candidate, b.candidate)
    np.testing.assert_array_equal(a.fallback, b.fallback)
    np.testing.assert_allclose(b.lam, a.lam, rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.normal, a.normal, rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.scan_normal, a.scan_normal, rtol=0, atol=1e-10)


@given(shape_args, st.floats(0.0, 2 * np.pi), st.floats(0.5, 2.0))
@example(("square", 6.0, 0.0, (0.5, 0.5), 0.0, 0), 0.0, 1.0)
@example(("drop", 9.0, 0.4, (0.2, 0.9), 0.1, 7), np.pi / 4, 1.0)
def test_fast_equals_ref_shapes(args, theta, scale):
    """Shapes of tests/test_free_surface.py, rotated and scaled (h scales with dx)."""
    _, (x, V, *_) = build(args)
    x = (x @ rotation(theta).T) * scale
    V = V * scale**2
    assert_same(fs.detect(x, V, H * scale), ffs.detect(x, V, H * scale))


@given(st.sampled_from([0.0, 0.05, 0.1]), st.integers(0, 2**16), st.integers(4, 20))
@example(0.0, 0, 16)
def test_fast_equals_ref_with_boundary(jitter, seed, width):
    x, V, xb, Vb = tank(width=width, jitter=jitter, seed=seed)
    a = fs.detect(x, V, H, boundary=(xb, Vb))
    b = ffs.detect(x, V, H, boundary=(xb, Vb))
    assert_same(a, b)
    assert not b.is_surface[x[:, 1] < 7 * DX].any()     # wall and floor rows: not surface


@given(st.integers(1, 40), st.floats(0.5, 30.0), st.integers(0, 2**16))
@example(3, 0.5, 0)
def test_fast_equals_ref_random_clouds(n, size, seed):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, size, (n, 2))
    x[: n // 3] = x[0]
    V = rng.uniform(0.5, 1.5, n)
    b = ffs.detect(x, V, H)
    assert np.isfinite(b.lam).all() and np.isfinite(b.normal).all()
    assert_same(fs.detect(x, V, H), b)


def test_fast_degenerate():
    for x in (np.zeros((0, 2)), np.zeros((1, 2)), np.zeros((3, 2)),
              np.column_stack([np.arange(10.0), np.zeros(10)])):
        V = np.ones(len(x))
        assert_same(fs.detect(x, V, H), ffs.detect(x, V, H))


def test_exp_neg_lo_accuracy():
    """The vectorisable exp of the fast pair loop: < 1e-11 relative over t = r^2/h^2 in
    [0, 10] (its error bound: Taylor remainder 3e-14 doubled by each of 8 squarings),
    small enough for lambda and the normals to agree with sph_ref to 1e-10."""
    from numba import njit

    @njit
    def many(t):
        out = np.empty_like(t)
        for k in range(t.size):
            out[k] = ffs.exp_neg_lo(t[k])
        return out

    t = np.concatenate([np.linspace(0.0, 10.0, 100001), [1e-300, 4.5]])
    assert np.max(np.abs(many(t) / np.exp(-t) - 1.0)) < 1e-11
