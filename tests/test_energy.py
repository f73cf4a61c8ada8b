"""The energy budget (sph2d.run energy.csv; elastic energy of sph_ref.scheme.elastic_energy).

With alpha = xi = chi = eps = 0 the pair terms of eq. 5 conserve kinetic + elastic energy
(e(rho) = c0^2 (ln(rho/rho0) + rho0/rho - 1), de/dt = p/rho^2 Drho/Dt) and, with walls,
kinetic + potential + elastic - (the walls' work): what is left is RK4's error. RK4's
energy error on oscillations is O(dt^4) per unit time at worst (O(dt^5) for its leading
amplitude error, |R(i w dt)|^2 = 1 - (w dt)^6 / 72 per step): halving dt divides it by 16
to 32, which the tests check. With dissipation on, "dissipated" must not go below minus
that time-integration error.
"""
import numba
import numpy as np
import pytest
from hypothesis import example, given, settings, strategies as st

import sph_fast.scheme as fs
from sph2d import output, run, scene
from sph_ref.scheme import elastic_energy, energies

OFF = {"physics.alpha": 0.0, "physics.xi": 0.0, "physics.chi": 0.0, "physics.epsilon": 0.0}


def test_elastic_energy_is_the_integral_of_p_over_rho2():
    """e(rho) = int_rho0^rho c0^2 (r - rho0) / r^2 dr, by quadrature; e >= 0, e(rho0) = 0."""
    c0, rho0 = 20.0, 1000.0
    for rho in (950.0, 1000.0, 1080.0):
        r = np.linspace(rho0, rho, 20001)
        f = c0**2 * (r - rho0) / r**2
        quad = float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(r)))
        assert elastic_energy([rho], [2.0], c0, rho0) == pytest.approx(2.0 * quad, rel=1e-7, abs=1e-12)
        assert elastic_energy([rho], [1.0], c0, rho0) >= 0.0


def drop_drift(cfl):
    sc = scene.load("elliptic-drop", H_dx=10, overrides={**OFF, "time.cfl": cfl})
    e = run.simulate(sc, backend="fast", t_end=0.004, threads=1).energy
    tot = e["kinetic"] + e["elastic"]
    assert np.all(e["W_walls"] == 0.0) and np.all(e["potential"] == 0.0)   # no walls, g = 0
    return np.abs(tot - tot[0]).max(), tot[0]


@settings(deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(0, 3000), st.floats(1e-4, 0.05))
@example(0, 0, 0.01)          # no particle: three zeros
def test_energies_twin(seed, n, spread):
    """sph_fast's energies (one pass, NCHUNK chunks) give sph_ref's three sums to the
    round-off of summing n terms in another order, (n + 4) eps sum |term|, plus an ulp of
    each log (the elastic term -ln q + q - 1 cancels to ~(q-1)^2/2, so its scale is
    |ln q| + q + 1, not the term); and the same numbers on 1 and 2 threads, bitwise."""
    rng = np.random.default_rng(seed)
    x, u = rng.uniform(-2, 5, (n, 2)), rng.normal(0, 3, (n, 2))
    rho, m = 1000 * (1 + rng.uniform(-spread, spread, n)), rng.uniform(0.1, 1, n)
    g, level, c0 = np.array([0.3, -9.81]), 4.0, 40.0
    ref = energies(x, u, rho, m, g, level, c0, 1000.0)
    nt = numba.get_num_threads()
    try:
        got = []
        for t in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            numba.set_num_threads(t)
            got.append(fs.energies(x, u, rho, m, g, level, c0, 1000.0))
    finally:
        numba.set_num_threads(nt)
    assert got[0] == got[1]
    q = 1000.0 / rho
    scale = [0.5 * np.sum(m * (u * u).sum(1)), np.sum(m * np.abs(level - x @ g)),
             c0 * c0 * np.sum(m * (np.abs(np.log(q)) + q + 1.0))]
    for r, f, s in zip(ref, got[0], scale):
        assert abs(f - r) <= (n + 4) * np.finfo(float).eps * s, (r, f, s)
    if n == 0:
        assert ref == got[0] == (0.0, 0.0, 0.0)


def test_drop_conserves_energy_to_rk4_order():
    """Elliptic drop, no dissipative term: the drift of kinetic + elastic energy falls by
    16..45 when dt halves (order 4 to 5.5), and is small (< 1e-6 of the energy at cfl 0.25)."""
    d1, e0 = drop_drift(0.5)
    d2, _ = drop_drift(0.25)
    assert 16 * 0.75 <= d1 / d2 <= 45
    assert d2 < 1e-6 * e0


def dam_break(cfl, overrides, t_nd=0.3):
    sc = scene.load("dam-break", H_dx=10, overrides={"time.cfl": cfl, **overrides})
    return run.simulate(sc, backend="fast", t_end=t_nd * sc.t_ref, threads=1).energy


def test_dam_break_budget_closes_without_dissipation():
    """With walls: kinetic + potential + elastic - W_walls is conserved to RK4's error
    (the walls' work counts their pairs' work on the momentum AND on the elastic energy;
    without the latter the budget misses by the work that compresses the fluid at the wall)."""
    a, b = dam_break(1.0, OFF), dam_break(0.5, OFF)
    e1, e2 = np.abs(a["dissipated"]).max(), np.abs(b["dissipated"]).max()
    assert 16 * 0.75 <= e1 / e2 <= 45
    assert e2 < 1e-3 * abs(b["W_walls_u"]).max()
    # W_walls_u alone would not close it
    assert abs(a["W_walls"][-1] - a["W_walls_u"][-1]) > 100 * e1


def test_dam_break_never_gains_energy():
    """The paper's dissipative terms (viscosity, delta term, XSPH) on, anti-clumping off:
    E_mech(t) - E_mech(0) - W_walls(t) <= the time-integration error, measured as the
    largest |dissipated| of the same run without dissipation (where it is the only error),
    doubled. (Anti-clumping is a repulsive pair force: it stores and gives back energy that
    E_mech does not count, so with chi > 0 "dissipated" may dip below 0 by that.)"""
    bound = 2.0 * np.abs(dam_break(0.5, OFF)["dissipated"]).max()
    e = dam_break(0.5, {"physics.chi": 0.0})
    assert e["dissipated"].min() >= -bound
    assert e["dissipated"][-1] > 100 * bound          # it does dissipate


def test_energy_csv(tmp_path):
    sc = scene.load("dam-break", H_dx=8, overrides={"output.figures": False})
    run.simulate(sc, backend="fast", max_steps=3, out=tmp_path / "o", threads=1)
    d = output.read_csv_columns(tmp_path / "o" / "energy.csv")
    assert list(d) == ["t", "t_nd", *output.ENERGY_COLUMNS]
    assert len(d["t"]) == 4
    np.testing.assert_allclose(d["mechanical"], d["kinetic"] + d["potential"] + d["elastic"], rtol=1e-10)
    np.testing.assert_allclose(d["dissipated"], d["mechanical"][0] + d["W_walls"] - d["mechanical"],
                               atol=1e-9 * d["mechanical"][0])
    # the potential's zero: the initial state's lowest particle, so the column starts at
    # M g (mean height above it) > 0
    assert d["potential"][0] > 0


def test_resumed_run_continues_the_budget(tmp_path):
    """A run resumed from its checkpoint writes the same loads and energy as one that was
    not stopped (the histories, the walls' work and E_mech(0) travel in the checkpoint)."""
    sc = scene.load("dam-break", H_dx=8, overrides={"output.figures": False, "output.every": 0.02})
    T = 0.04
    run.simulate(sc, backend="fast", t_end=T, out=tmp_path / "full", threads=1)
    run.simulate(sc, backend="fast", t_end=T / 2, out=tmp_path / "part", threads=1)
    run.simulate(sc, backend="fast", t_end=T, resume=tmp_path / "part", threads=1)
    for name in ("energy.csv", "loads.csv"):
        a = output.read_csv_columns(tmp_path / "full" / name)
        b = output.read_csv_columns(tmp_path / "part" / name)
        assert list(a) == list(b) and len(a["t"]) == len(b["t"]) > 10
        for k in a:
            np.testing.assert_allclose(b[k], a[k], rtol=1e-9, atol=1e-9 * np.abs(a[k]).max())


def test_budget_off_writes_neither(tmp_path):
    sc = scene.load("dam-break", H_dx=8, overrides={"output.figures": False, "output.budget": False})
    res = run.simulate(sc, backend="fast", max_steps=2, out=tmp_path / "o", threads=1)
    assert not (tmp_path / "o" / "energy.csv").exists() and not (tmp_path / "o" / "loads.csv").exists()
    assert "energy" not in res.stages and "loads" not in res.stages and len(res.energy["t"]) == 0
