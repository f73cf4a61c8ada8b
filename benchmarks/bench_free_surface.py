"""Cost of free-surface detection against one right-hand-side evaluation (issue 4 item 3).

The paper (section 1) claims the detection costs "an order of magnitude" less than
the particle-interaction pass; the issue asks for <= 0.2x one sph_fast rhs at 80k
particles. Same particles for both: a dam-break-like block of fluid at rest
(width 2 x height 1, square lattice, h = 1.33 dx) in a tank whose floor and left and
right walls carry four layers of boundary particles (DESIGN section 3).

``run(n_particles=80_000) -> dict`` is what ``sph bench`` calls; the keys
``detect_s`` (best of ``repeat`` sph_fast.free_surface.detect calls), ``rhs_s``
(best of ``repeat`` sph_fast.scheme.rhs calls, all terms of eq. 5 on, the paper's
coefficients, boundary particles in every sum) and ``ratio`` = detect_s / rhs_s (wall
clock), the same in CPU time (``*_cpu_s``, ``ratio_cpu``: robust to other load on
a shared machine when run single-threaded, NUMBA_NUM_THREADS=1), plus counts
and the thread count. Both are timed after a warm-up call (numba
compilation excluded). ``python benchmarks/bench_free_surface.py [N]`` prints it.
"""
from __future__ import annotations

import sys
import time

import numpy as np


def dam_block(n_particles: int = 80_000, H: float = 1.0, h_dx: float = 1.33):
    """Fluid block 2H x H at rest on a lattice of about n_particles, tank boundary.

    Returns (x, V, dx, h, xb, Vb).
    """
    ny = max(int(round(np.sqrt(n_particles / 2.0))), 1)
    nx = max(int(round(n_particles / ny)), 1)
    dx = H / ny
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    x = np.column_stack([(i.ravel() + 0.5) * dx, (j.ravel() + 0.5) * dx])
    # tank 1.2x wider than the block (free fluid face on the right), walls to 1.5 H
    tank_w = int(np.ceil(1.2 * nx))
    i, j = np.meshgrid(np.arange(-4, tank_w + 4), np.arange(-4, int(1.5 * ny)), indexing="ij")
    b = np.column_stack([(i.ravel() + 0.5) * dx, (j.ravel() + 0.5) * dx])
    b = b[(b[:, 1] < 0) | (b[:, 0] < 0) | (b[:, 0] > tank_w * dx)]
    return x, np.full(len(x), dx * dx), dx, h_dx * dx, b, np.full(len(b), dx * dx)


def _best(fns, repeat):
    """Best wall and CPU (process) time of each function, calls interleaved so that a
    load change on a shared machine hits all of them alike."""
    for f in fns:
        f()  # warm-up: numba compilation and first-touch
    wall = [np.inf] * len(fns)
    cpu = [np.inf] * len(fns)
    for _ in range(repeat):
        for k, f in enumerate(fns):
            t0, c0 = time.perf_counter(), time.process_time()
            f()
            wall[k] = min(wall[k], time.perf_counter() - t0)
            cpu[k] = min(cpu[k], time.process_time() - c0)
    return wall, cpu


def run(n_particles: int = 80_000, repeat: int = 5) -> dict:
    """Detection vs one sph_fast rhs on the same particles (issue 4 item 3)."""
    import numba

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
    (detect_s, rhs_s), (detect_cpu, rhs_cpu) = _best(
        [lambda: ffs.detect(x, V, h, boundary=(xb, Vb)),
         lambda: fscheme.rhs(x, u, rho, mass, phys, boundary=bnd)], repeat)
    out = {
        "n_fluid": n,
        "n_boundary": m,
        "detect_s": detect_s,
        "rhs_s": rhs_s,
        "ratio": detect_s / rhs_s,
        "detect_cpu_s": detect_cpu,
        "rhs_cpu_s": rhs_cpu,
        "ratio_cpu": detect_cpu / rhs_cpu,
        "candidates": int(res.candidate.sum()),
        "surface": int(res.is_surface.sum()),
        "threads": int(numba.get_num_threads()),
    }
    return out


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    n = int(argv[0]) if argv else 80_000
    r = run(n)
    print(f"free-surface detection vs one rhs, sph_fast, {r['n_fluid']} fluid + "
          f"{r['n_boundary']} boundary particles, {r['threads']} threads")
    print(f"  detect  {r['detect_s'] * 1e3:9.2f} ms   ({r['candidates']} candidates, "
          f"{r['surface']} flagged)")
    print(f"  rhs     {r['rhs_s'] * 1e3:9.2f} ms")
    print(f"  ratio   {r['ratio']:9.3f}   (issue 4: <= 0.2; paper: ~0.1)")
    print(f"  CPU time: detect {r['detect_cpu_s'] * 1e3:.2f} ms, rhs {r['rhs_cpu_s'] * 1e3:.2f} ms, "
          f"ratio {r['ratio_cpu']:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
