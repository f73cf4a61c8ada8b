"""``sph study`` (issue 7, item 1): a --quick sweep on the elliptic drop (the tiny scene:
no walls, fast backend) writes study.csv and study.png, the second call recomputes nothing,
runs shared by two sweeps are computed once, and the Pareto front is the non-dominated set."""
import csv
import importlib.util

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from sph_ref import cli, study


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_quick_sweep_writes_csv_and_recomputes_nothing(tmp_path, monkeypatch):
    out = tmp_path / "s"
    rows = study.run_study("elliptic-drop", out, sweeps=("resolution", "cfl", "float"), workers=1,
                           quick=True, log=lambda m: None)
    csv_rows = _rows(out / "study.csv")
    assert (out / "study.png").stat().st_size > 0
    assert set(study.CSV_COLUMNS) <= set(csv_rows[0])
    # quick: 2 resolutions, 2 CFLs, 2 float widths = 6 rows; H/dx = 6, CFL 1 and float64 are
    # the same parameters (the base point), so 4 distinct runs were computed
    assert len(rows) == 6 and len(csv_rows) == 4
    assert len({r["key"] for r in csv_rows}) == 4
    for r in rows:
        assert r["status"] == "ok"
        assert float(r["wall_s"]) > 0 and float(r["particle_steps_per_s"]) > 0
        # the semi-axes of a real run never match the ODE to round-off (surface layer ~ dx/2)
        assert 0 < float(r["error"]) < 0.05
    by = {(r["param"], r["value"]): r for r in rows}
    # the resolutions are whole numbers of particles across every block (study.fitting_resolution)
    assert sorted(float(r["H_dx"]) for r in rows if r["param"] == "H_dx") == [4.0, 6.0]
    # coarser is worse at this short time, t = 0.002 s (measured 0.0070 at R/dx = 4.5 against
    # 0.0040 at 6; at t = 0.008 s the surface-layer error of ~3 % no longer converges)
    assert float(by[("H_dx", "4")]["error"]) > float(by[("H_dx", "6")]["error"])
    # CFL 2 takes half the steps of CFL 1
    assert int(by[("cfl", "2.0")]["steps"]) < int(by[("cfl", "1.0")]["steps"])
    # float32 storage changes the numbers (or the rounding was not applied), but only a
    # little near the origin: positions ~1 m keep 7 digits
    e64, e32 = float(by[("float", "float64")]["error"]), float(by[("float", "float32")]["error"])
    assert e32 != e64 and abs(e32 - e64) < 1e-4

    def boom(spec):
        raise AssertionError(f"recomputed {spec}")

    monkeypatch.setattr(study, "run_spec", boom)
    again = study.run_study("elliptic-drop", out, sweeps=("resolution", "cfl", "float"), workers=1,
                            quick=True, log=lambda m: None)
    assert len(_rows(out / "study.csv")) == 4
    assert [r["error"] for r in again] == [r["error"] for r in rows]


def test_cli_study_in_worker_processes(tmp_path, capsys):
    out = tmp_path / "g"
    code = cli.main(["study", "elliptic-drop", "--quick", "--sweep", "grad", "--workers", "2",
                     "--out", str(out)])
    assert code == 0
    rows = _rows(out / "study.csv")
    assert sorted(r["grad_kind"] for r in rows) == ["mls", "renorm"]
    assert all(r["status"] == "ok" for r in rows)


def test_cli_study_bad_arguments(tmp_path, capsys):
    assert cli.main(["study", "no-such-scene", "--out", str(tmp_path)]) == 2
    assert "unknown scene" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        cli.main(["study", "elliptic-drop", "--sweep", "colour"])
    assert e.value.code == 2
    if importlib.util.find_spec("dask") is None:
        code = cli.main(["study", "elliptic-drop", "--quick", "--sweep", "grad", "--scheduler",
                         "tcp://127.0.0.1:1", "--out", str(tmp_path / "d")])
        assert code == 2
        assert "dask" in capsys.readouterr().err.splitlines()[-1]


@given(st.lists(st.tuples(st.floats(1e-3, 1e3), st.floats(1e-6, 1.0)), min_size=1, max_size=30))
@example([(1.0, 0.5), (1.0, 0.5)])
@example([(1.0, 0.1), (2.0, 0.1)])
def test_pareto_front_is_the_non_dominated_set(pts):
    c, e = np.array(pts).T
    k = study.pareto(c, e)
    front = set(k.tolist())
    assert np.all(np.diff(c[k]) >= 0) and np.all(np.diff(e[k]) < 0)
    for i in range(len(c)):
        dominated = np.any((c <= c[i]) & (e <= e[i]) & ((c < c[i]) | (e < e[i])))
        if i in front:
            assert not dominated
        else:  # either dominated or an exact duplicate of a front point
            assert dominated or any(c[j] == c[i] and e[j] == e[i] for j in front)


def test_binned_signal_error_is_a_distance():
    t = np.linspace(0, 4, 401)
    p = np.sin(t)
    assert study.signal_error((t, p), (t, p), 4.0) == 0.0
    # a constant offset of 0.1 gives exactly 0.1 whatever the binning
    assert study.signal_error((t, p + 0.1), (t, p), 4.0) == pytest.approx(0.1, rel=1e-12)


@given(st.floats(3.0, 60.0))
def test_fitting_resolution_fills_every_block_exactly(target):
    from sph_ref import scene
    for name in ("hydrostatic", "dam-break-obstacle", "martin-moyce"):
        sc = scene.load(name)
        n = study.fitting_resolution(sc, target)
        for blk in sc.data["fluid"]:
            for lo, hi in (blk["x"], blk["y"]):
                assert abs((hi - lo) * n - round((hi - lo) * n)) < 1e-6
        # the nearest such resolution: the blocks of these scenes fit at every multiple of 5
        assert abs(n - target) <= 2.5 + 1e-9
