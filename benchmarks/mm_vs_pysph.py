"""Time to solution against another code: the Martin & Moyce column, this project's
`martin-moyce` scene against PySPH 1.0b2's delta-SPH, back to back on one machine.

The flow: a column a wide and 2a high collapsing on a dry floor, run to T = t sqrt(2g/a) = 3
at a/dx = 40 and 80, 2 threads each. PySPH's side is its own example
`pysph.examples.dam_break_2d` (a = 1 m, WCSPHScheme with `--delta-sph`: the delta-SPH of
Marrone et al. 2011 as PySPH implements it, Wendland quintic kernel, h = 1.3 dx, PEC
integrator, adaptive time step, c0 = 20 sqrt(g a), `--openmp`), with one change: the example
fixes h and the particle mass at module level for its default dx = 0.03, so the driver sets
them from the dx it is given (h = 1.3 dx, m = rho0 dx^2). This project's side is the scene as
it stands (c0 = 28.3 sqrt(g a), CFL 2, fast backend); with `--pysph-c0` also at PySPH's sound
speed (`physics.c0` set to 20 sqrt(g a), which moves the front by at most 0.003 a).

What is timed is each code's stepping loop: PySPH's `Application.solve()` (after `setup()`,
which compiles its Cython on a first run: a warm-up run does that before any timing), and
this project's run.json `wall_s` less `wall_s_setup` (the set-up before the first step, as
PySPH's setup() is left out; numba's cache loads in the first step and is counted; figures and
VTU files off: PySPH writes no output either; the scene's snapshots every 0.1 in T are kept). Each run is repeated `--repeats` times, alternating the two codes; the table
gives every run and the ratio of the medians, with the steps, the fluid particles and the
surge front x_max/a at T = 3.

Runs only where PySPH is installed in a separate venv (never a dependency of the project):

    python3.11 -m venv pysph_venv
    pysph_venv/bin/pip install numpy cython mako setuptools wheel cyarray
    pysph_venv/bin/pip install --no-build-isolation pysph==1.0b2
    .venv/bin/python benchmarks/mm_vs_pysph.py --pysph-python pysph_venv/bin/python \
        [--a-dx 40,80] [--repeats 2] [--threads 2] [--out results/mm_vs_pysph]

The table goes to OUT/mm_vs_pysph.md (and .json). Quiet machine wanted: the ratio is only as
good as the load was equal on both sides; the script prints the load average before each run.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
T_END_ND = 3.0            # T = t sqrt(2 g / a)
G = 9.81

# PySPH's side, run by the PySPH venv's python: argv = dx, t_end, threads, out, delta
PYSPH_DRIVER = r"""
import json, sys, time
import numpy as np
import pysph.examples.dam_break_2d as db
dx, tf, out = float(sys.argv[1]), float(sys.argv[2]), sys.argv[3]
db.h = db.hdx * dx            # the example fixes h and m for its own dx = 0.03
db.m = db.ro * dx * dx
app = db.DamBreak2D(fname="mm")
app.setup(["--dx", repr(dx), "--tf", repr(tf), "--openmp", "--delta-sph", "-d", out,
           "--disable-output", "-q"])
t0 = time.perf_counter()
app.solve()
wall = time.perf_counter() - t0
fluid = [pa for pa in app.particles if pa.name == "fluid"][0]
print(json.dumps({"wall_s": wall, "steps": int(app.solver.count), "fluid": int(fluid.get_number_of_particles()),
                  "t": float(app.solver.t), "front": float(np.max(fluid.x))}))
"""


def load() -> float:
    return os.getloadavg()[0]


def run_pysph(py: str, a_dx: int, threads: int, t_end_nd: float = T_END_ND) -> dict:
    a = 1.0                                        # the example's column width
    tf = t_end_nd / (2.0 * G / a) ** 0.5
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    with tempfile.TemporaryDirectory() as d:
        r = subprocess.run([py, "-c", PYSPH_DRIVER, repr(a / a_dx), repr(tf), d],
                           capture_output=True, text=True, env=env, cwd=d)
    if r.returncode != 0:
        raise SystemExit(f"mm_vs_pysph: PySPH run failed (exit {r.returncode}):\n{r.stderr[-2000:]}")
    res = json.loads(r.stdout.strip().splitlines()[-1])
    res["front_a"] = res.pop("front") / a
    return res


def run_ours(a_dx: int, threads: int, c0=None, t_end_nd: float = T_END_ND) -> dict:
    from sph2d import scene
    sc = scene.load("martin-moyce", H_dx=a_dx)
    a = sc.H
    t_end = t_end_nd / (2.0 * G / a) ** 0.5
    with tempfile.TemporaryDirectory() as d:
        cmd = [sys.executable, "-m", "sph2d.cli", "run", "martin-moyce", "--H-dx", str(a_dx),
               "--t-end", repr(t_end), "--threads", str(threads), "--out", d, "--quiet",
               "--set", "output.vtu=false", "--set", "output.figures=false"]
        if c0 is not None:
            cmd += ["--set", f"physics.c0={c0!r}"]
        r = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
        if r.returncode != 0:
            raise SystemExit(f"mm_vs_pysph: sph run failed (exit {r.returncode}):\n{r.stderr[-2000:]}")
        rj = json.loads((Path(d) / "run.json").read_text())
        import numpy as np
        with np.load(Path(d) / "checkpoint.npz") as ck:   # the state at t_end
            front = float(np.max(ck["x"][:, 0]) / a)
    stages = rj.get("stages", {})
    return {"wall_s": float(rj["wall_s"]) - float(rj.get("wall_s_setup") or 0.0)
            - float(stages.get("figures", 0.0)),                                     # 0: figures off
            "setup_s": float(rj.get("wall_s_setup") or 0.0),
            "steps": int(rj["steps"]), "fluid": int(rj.get("particles", {}).get("fluid", 0)),
            "front_a": front}


def table(rows, ratios) -> str:
    lines = ["| code | a/dx | run | load before | fluid | steps | stepping wall s | front x/a at T=3 |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['code']} | {r['a_dx']} | {r['rep']} | {r['load']:.2f} | {r['fluid']} | "
                     f"{r['steps']} | {r['wall_s']:.1f} | {r['front_a']:.3f} |")
    lines += ["", "| a/dx | ours (median s) | PySPH delta-SPH (median s) | ratio | "
              "ours at PySPH's c0 | ratio |", "|---|---|---|---|---|---|"]
    for a_dx, v in ratios.items():
        c = (f"{v['ours_c0']:.1f} | {v['ours_c0'] / v['pysph']:.2f}" if "ours_c0" in v
             else "– | –")
        lines.append(f"| {a_dx} | {v['ours']:.1f} | {v['pysph']:.1f} | {v['ours'] / v['pysph']:.2f} | {c} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pysph-python", required=True, help="python of the venv with PySPH")
    ap.add_argument("--a-dx", default="40,80", help="resolutions a/dx, comma-separated")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--pysph-c0", action="store_true",
                    help="also run ours at PySPH's sound speed, 20 sqrt(g a)")
    ap.add_argument("--out", default=str(ROOT / "results" / "mm_vs_pysph"))
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sizes = [int(s) for s in args.a_dx.split(",")]
    print("warm-up (PySPH compiles its Cython, numba loads its cache)", flush=True)
    run_pysph(args.pysph_python, 10, args.threads, 0.1)
    run_ours(10, args.threads, t_end_nd=0.1)
    rows = []
    from sph2d import scene
    a = scene.load("martin-moyce").H
    c0_pysph = 20.0 * (G * a) ** 0.5
    for a_dx in sizes:
        for rep in range(1, args.repeats + 1):
            jobs = [("PySPH delta-SPH", lambda: run_pysph(args.pysph_python, a_dx, args.threads)),
                    ("ours", lambda: run_ours(a_dx, args.threads))]
            if args.pysph_c0:
                jobs.append(("ours, PySPH's c0", lambda: run_ours(a_dx, args.threads, c0_pysph)))
            for code, job in jobs:
                ld = load()
                r = job()
                r.update(code=code, a_dx=a_dx, rep=rep, load=ld)
                rows.append(r)
                print(f"{code:18s} a/dx {a_dx:3d} run {rep}: {r['wall_s']:8.1f} s, {r['steps']} steps, "
                      f"{r['fluid']} fluid, front {r['front_a']:.3f} a (load before {ld:.2f})", flush=True)
    ratios = {}
    for a_dx in sizes:
        med = {c: statistics.median(r["wall_s"] for r in rows if r["a_dx"] == a_dx and r["code"] == c)
               for c in {r["code"] for r in rows if r["a_dx"] == a_dx}}
        ratios[a_dx] = {"ours": med["ours"], "pysph": med["PySPH delta-SPH"]}
        if "ours, PySPH's c0" in med:
            ratios[a_dx]["ours_c0"] = med["ours, PySPH's c0"]
    md = table(rows, ratios)
    cpu = next((ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name")),
               "unknown CPU") if os.path.exists("/proc/cpuinfo") else "unknown CPU"
    head = (f"# Martin & Moyce to T = 3: this project against PySPH delta-SPH\n\n{cpu}, "
            f"{os.cpu_count()} cores, {args.threads} threads each, {time.strftime('%Y-%m-%d %H:%M')}\n\n")
    tmp = out / "mm_vs_pysph.md.tmp"
    tmp.write_text(head + md + "\n")
    tmp.replace(out / "mm_vs_pysph.md")
    tmp = out / "mm_vs_pysph.json.tmp"
    tmp.write_text(json.dumps({"rows": rows, "ratios": {str(k): v for k, v in ratios.items()}}, indent=1))
    tmp.replace(out / "mm_vs_pysph.json")
    print(head + md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
