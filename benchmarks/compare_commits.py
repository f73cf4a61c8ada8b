"""Bitwise comparison of two checkouts' drivers: short runs of every built-in scene on
both backends, final state (x, u, rho) and probe signals compared with ==.

    python benchmarks/compare_commits.py OLD_TREE NEW_TREE [--steps N] [--backend ref|fast ...]
                                         [--scene NAME ...] [--set KEY=VALUE ...]

Each tree runs in its own process with PYTHONPATH set to it, so that each imports its own
code. A tree with an ``sph2d`` package runs ``sph2d.scene.load`` / ``sph2d.run.simulate``;
an older one (the program inside sph_ref) ``sph_ref.scene.load`` / ``sph_ref.run.simulate``.
Exit status 0 when every run is bitwise the same, 1 otherwise.

Both trees should have numba's cache built (run the script twice, or any short fast run in
each tree first): fast-backend runs in a process that compiled the numba functions itself
were seen to differ from runs that loaded the cached code of the same source in the last
bits (rho to 4e-13 after 40 steps); with both caches built the runs are bitwise the same.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

#: scene -> H/dx of the short runs (small: the reference backend runs them too)
SCENES = {"dam-break": 20, "dam-break-obstacle": 10, "elliptic-drop": 12, "hydrostatic": 15,
          "martin-moyce": 15}

_CHILD = r"""
import sys, numpy as np
tree, out, steps, backends, scenes, sets = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4], sys.argv[5], sys.argv[6]
import os
if os.path.isdir(os.path.join(tree, "sph2d")):
    from sph2d import run, scene
else:
    from sph_ref import run, scene
ov0 = {"output.figures": False, "output.vtu": False}
for s in filter(None, sets.split(";")):
    k, _, v = s.partition("=")
    ov0[k] = v
arrays = {}
for item in scenes.split(","):
    name, hdx = item.split(":")
    sc = scene.load(name, H_dx=float(hdx), overrides=dict(ov0))
    for b in backends.split(","):
        r = run.simulate(sc, backend=b, max_steps=steps, threads=1)
        key = f"{name}|{b}"
        arrays[key + "|x"], arrays[key + "|u"], arrays[key + "|rho"] = r.state.x, r.state.u, r.state.rho
        arrays[key + "|t"] = np.array([r.t, r.steps], float)
        for p, (t, v) in r.probes.items():
            arrays[key + f"|probe_{p}_t"], arrays[key + f"|probe_{p}"] = t, v
        print(f"  {tree}: {name} ({b}): {r.steps} steps to t = {r.t:.6g} s", flush=True)
np.savez(out, **arrays)
"""


def run_tree(tree: Path, out: Path, steps: int, backends, scenes, sets) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), NUMBA_NUM_THREADS="1")
    cmd = [sys.executable, "-c", _CHILD, str(tree), str(out), str(steps), ",".join(backends),
           ",".join(f"{s}:{SCENES[s]}" for s in scenes), ";".join(sets)]
    subprocess.run(cmd, env=env, cwd=tree, check=True)
    with np.load(out) as z:
        return {k: z[k] for k in z.files}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("old", type=Path)
    p.add_argument("new", type=Path)
    p.add_argument("--steps", type=int, default=40)
    p.add_argument("--backend", action="append", choices=["ref", "fast"], default=None)
    p.add_argument("--scene", action="append", choices=list(SCENES), default=None)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="scene override given to both trees, e.g. physics.splash_reset=true")
    a = p.parse_args(argv)
    backends, scenes = a.backend or ["fast", "ref"], a.scene or list(SCENES)
    with tempfile.TemporaryDirectory() as d:
        old = run_tree(a.old.resolve(), Path(d) / "old.npz", a.steps, backends, scenes, a.set)
        new = run_tree(a.new.resolve(), Path(d) / "new.npz", a.steps, backends, scenes, a.set)
    bad = 0
    for k in sorted(set(old) | set(new)):
        if k not in old or k not in new:
            print(f"{k}: only in {'old' if k in old else 'new'}")
            bad += 1
        elif old[k].shape != new[k].shape or not np.array_equal(old[k], new[k]):
            diff = (np.abs(old[k] - new[k]).max() if old[k].shape == new[k].shape else "shape")
            print(f"{k}: differs (max |old - new| = {diff})")
            bad += 1
    runs = len({k.rsplit("|", 1)[0] for k in old})
    print(f"{runs} runs of {a.steps} steps, {len(old)} arrays: "
          + ("bitwise identical" if not bad else f"{bad} arrays differ"))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
