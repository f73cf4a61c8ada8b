"""sph bench: the right-hand side of eq. 4-5 and a full RK4 step, ref against fast.

Case: a square block of N fluid particles on a lattice (spacing dx = 0.01 m,
h = 1.33 dx, positions jittered by 5% of dx, density Gaussian about rho0 with
sigma 0.1 %, velocities Gaussian with sigma 0.1 m/s per component), no walls, gravity on, every term of eq. 5 on
(alpha, xi, chi, epsilon of the paper, MLS density gradient). One RK4 step is
four rhs evaluations plus the NumPy state updates of sph_ref.integrate.rk4_step.

Reported per size and backend/thread count: seconds per rhs and per step (best
of --repeats), microseconds per particle per step, and ns per directed pair
interaction per rhs, time / (N x mean neighbour count) with the neighbours
counted by the cell list (pairs with r <= 3h, self excluded). The compile time
of the fast backend is measured separately in a subprocess with an empty numba
cache (cold) and again with that cache filled (what every later run pays).
The machine's load average is recorded: the project's machine is shared.
Free-surface detection (eq. 6-7 and the scan region, paper section 3) is timed
against one rhs on the same particles (free_surface_cost below).

Writes bench.md and bench.json into --out (default results/bench).

``sph bench --scene NAME`` (:func:`scene_bench`) instead times K steps of a real scene
through the driver (walls, optional stages, checks, outputs), and says which criterion of
sph_ref.integrate.step_bounds set each step's dt.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from numba import njit

DEFAULT_SIZES = (5000, 20000, 80000, 320000)


def block(N: int, seed: int = 0):
    """The bench case: (x, u, rho, m, phys) for about N fluid particles (a square block)."""
    from sph_ref.scheme import Physics

    rng = np.random.default_rng(seed)
    nx = max(1, int(round(np.sqrt(N))))
    ny = max(1, int(round(N / nx)))
    dx = 0.01
    g = np.stack(np.meshgrid(np.arange(nx), np.arange(ny)), -1).reshape(-1, 2) * dx
    x = g + rng.uniform(-0.05, 0.05, g.shape) * dx
    n = len(x)
    rho = 1000.0 * (1 + 1e-3 * rng.standard_normal(n))
    m = np.full(n, 1000.0 * dx * dx)
    u = rng.normal(0.0, 0.1, (n, 2))
    phys = Physics(h=1.33 * dx, c0=20.0, L=nx * dx, g=(0.0, -9.81))
    return x, u, rho, m, phys


@njit(cache=True)
def _exp_loop(a):
    s = 0.0
    for i in range(a.shape[0]):
        s += np.exp(-a[i])
    return s


def calibration_ns() -> float:
    """ns per scalar libm exp in a plain loop (best of 3): a yardstick of how much CPU the
    shared machine is giving us at the moment (lower is better)."""
    a = np.random.default_rng(0).random(2_000_000)
    _exp_loop(a[:10])
    return min(_best(lambda: _exp_loop(a), 1)[1] for _ in range(3)) / len(a) * 1e9


def mean_neighbours(x, h) -> float:
    from sph_fast import cells

    x = np.ascontiguousarray(x, float)
    cnt = cells.pair_count(x, x, float(h), True, *cells.build(x, float(h)))
    return float(cnt.mean())


def _best(fn, repeats: int) -> tuple[float, float]:
    """Best wall and CPU seconds of ``repeats`` calls."""
    walls, cpus = [], []
    for _ in range(repeats):
        c0, w0 = time.process_time(), time.perf_counter()
        fn()
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return min(walls), min(cpus)


def time_backend(name: str, x, u, rho, m, phys, repeats: int):
    """(rhs wall, rhs cpu, step wall, step cpu) in seconds for backend ``name``."""
    from sph_ref.integrate import rk4_step
    from sph_ref.state import Fluid

    if name == "ref":
        from sph_ref.scheme import rhs
    else:
        from sph_fast.scheme import rhs
    f = Fluid(x.copy(), u.copy(), rho.copy(), m.copy())

    def deriv(s, t):
        return rhs(s.x, s.u, s.rho, s.m, phys)[:3]

    rw, rc = _best(lambda: rhs(x, u, rho, m, phys), repeats)
    dt = 0.1 * phys.h / phys.c0
    sw, sc = _best(lambda: rk4_step(f, 0.0, dt, deriv), repeats)
    return rw, rc, sw, sc


_COMPILE_SNIPPET = r"""
import time, numpy as np
t0 = time.perf_counter()
from sph_fast.scheme import rhs
from sph_ref.scheme import Physics
x = np.random.default_rng(0).random((64, 2)) * 0.1
u = np.zeros((64, 2)); rho = np.full(64, 1000.0); m = np.full(64, 0.01)
t1 = time.perf_counter()
rhs(x, u, rho, m, Physics(h=0.013, c0=20.0))
t2 = time.perf_counter()
print(t1 - t0, t2 - t1)
"""


def compile_times() -> dict:
    """Seconds to import and to run the first rhs, cold (empty numba cache) and warm (cached)."""
    out = {}
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, NUMBA_CACHE_DIR=d)
        for label in ("cold", "cached"):
            r = subprocess.run([sys.executable, "-c", _COMPILE_SNIPPET], env=env,
                               capture_output=True, text=True, check=True)
            imp, first = (float(v) for v in r.stdout.split()[-2:])
            out[label] = {"import_s": imp, "first_rhs_s": first}
    return out


def run_bench(sizes, threads, repeats: int = 3, ref_max: int = 20000, compile_check=True,
              log=print) -> dict:
    """Time every (size, backend, threads); returns the dict written to bench.json."""
    import numba

    from sph_fast import scheme  # noqa: F401  (compile before timing)

    threads = [t for t in threads if t <= numba.config.NUMBA_NUM_THREADS]
    rows = []
    t_saved = numba.get_num_threads()
    info = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
            "python": platform.python_version(), "numba": numba.__version__,
            "numpy": np.__version__, "loadavg_start": list(os.getloadavg()),
            "calib_exp_ns_start": calibration_ns()}
    if compile_check:
        info["compile"] = compile_times()
        log(f"compile: {info['compile']}")
    try:
        for N in sizes:
            x, u, rho, m, phys = block(N)
            n = len(m)
            nb = mean_neighbours(x, phys.h)
            runs = []
            if N <= ref_max:
                runs.append(("ref", 1, max(1, min(repeats, 2 if n > 10000 else repeats))))
            runs += [("fast", t, repeats) for t in threads]
            for name, t, rep in runs:
                if name == "fast":
                    numba.set_num_threads(t)
                    from sph_fast.scheme import rhs
                    rhs(x, u, rho, m, phys)  # warm: compile/load outside the timing
                rw, rc, sw, sc = time_backend(name, x, u, rho, m, phys, rep)
                row = {"N": n, "neighbours": nb, "backend": name, "threads": t,
                       "rhs_s": rw, "rhs_cpu_s": rc, "step_s": sw, "step_cpu_s": sc,
                       "ns_per_pair": rw / (n * nb) * 1e9,
                       "cpu_ns_per_pair": rc / (n * nb) * 1e9,
                       "us_per_particle_step": sw / n * 1e6,
                       "loadavg": os.getloadavg()[0]}
                rows.append(row)
                log(f"N={n:7d} {name:4s} t={t} rhs {rw * 1e3:9.2f} ms  step {sw * 1e3:9.2f} ms"
                    f"  {row['ns_per_pair']:7.2f} ns/pair (cpu {row['cpu_ns_per_pair']:.2f})"
                    f"  load {row['loadavg']:.1f}")
    finally:
        numba.set_num_threads(t_saved)
    info["loadavg_end"] = list(os.getloadavg())
    info["calib_exp_ns_end"] = calibration_ns()
    return {"info": info, "case": __doc__.split("\n\n")[1], "rows": rows,
            "targets": targets(rows)}


def _get(rows, N=None, backend=None, threads=None):
    for r in rows:
        if (N is None or r["N"] == N) and r["backend"] == backend and (threads is None or r["threads"] == threads):
            return r
    return None


def targets(rows) -> dict:
    """The performance targets (fast >= 50x ref per step at 20k, per-particle cost flat within
    25 % from 20k to 320k, 2 threads >= 1.7x one, <= 10 ns per directed pair), evaluated on
    the measured rows (left out where a size was not run)."""
    sizes = sorted({r["N"] for r in rows})
    out = {}
    tmax = max((r["threads"] for r in rows if r["backend"] == "fast"), default=1)

    def v(n, backend, threads, key):
        r = _get(rows, n, backend, threads)
        return None if r is None else r[key]

    def put(name, value, target, below, **extra):
        if value is not None:
            met = value <= target if below else value >= target
            out[name] = {"value": value, "target": target, "met": met, **extra}

    def ratio(a, b):
        return None if a is None or b is None else a / b

    # fast >= 50x ref per step at ~20k; the same in CPU time with one thread each (robust
    # on a shared machine)
    n20 = [n for n in sizes if _get(rows, n, "ref") and 15000 <= n <= 25000]
    if n20:
        n = n20[0]
        put("speedup_step_20k", ratio(v(n, "ref", None, "step_s"), v(n, "fast", tmax, "step_s")),
            50.0, False, threads=tmax)
        put("speedup_step_20k_cpu_1thread",
            ratio(v(n, "ref", None, "step_cpu_s"), v(n, "fast", 1, "step_cpu_s")), 50.0, False, threads=1)
    # per-particle cost flat within 25% from 20k to 320k
    big = [n for n in sizes if n >= 15000]
    if len(big) >= 2:
        for name, t, key, scale in (("per_particle_flatness", tmax, "us_per_particle_step", False),
                                    ("per_particle_flatness_cpu_1thread", 1, "step_cpu_s", True)):
            c = [v(n, "fast", t, key) for n in big]
            if None not in c:
                c = [x / n for x, n in zip(c, big)] if scale else c
                put(name, max(c) / min(c) - 1.0, 0.25, True, sizes=big, threads=t)
    if sizes:
        n = sizes[-1]
        # 2 threads >= 1.7x 1 thread (on the largest size)
        if tmax >= 2:
            put("threads_2_vs_1", ratio(v(n, "fast", 1, "step_s"), v(n, "fast", 2, "step_s")),
                1.7, False, N=n)
        # <= 10 ns per directed pair per rhs, every term on (best thread count, largest size)
        put("ns_per_pair", v(n, "fast", tmax, "ns_per_pair"), 10.0, True, N=n, threads=tmax)
        put("ns_per_pair_cpu_1thread", v(n, "fast", 1, "cpu_ns_per_pair"), 10.0, True, N=n, threads=1)
    return out


def markdown(res: dict) -> str:
    """The bench table (and targets) as markdown."""
    info = res["info"]
    L = ["# sph bench: ref vs fast (eq. 4-5, every term on)", "",
         res["case"].replace("\n", " "), "",
         f"Machine: {info['machine']}, {info['cpus']} CPUs; numba {info['numba']}, numpy {info['numpy']}; "
         f"load average at start {info['loadavg_start'][0]:.1f}, at end {info['loadavg_end'][0]:.1f} "
         "(the machine is shared: wall times include time lost to other processes; "
         "the CPU-time column does not). Yardstick: one scalar exp in a plain loop took "
         f"{info['calib_exp_ns_start']:.1f} ns (CPU) at the start and {info['calib_exp_ns_end']:.1f} ns "
         "at the end; on this machine when it is idle it takes about 7 ns.", ""]
    if "compile" in info:
        c = info["compile"]
        L += [f"Compile (fast backend, first rhs): cold {c['cold']['first_rhs_s']:.1f} s, "
              f"from the numba cache {c['cached']['first_rhs_s']:.2f} s "
              f"(import {c['cold']['import_s']:.2f} / {c['cached']['import_s']:.2f} s).", ""]
    L += ["| N | neighbours | backend | threads | rhs (ms) | RK4 step (ms) | us/particle/step | "
          "ns/pair (wall) | ns/pair (CPU) | speed-up/step vs ref |",
          "|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in res["rows"]:
        ref = _get(res["rows"], r["N"], "ref")
        sp = f"{ref['step_s'] / r['step_s']:.0f}x" if ref and r["backend"] == "fast" else ""
        if ref and r["backend"] == "fast" and r["threads"] == 1:
            sp += f" (CPU {ref['step_cpu_s'] / r['step_cpu_s']:.0f}x)"
        L.append(f"| {r['N']} | {r['neighbours']:.1f} | {r['backend']} | {r['threads']} | "
                 f"{r['rhs_s'] * 1e3:.1f} | {r['step_s'] * 1e3:.1f} | {r['us_per_particle_step']:.2f} | "
                 f"{r['ns_per_pair']:.1f} | {r['cpu_ns_per_pair']:.1f} | {sp} |")
    L += ["", "## Targets", "", "| target | measured | goal | met |", "|---|---:|---:|---|"]
    names = {"speedup_step_20k": "fast / ref per step at 20k (wall, most threads)",
             "speedup_step_20k_cpu_1thread": "fast / ref per step at 20k (CPU, 1 thread each)",
             "per_particle_flatness": "per-particle cost spread 20k-320k (wall)",
             "per_particle_flatness_cpu_1thread": "per-particle cost spread 20k-320k (CPU, 1 thread)",
             "threads_2_vs_1": "2 threads vs 1 (wall, largest N)",
             "ns_per_pair": "ns per directed pair per rhs (wall, most threads)",
             "ns_per_pair_cpu_1thread": "ns per directed pair per rhs (CPU, 1 thread)"}
    for k, v in res["targets"].items():
        goal = ("<= " if k.startswith(("per_particle", "ns_per_pair")) else ">= ") + f"{v['target']:g}"
        L.append(f"| {names[k]} | {v['value']:.3g} | {goal} | {'yes' if v['met'] else 'no'} |")
    return "\n".join(L) + "\n"


def dam_block(n_particles: int = 80_000, H: float = 1.0, h_dx: float = 1.33):
    """The free-surface bench case: a fluid block 2H x H at rest on a square lattice of
    about n_particles, in a tank whose floor and left and right walls carry four layers of
    boundary particles (the paper's section 4 layers, on the lattice). The tank is 1.2x
    wider than the block (a free fluid face on the right) with walls up to 1.5 H.

    Returns (x, V, dx, h, xb, Vb).
    """
    ny = max(int(round(np.sqrt(n_particles / 2.0))), 1)
    nx = max(int(round(n_particles / ny)), 1)
    dx = H / ny
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    x = np.column_stack([(i.ravel() + 0.5) * dx, (j.ravel() + 0.5) * dx])
    tank_w = int(np.ceil(1.2 * nx))
    i, j = np.meshgrid(np.arange(-4, tank_w + 4), np.arange(-4, int(1.5 * ny)), indexing="ij")
    b = np.column_stack([(i.ravel() + 0.5) * dx, (j.ravel() + 0.5) * dx])
    b = b[(b[:, 1] < 0) | (b[:, 0] < 0) | (b[:, 0] > tank_w * dx)]
    return x, np.full(len(x), dx * dx), dx, h_dx * dx, b, np.full(len(b), dx * dx)


def _best_interleaved(fns, repeat):
    """Best wall and CPU (process) time of each function, calls interleaved so that a
    load change on a shared machine hits all of them alike (after one warm-up call each:
    numba compilation and first-touch excluded)."""
    for f in fns:
        f()
    wall = [np.inf] * len(fns)
    cpu = [np.inf] * len(fns)
    for _ in range(repeat):
        for k, f in enumerate(fns):
            t0, c0 = time.perf_counter(), time.process_time()
            f()
            wall[k] = min(wall[k], time.perf_counter() - t0)
            cpu[k] = min(cpu[k], time.process_time() - c0)
    return wall, cpu


def free_surface_cost(n_particles: int = 80_000, repeat: int = 5, threads: int | None = None) -> dict:
    """Free-surface detection against one sph_fast rhs on the same particles (dam_block).

    The paper (section 1) says detection costs an order of magnitude less than the
    particle-interaction pass. Keys: ``detect_s`` (best of ``repeat``
    sph_fast.free_surface.detect calls), ``rhs_s`` (best of ``repeat`` sph_fast.scheme.rhs
    calls, every term of eq. 5 on, boundary particles in every sum), ``ratio`` =
    detect_s / rhs_s (wall clock); the same in CPU time (``*_cpu_s``, ``ratio_cpu``). As the
    driver runs it at output times (step 2 only, with eq. 6's M and eq. 7's sum from the
    rhs called with moments=True): ``rhs_moments_s`` (b), ``step2_s`` (c) and
    ``reuse_ratio`` = (b - a + c) / a with a = rhs_s (and ``*_cpu_s``, ``reuse_ratio_cpu``).
    Plus the counts and ``threads`` (numba threads for this call; None: the current
    setting, restored afterwards).
    """
    import numba

    if threads is not None:
        old = numba.get_num_threads()
        numba.set_num_threads(int(threads))
        try:
            return free_surface_cost(n_particles, repeat)
        finally:
            numba.set_num_threads(old)

    from sph_fast import free_surface as ffs
    from sph_fast import scheme as fscheme
    from sph_ref.state import Boundary

    x, V, dx, h, xb, Vb = dam_block(n_particles)
    n, m = len(x), len(xb)
    rho0, g, H = 1000.0, 9.81, 1.0
    c0 = 10.0 * np.sqrt(g * H)
    phys = fscheme.Physics(h=h, c0=c0, rho0=rho0, L=H, g=(0.0, -g))
    rho = np.full(n, rho0)
    mass = rho0 * V
    u = np.zeros((n, 2))
    bnd = Boundary(x=xb, V=Vb, normal=np.zeros((m, 2)), node=xb.copy(), d=np.zeros(m),
                   slip=np.ones(m, dtype=bool), u_wall=np.zeros((m, 2)),
                   u=np.zeros((m, 2)), rho=np.full(m, rho0), p=np.zeros(m),
                   grad_rho=np.zeros((m, 2)))

    res = ffs.detect(x, V, h, boundary=(xb, Vb))
    moments = fscheme.rhs(x, u, rho, mass, phys, boundary=bnd, moments=True)[3]["moments"]
    (detect_s, rhs_s, rhs_m_s, step2_s), (detect_cpu, rhs_cpu, rhs_m_cpu, step2_cpu) = _best_interleaved(
        [lambda: ffs.detect(x, V, h, boundary=(xb, Vb)),
         lambda: fscheme.rhs(x, u, rho, mass, phys, boundary=bnd),
         lambda: fscheme.rhs(x, u, rho, mass, phys, boundary=bnd, moments=True),
         lambda: ffs.detect(x, V, h, boundary=(xb, Vb), moments=moments)], repeat)
    return {
        "n_fluid": n,
        "n_boundary": m,
        "detect_s": detect_s,
        "rhs_s": rhs_s,
        "ratio": detect_s / rhs_s,
        "detect_cpu_s": detect_cpu,
        "rhs_cpu_s": rhs_cpu,
        "ratio_cpu": detect_cpu / rhs_cpu,
        "rhs_moments_s": rhs_m_s,
        "step2_s": step2_s,
        "reuse_ratio": (rhs_m_s - rhs_s + step2_s) / rhs_s,
        "rhs_moments_cpu_s": rhs_m_cpu,
        "step2_cpu_s": step2_cpu,
        "reuse_ratio_cpu": (rhs_m_cpu - rhs_cpu + step2_cpu) / rhs_cpu,
        "candidates": int(res.candidate.sum()),
        "surface": int(res.is_surface.sum()),
        "threads": int(numba.get_num_threads()),
    }


_HELP = """Time the right-hand side of eq. 4-5 and a full RK4 step on a block of N fluid particles
(every term on, no walls), sph_ref against sph_fast, for each size and thread count; then
free-surface detection against one rhs on a tank of N particles. Reports seconds per rhs
and per step, microseconds per particle per step and nanoseconds per neighbour pair, plus
the fast backend's compile time (cold and cached). Writes bench.md and bench.json.

The default sizes take about {minutes}: this project's machine, measured
with --threads 2 while other jobs shared it (load about 8); the default --threads 1,2
adds a second fast pass per size. The cold compile alone is about a minute of that.
For a quick look: sph bench --sizes 5000,20000 --no-compile --free-surface 0.
"""
DEFAULT_MINUTES = "3.5 minutes on 2 cores"   # sph bench --threads 2, measured once (load ~8)


class _Parser(argparse.ArgumentParser):
    """argparse that reports a bad argument in one line and exits with status 2 (its own:
    sph2d.cli imports this module)."""

    def error(self, message):
        self.exit(2, f"sph: error: {message}\n")


def main(argv=None) -> int:
    """``sph bench [--sizes 5000,20000,...] [--threads 1,2] [--out DIR]``; with --scene or
    --resume, :func:`scene_main`."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if any(x.split("=")[0] in ("--scene", "--resume") for x in argv):
        return scene_main(argv)
    ap = _Parser(prog="sph bench", description=_HELP.format(minutes=DEFAULT_MINUTES),
                 formatter_class=argparse.RawDescriptionHelpFormatter,
                 epilog="sph bench --scene NAME [--H-dx N] [--steps K] [--threads T] times K steps\n"
                        "of a real scene instead (see sph bench --scene NAME --help).")
    ap.add_argument("--sizes", default=",".join(map(str, DEFAULT_SIZES)), metavar="N,N,...",
                    help="comma-separated fluid particle counts of the block (default %(default)s)")
    ap.add_argument("--threads", default="1,2", metavar="T,T,...",
                    help="comma-separated numba thread counts for the fast backend (default %(default)s)")
    ap.add_argument("--out", default="results/bench", metavar="DIR",
                    help="output folder for bench.md and bench.json (default %(default)s)")
    ap.add_argument("--repeats", type=int, default=3, metavar="K",
                    help="each time is the best of K calls (default %(default)s)")
    ap.add_argument("--ref-max", type=int, default=20000, metavar="N",
                    help="largest size also run on the slow ref backend, particles (default %(default)s)")
    ap.add_argument("--no-compile", action="store_true",
                    help="skip the compile-time measurement (a fresh numba cache in a subprocess, "
                         "minutes of CPU) (default: measure it)")
    ap.add_argument("--free-surface", type=int, default=80000, metavar="N",
                    help="time free-surface detection against one rhs at N particles "
                         "(0: skip; default %(default)s)")
    a = ap.parse_args(argv)
    try:
        sizes = [int(s) for s in a.sizes.split(",") if s.strip()]
        threads = [int(s) for s in a.threads.split(",") if s.strip()]
        if not sizes or not threads or min(sizes) < 1 or min(threads) < 1:
            raise ValueError
    except ValueError:
        print(f"sph bench: --sizes and --threads take comma-separated positive integers, "
              f"got {a.sizes!r} and {a.threads!r}", file=sys.stderr)
        return 2
    res = run_bench(sizes, threads, a.repeats, a.ref_max, not a.no_compile)
    md = markdown(res)
    if a.free_surface > 0:
        fs = free_surface_cost(a.free_surface)
        res["free_surface"] = fs
        md += (f"\nFree-surface detection (eq. 6-7 + scan region, sph_fast, {fs['n_fluid']} "
               f"particles, {fs['threads']} thread(s)): {fs['detect_s'] * 1e3:.1f} ms against "
               f"{fs['rhs_s'] * 1e3:.1f} ms for one rhs, ratio {fs['ratio']:.3f} "
               f"(CPU time {fs['ratio_cpu']:.3f}; the paper claims about 0.1).\n")
        if "reuse_ratio" in fs:
            md += (f"As the driver runs it (step 2 only, M and the eq. 7 sum from the k1 rhs "
                   f"with moments=True): {fs['reuse_ratio']:.3f} of one rhs "
                   f"(CPU time {fs['reuse_ratio_cpu']:.3f}).\n")
    from . import output
    out = Path(a.out)
    output.write_text(out / "bench.json", json.dumps(res, indent=1))
    output.write_text(out / "bench.md", md)
    print(md)
    print(f"wrote {out / 'bench.md'} and {out / 'bench.json'}")
    return 0


# -- sph bench --scene: K steps of a real scene through the driver -------------------------

def scene_pairs(x, xb, h) -> int:
    """Directed pairs of one rhs evaluation (eq. 4-5): fluid targets with fluid sources
    (self excluded) and with boundary sources, r <= 3h, counted by the cell list."""
    from sph_fast import cells

    x = np.ascontiguousarray(x, float)
    n = int(cells.pair_count(x, x, float(h), True, *cells.build(x, float(h))).sum())
    if xb is not None and len(xb):
        xb = np.ascontiguousarray(xb, float)
        n += int(cells.pair_count(x, xb, float(h), False, *cells.build(xb, float(h))).sum())
    return n


def scene_bench(sc, steps: int = 50, threads: int = 1, resume=None, backend: str = "fast",
                log=print) -> dict:
    """Time ``steps`` steps of scene ``sc`` as ``sph run`` takes them (sph2d.run.Run.advance,
    outputs due written to a temporary folder), after one warm-up step (numba compile or
    cache load). ``resume``: a run folder whose checkpoint the steps start from (copied
    first: the folder is left as it was).

    Keys: wall_s and per step (wall_per_step_s, cpu_per_step_s: process CPU time,
    stages_per_step_s: the driver's stage timer), us_per_particle_step (all particles, fluid only), ns_per_pair (rhs stage
    time / (4 steps x directed pairs, the mean of the counts before and after)),
    steps_per_s, dt_share (each criterion's share of the steps), and the projection to
    the scene's t_end: ``projected_wall_s`` = (t_end - t) / mean dt of the timed steps x
    wall per step; ``projected_wall_acoustic_s`` the same with dt = cfl h / (c0 +
    sqrt(2 g H)) (the acoustic bound with the dam-break front speed as |u|max).
    """
    r, timed = _time_steps(sc, steps, threads, resume, backend)
    return _scene_report(r, resume, **timed)


def _time_steps(sc, steps, threads, resume, backend):
    """The Run after one warm-up step and ``steps`` timed ones, and what was measured."""
    import shutil

    from . import output
    from . import run as runmod

    with tempfile.TemporaryDirectory(prefix="sph-bench-") as tmp:
        out = Path(tmp) / "run"
        if resume is not None:
            out.mkdir()
            for f in (output.CHECKPOINT, "scene.toml", "run.json"):
                if (Path(resume) / f).exists():
                    shutil.copy2(Path(resume) / f, out / f)
        r = runmod.Run(sc, backend, out=None if resume is not None else out,
                       resume=out if resume is not None else None, threads=threads)
        r.start()
        t0 = time.perf_counter()
        r.advance()                     # warm-up: compile or load numba's cache
        warm = time.perf_counter() - t0
        r.timer.s.clear()
        r.dt_stats = runmod._DtStats(r.phys.h, r.cfg.dx, r.bnd.x if r.bnd.n else None, r.phys.c0)
        xb = r.bnd.x if r.bnd.n else None
        pairs0 = scene_pairs(r.fluid.x, xb, r.phys.h)
        t_start, step0 = r.t, r.step
        t0, c0 = time.perf_counter(), time.process_time()
        while r.step - step0 < steps and r.t < r.t_end * (1 - 1e-12):
            r.advance()
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        pairs1 = scene_pairs(r.fluid.x, xb, r.phys.h)
        k = r.step - step0
    return r, dict(warm=warm, wall=wall, cpu=cpu, k=k, t_start=t_start,
                   pairs=0.5 * (pairs0 + pairs1))


def _scene_report(r, resume, warm, wall, cpu, k, t_start, pairs) -> dict:
    """The keys of :func:`scene_bench` from a timed Run."""
    import math

    if k == 0:
        raise ValueError(f"the scene is at its end (t = {r.t:g} s >= t_end): nothing to time")
    nf, nb = int(r.fluid.n), int(r.bnd.n)
    per = wall / k
    crit = r.dt_stats.n
    share = {c: crit[c] / k for c in ("acoustic", "force", "output")}
    mean_dt = (r.t - t_start) / k
    rest = max(r.t_end - r.t, 0.0)
    g = abs(float(r.cfg.g))
    dt_ac = r.cfg.time.cfl * r.phys.h / (r.phys.c0 + math.sqrt(2.0 * g * r.cfg.H))
    stages = {name: v / k for name, v in r.timer.s.items()}
    return {
        "scene": r.cfg.name, "H_dx": r.cfg.H_dx, "backend": r.B.name, "threads": r.B.threads(),
        "resumed_from": None if resume is None else str(resume),
        "t_start": t_start, "t": r.t, "t_end": r.t_end, "t_ref": r.cfg.t_ref,
        "steps": k, "warmup_s": warm, "wall_s": wall, "wall_per_step_s": per,
        "cpu_per_step_s": cpu / k,
        "stages_per_step_s": stages,
        "particles": {"fluid": nf, "boundary": nb},
        "us_per_particle_step": per / (nf + nb) * 1e6, "us_per_fluid_particle_step": per / nf * 1e6,
        "pairs_per_rhs": pairs, "pairs_per_fluid_particle": pairs / nf,
        "ns_per_pair": r.timer.s.get("rhs", 0.0) / (4 * k * pairs) * 1e9,
        "steps_per_s": k / wall,
        "dt_mean": mean_dt, "dt_min": float(min(r.dt_stats.dts)), "dt_max": float(max(r.dt_stats.dts)),
        "dt_criteria": dict(crit), "dt_share": share,
        "force_over_acoustic_min": r.dt_stats.json()["dt_force_limiters"]["force_over_acoustic_min"],
        "closest_to_force": r.dt_stats.closest,
        "dt_acoustic_flow": dt_ac,
        "steps_to_end": math.ceil(rest / mean_dt - 1e-9) if mean_dt > 0 else None,
        "projected_wall_s": rest / mean_dt * per if mean_dt > 0 else None,
        "projected_wall_acoustic_s": rest / dt_ac * per,
        "loadavg": list(os.getloadavg()),
    }


def scene_text(res: dict) -> str:
    """The plain-text report of :func:`scene_bench`."""
    p = res["particles"]
    L = [f"{res['scene']} at H/dx = {res['H_dx']:g}: {p['fluid']} fluid + {p['boundary']} boundary "
         f"particles, backend {res['backend']}, {res['threads']} thread(s), load average "
         f"{res['loadavg'][0]:.1f}",
         f"{res['steps']} steps from t = {res['t_start']:.5g} s (t* = {res['t_start'] / res['t_ref']:.3g})"
         f" to {res['t']:.5g} s, after a warm-up step of {res['warmup_s']:.2f} s",
         f"wall per step      {res['wall_per_step_s'] * 1e3:10.3f} ms  ({res['steps_per_s']:.1f} steps/s; "
         f"CPU time {res['cpu_per_step_s'] * 1e3:.3f} ms: the machine may be shared)"]
    for name, v in sorted(res["stages_per_step_s"].items(), key=lambda kv: -kv[1]):
        L.append(f"  {name:16s} {v * 1e3:10.3f} ms")
    L += [f"per particle-step  {res['us_per_particle_step']:10.3f} us (fluid + boundary), "
          f"{res['us_per_fluid_particle_step']:.3f} us (fluid only)",
          f"per pair and rhs   {res['ns_per_pair']:10.2f} ns (rhs stage time / (4 x "
          f"{res['pairs_per_rhs']:.0f} directed pairs, {res['pairs_per_fluid_particle']:.1f} per fluid particle))",
          f"dt                 mean {res['dt_mean']:.4g} s, min {res['dt_min']:.4g}, max {res['dt_max']:.4g}",
          "dt set by          " + ", ".join(f"{c} {v:.0%}" for c, v in res["dt_share"].items())
          + f" (acoustic: {res['dt_criteria']['acoustic_by_isolated']} with an isolated fastest particle;"
          f" force: {res['dt_criteria']['force_by_isolated']} by isolated particles, "
          f"{res['dt_criteria']['force_near_wall']} near a wall; smallest force/acoustic bound "
          + ("n/a" if res['force_over_acoustic_min'] is None else f"{res['force_over_acoustic_min']:.3g}") + ")",
          *([f"closest to force  the particle of largest |a| = {c['accel']:.3g} m/s^2 had {c['neighbours']} "
             f"fluid neighbours, {'near' if c['near_wall'] else 'away from'} a wall"]
            if (c := res.get("closest_to_force")) else []),
          f"to t_end = {res['t_end']:.5g} s: {res['steps_to_end']} steps at the mean dt, "
          f"{_hms(res['projected_wall_s'])}; at the acoustic bound with |u|max = sqrt(2 g H) "
          f"(dt = {res['dt_acoustic_flow']:.4g} s): {_hms(res['projected_wall_acoustic_s'])}"]
    return "\n".join(L) + "\n"


def _hms(s) -> str:
    if s is None:
        return "n/a"
    return f"{s:.0f} s" if s < 120 else (f"{s / 60:.1f} min" if s < 7200 else f"{s / 3600:.1f} h")


def scene_table(rows) -> str:
    """A markdown table of :func:`scene_bench` results, one row each."""
    L = ["| scene | H/dx | from t* | particles (fluid + boundary) | threads | steps | ms/step (CPU) "
         "| rhs ms/step | us/particle-step (all / fluid) | ns/pair/rhs | steps/s "
         "| dt: acoustic / force / output | projected to t_end |",
         "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|"]
    for r in rows:
        p, s = r["particles"], r["dt_share"]
        L.append(f"| {r['scene']} | {r['H_dx']:g} | {r['t_start'] / r['t_ref']:.2f} | "
                 f"{p['fluid']} + {p['boundary']} | {r['threads']} | {r['steps']} | "
                 f"{r['wall_per_step_s'] * 1e3:.1f} ({r['cpu_per_step_s'] * 1e3:.1f}) | {r['stages_per_step_s'].get('rhs', 0.0) * 1e3:.1f} | "
                 f"{r['us_per_particle_step']:.2f} / {r['us_per_fluid_particle_step']:.2f} | "
                 f"{r['ns_per_pair']:.1f} | {r['steps_per_s']:.1f} | "
                 f"{s['acoustic']:.0%} / {s['force']:.0%} / {s['output']:.0%} | "
                 f"{_hms(r['projected_wall_s'])} |")
    return "\n".join(L) + "\n"


_SCENE_HELP = """Time K steps of a real scene as sph run takes them (the driver's RK4 step with
mirroring, the scene's optional stages, checks, probes and the outputs due, written to a
temporary folder), after one warm-up step that compiles or loads numba's cache. Reports
the wall time per step and per stage (the driver's stage timer), microseconds per
particle-step (fluid + boundary, and fluid only), nanoseconds per directed pair per rhs
evaluation (the rhs stage time over 4 evaluations per step times the pairs counted by the
cell list), steps per second, which criterion set dt (acoustic h/(c0 + |u|max), force
0.25 sqrt(h/|a|max), or output: shortened to land on an output time), and the projected
wall time to the scene's t_end (remaining time over the mean dt of the K steps; also with
the acoustic bound at |u|max = sqrt(2 g H)). The machine is shared: prefer --threads 1.
"""


def scene_main(argv) -> int:
    """``sph bench --scene NAME [--H-dx N] [--steps K] [--threads T] [--resume DIR] [--json FILE]``."""
    import numba

    from . import output
    from . import run as runmod
    from . import scene as scn

    ap = _Parser(prog="sph bench --scene", description=_SCENE_HELP,
                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scene", metavar="NAME", help="built-in scene name or TOML file (see sph list); "
                    "with --resume, the run folder's scene (default: that one)")
    ap.add_argument("--H-dx", type=float, default=None, metavar="N",
                    help="resolution H/dx (default: the scene's)")
    ap.add_argument("--steps", type=int, default=50, metavar="K",
                    help="steps timed after the warm-up step (default %(default)s)")
    ap.add_argument("--threads", type=int, default=1, metavar="T",
                    help="numba threads (default %(default)s)")
    ap.add_argument("--backend", choices=("fast", "ref"), default="fast",
                    help="backend (default %(default)s)")
    ap.add_argument("--resume", metavar="DIR", default=None,
                    help="start from the checkpoint of the run folder DIR (left unchanged; "
                         "default: from t = 0)")
    ap.add_argument("--json", metavar="FILE", default=None,
                    help="also write the report as JSON to FILE (default: none)")
    a = ap.parse_args(argv)

    def bad(msg):
        print(f"sph bench: {msg}", file=sys.stderr)
        return 2

    if a.steps < 1:
        return bad(f"--steps {a.steps}: must be >= 1")
    if not 1 <= a.threads <= numba.config.NUMBA_NUM_THREADS:
        return bad(f"--threads {a.threads}: allowed 1 <= threads <= {numba.config.NUMBA_NUM_THREADS}")
    try:
        if a.resume is not None:
            d = Path(a.resume)
            if not (d / output.CHECKPOINT).exists() or not (d / "scene.toml").exists():
                return bad(f"--resume {d}: not a run folder with a checkpoint "
                           f"(needs scene.toml and {output.CHECKPOINT})")
            sc = scn.load(d / "scene.toml")
            if a.scene is not None:
                named = scn.load(a.scene, a.H_dx)
                if named.name != sc.name or (a.H_dx is not None and named.dx != sc.dx):
                    return bad(f"--resume {d}: that run is {sc.name} at H/dx = {sc.H_dx:g}, "
                               f"not --scene {a.scene}" + (f" at {a.H_dx:g}" if a.H_dx else ""))
        elif a.scene is None:
            return bad("--scene NAME (or --resume DIR) is needed")
        else:
            sc = scn.load(a.scene, a.H_dx)
    except scn.SceneError as e:
        return bad(str(e))
    try:
        res = scene_bench(sc, a.steps, a.threads, a.resume, a.backend)
    except runmod.Unstable as e:
        print(f"sph bench: {e}", file=sys.stderr)
        return 3
    except ValueError as e:
        return bad(str(e))
    print(scene_text(res), end="")
    if a.json:
        output.write_text(Path(a.json), json.dumps(res, indent=1))
        print(f"wrote {a.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
