"""sph_fast.free_surface equals sph_ref.free_surface (issue 4 item 2, "fast equals ref").

lambda and normals agree to 1e-10: the two backends sum the same terms in a different
order (cell order vs index order) and the fast one uses a polynomial exp (1e-12
relative), so they differ by ~1e-12; flags must be identical (the reference's margins
make them robust to that). The fast neighbour search (thin cells, column windows,
padded rows) is checked on its own through matrix_M, where a lost or extra pair shows:
one pair at the edge of the support adds cw e^-9 V (3h)^2 ~ 4e-4 V/h^2 to M, 1e6 times
the 1e-10 tolerance.
"""
from __future__ import annotations

import numpy as np
import numba
from hypothesis import example, given, strategies as st

import sph_fast.free_surface as ffs
from sph_ref import free_surface as fs
from sph_ref.operators import matrix_M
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


def test_exp_m32_accuracy():
    """The vectorisable exp of the fast pair loop: exp(-32 u) to < 3e-12 relative over the
    support, u = r^2/(32 h^2) in [0, 9/32] (its error: the degree-7 interpolant's 3.5e-14,
    times 32 through the five squarings, 1.1e-12; 3e-12 leaves room for the rounding of
    the evaluation), small enough for lambda to agree with sph_ref to 1e-10."""
    from numba import njit

    @njit
    def many(u):
        out = np.empty_like(u)
        for k in range(u.size):
            out[k] = ffs.exp_m32(u[k])
        return out

    u = np.concatenate([np.linspace(0.0, 9.0 / 32.0, 200001), [1e-300, 4.5 / 32.0]])
    assert np.max(np.abs(many(u) / np.exp(-32.0 * u) - 1.0)) < 3e-12


def assert_M(x, V, h, boundary=None, nx=ffs.NX, ny=ffs.NY):
    np.testing.assert_allclose(ffs.matrix_M(x, V, h, boundary, nx, ny),
                               matrix_M(x, V, h, boundary), rtol=0, atol=1e-10)


@given(st.integers(0, 2**16), st.integers(1, 24), st.integers(1, 4), st.floats(0.3, 3.0),
       st.sampled_from([0.0, 0.5, 1.0]))
@example(0, 16, 1, 1.33, 0.0)
def test_matrix_at_support_edge(seed, nx, ny, h, lattice):
    """Sources within a few ulps of r = 3h from a target, in every direction, for any cell
    shape: the fast cut is bitwise sph_ref's (cells.r2_cut on the same rounded r^2) and
    the column windows never lose a pair. ``lattice`` puts the cloud on multiples of
    the cell width, so that particles sit on cell edges."""
    rng = np.random.default_rng(seed)
    p0 = rng.uniform(-5, 5, 2)
    th = rng.uniform(0, 2 * np.pi, 40)
    d = 3.0 * h * (1.0 + rng.choice([-4e-16, -2e-16, 0.0, 2e-16, 4e-16], 40))
    ring = p0 + d[:, None] * np.column_stack([np.cos(th), np.sin(th)])
    cloud = rng.uniform(-4 * h, 4 * h, (40, 2)) + p0
    if lattice:
        step = 3.0 * h / np.array([nx, ny]) * lattice
        cloud = p0 + np.round((cloud - p0) / step) * step
    x = np.vstack([p0, ring, cloud])
    V = rng.uniform(0.5, 1.5, len(x))
    assert_M(x, V, h, nx=nx, ny=ny)
    assert_M(x[:1], V[:1], h, boundary=(x[1:], V[1:]), nx=nx, ny=ny)


def test_matrix_tank_and_far_particle():
    """A tank with walls, and the same with one particle thrown 1e7 away (the cells grow
    so that the grid keeps O(N) cells): M still equal to sph_ref's everywhere."""
    x, V, xb, Vb = tank(width=12, jitter=0.1, seed=3)
    assert_M(x, V, H, boundary=(xb, Vb))
    xf = np.vstack([x, [[1e7, 3e6]]])
    Vf = np.append(V, 1.0)
    assert_M(xf, Vf, H, boundary=(xb, Vb))
    assert_same(fs.detect(xf, Vf, H, boundary=(xb, Vb)), ffs.detect(xf, Vf, H, boundary=(xb, Vb)))


def test_non_finite_particle():
    """A fluid particle at NaN (sph_ref refuses it) is nobody's neighbour: flagged as an
    isolated particle (lambda = 0, no normal, B = I), the others as without it."""
    x, V, xb, Vb = tank(width=8, jitter=0.05, seed=1)
    xn = np.vstack([x[:5], [[np.nan, 1.0]], x[5:]])
    Vn = np.insert(V, 5, 1.0)
    a = ffs.detect(x, V, H, boundary=(xb, Vb))
    b = ffs.detect(xn, Vn, H, boundary=(xb, Vb))
    keep = np.arange(len(xn)) != 5
    assert b.lam[5] == 0.0 and b.is_surface[5] and b.fallback[5] and not b.candidate[5]
    assert (b.normal[5] == 0.0).all()
    for f in ("lam", "normal", "is_surface", "candidate", "scan_normal", "fallback"):
        np.testing.assert_array_equal(getattr(b, f)[keep], getattr(a, f))


def test_thread_count_does_not_change_the_result():
    """A gather with private sums per particle: bitwise the same with 1 and 2 threads."""
    x, V, xb, Vb = tank(width=20, jitter=0.1, seed=5)
    old = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        a = ffs.detect(x, V, H, boundary=(xb, Vb))
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        b = ffs.detect(x, V, H, boundary=(xb, Vb))
    finally:
        numba.set_num_threads(old)
    for f in ("lam", "normal", "is_surface", "candidate", "scan_normal", "fallback"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
