"""The sph command: exit codes and one-line errors (docs/layout.md, interfaces)."""
import json
import subprocess
import sys

import numpy as np

from sph2d import cli, output


def _sph(*args):
    return subprocess.run([sys.executable, "-m", "sph2d.cli", *args], capture_output=True, text=True)


def test_list_shows_scenes():
    r = _sph("list")
    assert r.returncode == 0 and "elliptic-drop" in r.stdout


def test_bad_set_value_exits_2_with_one_line():
    r = _sph("run", "elliptic-drop", "--set", "physics.c0=-1", "--quiet")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "[physics] c0" in lines[0] and "elliptic-drop.toml" in lines[0]


def test_bad_argument_exits_2():
    for args, word in ((("run", "elliptic-drop", "--backend", "gpu"), "gpu"),
                       (("run", "no-such-scene"), "no-such-scene"),
                       (("run", "elliptic-drop", "--set", "nodot=1"), "nodot")):
        r = _sph(*args)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and word in lines[0], (args, r.stderr)


def test_run_writes_outputs(tmp_path):
    out = tmp_path / "o"
    code = cli.main(["run", "elliptic-drop", "--H-dx", "8", "--backend", "ref", "--max-steps", "3",
                     "--out", str(out), "--quiet"])
    assert code == 0
    info = json.loads((out / "run.json").read_text())
    for k in ("backend", "steps", "t", "wall_s", "particles", "stages"):
        assert k in info
    assert info["steps"] == 3 and info["backend"] == "ref"
    assert "boundary" not in info["stages"] and "free_surface" not in info["stages"]
    snaps = sorted(out.glob("snap_*.npz"))
    assert len(snaps) >= 2
    with np.load(snaps[-1]) as z:
        for k in ("t", "x", "u", "rho", "p", "m"):
            assert k in z.files
    assert (out / "particles.pvd").exists() and (out / "snapshots.png").exists()


def test_bad_counts_exit_2_with_one_line():
    for args in (["run", "elliptic-drop", "--threads", "0"], ["run", "elliptic-drop", "--max-steps", "-1"],
                 ["bench", "--bogus"]):
        r = _sph(*args, "--quiet") if args[0] == "run" else _sph(*args)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and "error" in lines[0], (args, r.stderr)
