"""The ``sph`` command (DESIGN.md section 6).

    sph run SCENE [--H-dx N] [--backend ref|fast] [--t-end T] [--out DIR]
                  [--set KEY=VALUE ...] [--resume DIR] [--threads N] [--max-steps N]
    sph list
    sph bench [...]          (sph2d.bench)
    sph study SCENE [...]    (sph2d.study)

Exit status: 0 success; 2 bad scene or argument (one line: what and where);
3 the run became unstable (step, time, reason, last good checkpoint kept);
130 interrupted (Ctrl-C or SIGTERM: run.json says so, probes and checkpoint kept).
"""
from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from pathlib import Path

EXIT_OK, EXIT_BAD_INPUT, EXIT_UNSTABLE = 0, 2, 3
EXIT_INTERRUPTED = 130          # the shell's code for a run ended by SIGINT


def _terminate(signum, frame):
    raise KeyboardInterrupt


class _Parser(argparse.ArgumentParser):
    """argparse that reports a bad argument in one line and exits with status 2."""

    def error(self, message):
        self.exit(EXIT_BAD_INPUT, f"sph: error: {message}\n")


def _fail(msg: str) -> int:
    print(f"sph: error: {msg}", file=sys.stderr)
    return EXIT_BAD_INPUT


def _overrides(pairs: list[str]) -> dict:
    out = {}
    for item in pairs or []:
        key, eq, value = item.partition("=")
        if not eq or "." not in key:
            raise ValueError(f"--set {item!r}: expected SECTION.KEY=VALUE, e.g. physics.c0=40")
        out[key.strip()] = value.strip()
    return out


def cmd_run(a) -> int:
    from . import output, run, scene

    if a.H_dx is not None and a.H_dx <= 0:
        return _fail(f"--H-dx {a.H_dx}: must be > 0")
    if a.t_end is not None and a.t_end < 0:
        return _fail(f"--t-end {a.t_end}: must be >= 0 (s)")
    if a.max_steps is not None and a.max_steps < 0:
        return _fail(f"--max-steps {a.max_steps}: must be >= 0")
    if a.threads is not None:
        import numba
        if not 1 <= a.threads <= numba.config.NUMBA_NUM_THREADS:
            return _fail(f"--threads {a.threads}: allowed 1 <= threads <= "
                         f"{numba.config.NUMBA_NUM_THREADS} (this machine's cores)")
    try:
        sc = scene.load(a.scene, H_dx=a.H_dx, overrides=_overrides(a.set))
    except (scene.SceneError, ValueError) as e:
        return _fail(str(e))
    if a.resume is not None:
        # a resumed run goes on with the scene it started with (its resolved scene.toml, in
        # which earlier --set values are kept); --set here changes what it says from now on
        if not (Path(a.resume) / "checkpoint.npz").exists():
            return _fail(f"--resume {a.resume}: no checkpoint.npz there")
        try:
            output.load_checkpoint(a.resume)
            was = scene.load(Path(a.resume) / "scene.toml", overrides=_overrides(a.set))
        except (output.CheckpointError, scene.SceneError) as e:
            return _fail(f"--resume {a.resume}: {e}")
        if was.name != sc.name or (a.H_dx is not None and was.dx != sc.dx):
            return _fail(f"--resume {a.resume}: that run is {was.name} at H/dx = {was.H_dx:g}, "
                         f"not {sc.name} at H/dx = {sc.H_dx:g}")
        sc = was
        done = Path(a.resume) / "run.json"
        t_end = sc.t_end if a.t_end is None else a.t_end
        if done.exists():
            info = json.loads(done.read_text())
            if info.get("status") == "ok" and info.get("t", 0.0) >= t_end * (1 - 1e-12):
                print(f"sph: {a.resume}: finished at t = {info['t']:.6g} s >= t_end; nothing to do",
                      file=sys.stderr)
                return EXIT_OK
    try:
        sc.particles()          # a fluid block inside a body is bad input too (built once, kept)
    except scene.SceneError as e:
        return _fail(str(e))
    out = a.resume or a.out or f"results/{sc.name}-Hdx{sc.H_dx:g}-{a.backend}"
    if Path(out).exists() and not Path(out).is_dir():
        return _fail(f"--out {out}: exists and is not a folder")
    print(f"sph: {sc.name}, H/dx = {sc.H_dx:g}, backend {a.backend}, output {out}", file=sys.stderr)
    # SIGTERM (a batch system, `kill`) ends the run like Ctrl-C: run.json and probes kept
    # (signal handlers can only be set from the main thread)
    main_thread = threading.current_thread() is threading.main_thread()
    term = signal.signal(signal.SIGTERM, _terminate) if main_thread else None
    try:
        res = run.simulate(sc, backend=a.backend, t_end=a.t_end, max_steps=a.max_steps,
                           out=None if a.resume else out, resume=a.resume,
                           progress=not a.quiet, threads=a.threads)
    except run.Unstable as e:
        print(f"sph: {e}", file=sys.stderr)
        return EXIT_UNSTABLE
    except run.Interrupted as e:
        hint = f"; go on with: sph run {a.scene} --resume {out}" if e.checkpoint else ""
        print(f"sph: {e}{hint}", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, term)
    print(f"sph: done: {res.steps} steps to t = {res.t:.6g} s in {res.wall_s:.1f} s; output in {res.out}",
          file=sys.stderr)
    return EXIT_OK


def cmd_list(a) -> int:
    from . import scene

    for name in scene.builtin_names():
        try:
            sc = scene.load(name)
            desc = sc.data["scene"]["description"]
        except scene.SceneError as e:
            desc = f"(invalid: {e})"
        print(f"{name:22s} {desc}")
    return EXIT_OK


def cmd_bench(rest: list[str]) -> int:
    from . import bench

    return int(bench.main(rest) or 0)


def cmd_study(rest: list[str]) -> int:
    from . import study

    return int(study.main(rest) or 0)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] == "bench":
        return cmd_bench(argv[1:])
    if argv and argv[0] == "study":
        return cmd_study(argv[1:])
    p = _Parser(prog="sph", description="2D delta-SPH with enhanced solid boundaries")
    sub = p.add_subparsers(dest="verb", required=True, parser_class=_Parser)
    r = sub.add_parser("run", help="run a scene")
    r.add_argument("scene", help="built-in scene name (see `sph list`) or a TOML file")
    r.add_argument("--H-dx", dest="H_dx", type=float, default=None, help="resolution H/dx")
    r.add_argument("--backend", choices=["ref", "fast"], default="fast")
    r.add_argument("--t-end", dest="t_end", type=float, default=None, help="end time (s)")
    r.add_argument("--out", default=None, help="output folder")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scene key, e.g. physics.c0=40")
    r.add_argument("--resume", default=None, metavar="DIR",
                   help="continue the run in DIR with its own scene.toml (--set changes it from there on)")
    r.add_argument("--threads", type=int, default=None, help="numba threads (fast backend)")
    r.add_argument("--max-steps", dest="max_steps", type=int, default=None)
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    sub.add_parser("list", help="list the built-in scenes")
    sub.add_parser("bench", help="benchmark ref against fast (see sph bench --help)")
    sub.add_parser("study", help="speed/accuracy sweeps (see sph study --help)")
    a = p.parse_args(argv)
    return {"run": cmd_run, "list": cmd_list}[a.verb](a)


if __name__ == "__main__":
    sys.exit(main())
