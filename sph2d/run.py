"""The driver: assemble the stages a scene needs and run them on a backend.

Per RK4 stage (DESIGN.md section 3):

1. ``boundary``      mirror fluid fields onto the boundary particles (only with bodies)
2. ``rhs``           eq. 4-5 (neighbour search, density gradient when xi > 0, all terms)

Per step: ``integrate`` (the RK4 updates), ``splash`` (only when ``[physics]
splash_reset``: :func:`sph_ref.scheme.splash_reset` after each step), ``wall_contact``
(only with bodies and ``[physics] wall_contact``:
:func:`sph_ref.boundary.reflect_through_walls` after each step), ``checks`` (NaN, density range,
domain, bodies), ``probes`` (only with probes). At output times: ``free_surface``
(only when the scene asks for it) and ``output`` (snapshots, checkpoint).
``run.json`` lists the seconds spent in each stage that ran, and only those.

Free surface from the rhs (section 3: "very low cost if the renormalization matrix is
already computed"): when the backend's ``scheme.rhs`` takes ``moments`` and xi != 0,
the output at time t is written after the next step's k1 (the rhs at the output state)
was computed with ``moments=True``, and ``free_surface.detect`` gets that M_i and eq. 7
sum (only step 2 runs); the other stages and steps do not ask for them. The stage time
``free_surface`` is then step 2 plus that rhs call's time above the mean plain rhs call
(taken off ``rhs``). At the end of a run (no next step) the detection is the plain one.

A backend is a package name, "ref" (sph_ref) or "fast" (sph_fast); its modules
provide the same functions: ``scheme.rhs``, ``boundary.mirror``,
``boundary.probe``, ``free_surface.detect`` and ``operators.matrix_M`` (splash stage).
"""
from __future__ import annotations

import importlib
import inspect
import json
import math
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sph_ref import boundary as boundary_mod
from . import output
from sph_ref.integrate import rk4_step, time_step
from sph_ref.free_surface import LAM_SURFACE, min_eigenvalue
from sph_ref.scheme import eos, splash_reset
from sph_ref.state import Fluid

BACKENDS = {"ref": "sph_ref", "fast": "sph_fast"}


class Unstable(RuntimeError):
    """The run became unstable: NaN, density out of range, a particle out of the
    domain or inside a body. Carries the step, time and reason."""

    def __init__(self, step: int, t: float, t_nd: float, reason: str, checkpoint=None):
        self.step, self.t, self.t_nd, self.reason, self.checkpoint = step, t, t_nd, reason, checkpoint
        where = f"; last good checkpoint: {checkpoint}" if checkpoint else "; no checkpoint was written"
        nd = f" (t sqrt(g/H) = {t_nd:.4g})" if t_nd is not None else ""
        super().__init__(f"unstable at step {step}, t = {t:.6g} s{nd}: {reason}{where}")


class Interrupted(KeyboardInterrupt):
    """The run was interrupted (Ctrl-C; SIGTERM through the CLI) after ``step`` steps:
    run.json says "interrupted", probes.csv holds the signals so far, and the last
    checkpoint (written at the last output time) is where --resume goes on from."""

    def __init__(self, step: int, t: float, t_nd, checkpoint=None):
        self.step, self.t, self.t_nd, self.checkpoint = step, t, t_nd, checkpoint
        nd = f" (t sqrt(g/H) = {t_nd:.4g})" if t_nd is not None else ""
        where = f"; last checkpoint: {checkpoint}" if checkpoint else "; no checkpoint was written"
        super().__init__(f"interrupted after step {step}, t = {t:.6g} s{nd}{where}")


@dataclass
class State:
    """Final fluid state of a run: x, u, rho, p, m."""

    x: np.ndarray
    u: np.ndarray
    rho: np.ndarray
    p: np.ndarray
    m: np.ndarray


@dataclass
class Result:
    """What :func:`simulate` returns (DESIGN.md section 6)."""

    state: State
    t: float
    steps: int
    probes: dict = field(default_factory=dict)  # name -> (t array, p array)
    out: Path | None = None
    stages: dict = field(default_factory=dict)
    wall_s: float = 0.0


def backend(name: str):
    """The module namespace of a backend: an object with scheme, boundary, free_surface."""
    if name not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {name!r}")
    pkg = BACKENDS[name]

    class _B:
        def __getattr__(self, mod):
            return importlib.import_module(f"{pkg}.{mod}")

    return _B()


class _Timer:
    def __init__(self):
        self.s: dict[str, float] = {}

    def add(self, name, dt):
        self.s[name] = self.s.get(name, 0.0) + dt


def _versions() -> dict:
    import numba
    import scipy

    return {"python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "numba": numba.__version__}


def output_times(scene, t_end: float) -> np.ndarray:
    """Snapshot times: every ``[output] every`` s, the ``times_nd`` instants and t_end."""
    o = scene.data["output"]
    ts = [t_end]
    if o["every"] > 0:
        n = int(math.floor(t_end / o["every"] + 1e-9))
        ts += [k * o["every"] for k in range(1, n + 1)]
    ts += [tn * scene.t_ref for tn in o["times_nd"] if tn * scene.t_ref <= t_end]
    ts = np.unique(np.round(np.asarray(ts, float), 12))
    return ts[ts > 0]


def simulate(scene, backend="fast", t_end=None, max_steps=None, out=None, resume=None,
             progress=False, threads=None) -> Result:
    """Run a scene from rest (or from the checkpoint in ``resume``) to t_end.

    ``out``: output folder (None: keep everything in memory, write nothing).
    ``resume``: an output folder holding checkpoint.npz; the run continues there.
    Raises :class:`Unstable` when the run blows up (run.json records it).
    """
    wall0 = time.perf_counter()
    name = backend
    B = globals()["backend"](name)
    if threads is not None and name == "fast":
        import numba
        numba.set_num_threads(int(threads))
    phys = scene.physics()
    parts = scene.particles()
    fluid, bnd = parts.fluid, parts.boundary
    has_bodies = bnd.n > 0
    t_end = scene.t_end if t_end is None else float(t_end)
    max_steps = int(scene.data["time"]["max_steps"] if max_steps is None else max_steps)
    cfl = float(scene.data["time"]["cfl"])
    o = scene.data["output"]
    t_ref, H = scene.t_ref, scene.H
    p_ref = phys.rho0 * scene.g * H if scene.g > 0 else phys.rho0 * phys.c0 ** 2
    rho_lo = scene.data["time"]["rho_min"] * phys.rho0
    rho_hi = scene.data["time"]["rho_max"] * phys.rho0
    dom = scene.domain()
    profiles = scene.profiles() if has_bodies else []
    if profiles:
        # which particles are measured exactly: within 1.25 dx of a wall surface or dx of a
        # boundary particle (boundary.WallBand, a table built once)
        band = boundary_mod.WallBand(profiles, bnd.x, scene.dx)
    probe_names, probe_pts = scene.probe_points()
    timer = _Timer()
    # detection from the k1 rhs of the step after an output (see the module docstring)
    reuse = (bool(o["free_surface"]) and phys.xi != 0.0
             and "moments" in inspect.signature(B.scheme.rhs).parameters)
    plain_rhs = [0.0, 0]   # seconds and number of rhs calls without moments

    if resume is not None:
        out = Path(resume)
    out = None if out is None else Path(out)
    t, step, snap_k = 0.0, 0, 0
    probe_t: list[float] = []
    probe_p: list[np.ndarray] = []
    pvd: list[tuple[float, str]] = []
    dt_min, dt_max = math.inf, 0.0
    counts0 = [0, 0, 0]  # grad_fallback, splash resets, wall reflections
    wall_prev, segments = 0.0, 1   # a resumed run adds its segments' wall times
    if resume is not None:
        ck = output.load_checkpoint(out)
        fluid = Fluid(ck["x"], ck["u"], ck["rho"], ck["m"])
        t, step, snap_k = float(ck["t"]), int(ck["step"]), int(ck["snap_k"])
        probe_t = list(ck["probe_t"])
        probe_p = list(ck["probe_p"].reshape(len(probe_t), len(probe_names)))
        pvd = [(float(a), str(b)) for a, b in zip(ck["pvd_t"], ck["pvd_name"])]
        dt_min, dt_max = float(ck["dt_min"]), float(ck["dt_max"])
        counts0 = [int(c) for c in ck["counts"]] if "counts" in ck else [0, 0, 0]
        # wall time of the segments before this one (NaN: a checkpoint that did not say)
        wall_prev = float(ck["wall_total"]) if "wall_total" in ck else math.nan
        segments = int(ck["segments"]) + 1 if int(ck.get("segments", 0)) > 0 else 0  # 0: unknown
    elif out is not None:
        out.mkdir(parents=True, exist_ok=True)
        output.write_text(out / "scene.toml", scene.to_toml())

    grad_fallback = [counts0[0]]   # running totals, carried by the checkpoint
    splash = bool(scene.data["physics"]["splash_reset"])
    n_reset = [counts0[1]]

    reflect = has_bodies and bool(scene.data["physics"]["wall_contact"])
    n_reflect = [counts0[2]]

    def wall_depth(f: Fluid, reflect_now: bool = False):
        """Signed distance behind the walls (-inf far from them); reflects when asked."""
        # only particles near a wall (boundary.WallBand: within 1.25 dx of a wall surface or
        # dx of a boundary particle, the band 4 dx deep behind every wall; a particle moves
        # less than dx per step, so none gets deeper unseen) are measured exactly; one deeper
        # than dx is reported, not reflected
        cand = band.candidates(f.x)
        depth = np.full(f.n, -np.inf)
        if reflect_now:
            x, u, k, dc = boundary_mod.reflect_through_walls(f.x, f.u, profiles, cand, scene.dx)
            n_reflect[0] += len(k)
            depth[cand] = dc
            return Fluid(x, u, f.rho, f.m) if len(k) else f, depth
        if len(cand):
            depth[cand] = np.max([p.signed_distance(f.x[cand]) for p in profiles], axis=0)
        return depth

    def reflect_walls(f: Fluid):
        """The ``wall_contact`` stage: sph_ref.boundary.reflect_through_walls after each step."""
        t0 = time.perf_counter()
        out_ = wall_depth(f, reflect_now=True)
        timer.add("wall_contact", time.perf_counter() - t0)
        return out_

    def reset_splash(f: Fluid) -> Fluid:
        """The ``splash`` stage: splash particles at p < 0 go back to rho0 (see scheme.splash_reset)."""
        t0 = time.perf_counter()
        # only particles in tension can be reset: eq. 6 at those, over all fluid sources
        # (fluid neighbours only, see splash_reset)
        tense = f.rho < phys.rho0
        lam = np.ones(f.n)
        if tense.any():
            V = f.V
            M = B.operators.matrix_M(f.x[tense], V[tense], phys.h, (f.x[~tense], V[~tense]))
            lam[tense] = min_eigenvalue(np.asarray(M))
        rho, k = splash_reset(f.rho, lam, phys.rho0, LAM_SURFACE)
        n_reset[0] += k
        timer.add("splash", time.perf_counter() - t0)
        return Fluid(f.x, f.u, rho, f.m) if k else f

    def deriv(f: Fluid, tt: float, moments: list | None = None):
        """The rhs; ``moments``: a list that receives info["moments"] (rhs asked for them)."""
        b = None
        if has_bodies:
            t0 = time.perf_counter()
            b = B.boundary.mirror(bnd, f.x, f.u, f.rho, f.m, phys)
            timer.add("boundary", time.perf_counter() - t0)
        t0 = time.perf_counter()
        if moments is None:
            drho, du, dx, info = B.scheme.rhs(f.x, f.u, f.rho, f.m, phys, b)
            dt_ = time.perf_counter() - t0
            plain_rhs[0] += dt_
            plain_rhs[1] += 1
            timer.add("rhs", dt_)
        else:
            drho, du, dx, info = B.scheme.rhs(f.x, f.u, f.rho, f.m, phys, b, moments=True)
            dt_ = time.perf_counter() - t0
            extra = max(dt_ - plain_rhs[0] / plain_rhs[1], 0.0) if plain_rhs[1] else 0.0
            timer.add("rhs", dt_ - extra)
            timer.add("free_surface", extra)
            moments.append(info.get("moments"))
        grad_fallback[0] += int(info.get("grad_fallback", 0))
        return drho, du, dx

    def record_probes(f: Fluid, tt: float):
        if not probe_names:
            return
        t0 = time.perf_counter()
        probe_t.append(tt)
        probe_p.append(np.asarray(B.boundary.probe(probe_pts, f.x, f.rho, f.m, phys), float))
        timer.add("probes", time.perf_counter() - t0)

    def write_output(f: Fluid, tt: float, moments=None, gf=None):
        """Snapshot and checkpoint at an output time. ``moments``: (M, eq. 7 sum) of the rhs
        at f, or None (plain detection); ``gf``: the grad_fallback total to checkpoint (the
        one before that rhs, which a resumed run computes again)."""
        nonlocal snap_k
        t0 = time.perf_counter()
        if o["free_surface"]:
            b = (bnd.x, bnd.V) if has_bodies else None
            if moments is None:
                fs = B.free_surface.detect(f.x, f.V, phys.h, b)
            else:
                fs = B.free_surface.detect(f.x, f.V, phys.h, b, moments=moments)
            timer.add("free_surface", time.perf_counter() - t0)
            t0 = time.perf_counter()
            extra = {"is_surface": np.asarray(fs.is_surface), "normal": np.asarray(fs.normal)}
        else:
            extra = {}
        if out is not None and o["snapshots"]:
            p = eos(f.rho, phys.c0, phys.rho0)
            output.write_snapshot(out, snap_k, t=tt, t_nd=tt / t_ref, x=f.x, u=f.u, rho=f.rho, p=p,
                              m=f.m, **extra)
            if o["vtu"]:
                vname = f"snap_{snap_k:05d}.vtu"
                output.write_vtu(out / vname, f.x, {"u": f.u, "rho": f.rho, "p": p, **extra})
                pvd.append((tt, vname))
                output.write_pvd(out / "particles.pvd", pvd)
        snap_k += 1
        if out is not None:
            _write_probes(out)
            output.save_checkpoint(out, x=f.x, u=f.u, rho=f.rho, m=f.m, t=tt, step=step, snap_k=snap_k,
                               probe_t=np.asarray(probe_t, float),
                               probe_p=np.asarray(probe_p, float).reshape(-1),
                               pvd_t=np.asarray([a for a, _ in pvd], float),
                               pvd_name=np.asarray([b for _, b in pvd], dtype="U64"),
                               dt_min=dt_min, dt_max=dt_max,
                               counts=np.array([grad_fallback[0] if gf is None else gf,
                                                n_reset[0], n_reflect[0]]),
                               wall_total=wall_prev + time.perf_counter() - wall0,
                               segments=segments)
        timer.add("output", time.perf_counter() - t0)

    def _write_probes(d: Path):
        if probe_names:
            output.write_probes_csv(d / "probes.csv", probe_names, probe_t, t_ref,
                                np.asarray(probe_p, float).reshape(-1, len(probe_names)), p_ref)

    def run_json(status: str, reason: str = ""):
        if out is None:
            return
        info = {
            "scene": scene.name, "backend": name, "status": status, "reason": reason,
            "steps": step, "t": t, "t_nd": t / t_ref, "t_end": t_end,
            "wall_s": time.perf_counter() - wall0,
            # over every segment of a resumed run (null: an older checkpoint did not carry it)
            "wall_s_total": None if math.isnan(wall_prev) else wall_prev + time.perf_counter() - wall0,
            "segments": segments if segments else None,
            "particles": {"fluid": int(fluid.n), "boundary": int(bnd.n)},
            "stages": {k: round(v, 6) for k, v in timer.s.items()},
            "H": H, "H_dx": scene.H_dx, "dx": scene.dx, "h": phys.h, "c0": phys.c0, "cfl": cfl,
            "dt_min": dt_min if step else None, "dt_max": dt_max if step else None,
            "grad_fallback": grad_fallback[0], "snapshots": snap_k,
            "splash_resets": n_reset[0] if splash else None,
            "wall_reflections": n_reflect[0] if reflect else None,
            "threads": _threads(name), "versions": _versions(),
        }
        output.write_json(out / "run.json", info)

    def check(f: Fluid, wall_contact=None) -> str:
        t0 = time.perf_counter()
        try:
            if not (np.isfinite(f.x).all() and np.isfinite(f.u).all() and np.isfinite(f.rho).all()):
                return "NaN or infinity in the particle state"
            lo, hi = f.rho.min(), f.rho.max()
            if lo < rho_lo or hi > rho_hi:
                return (f"density {lo / phys.rho0:.4g}..{hi / phys.rho0:.4g} rho0 left the allowed range "
                        f"[{rho_lo / phys.rho0:g}, {rho_hi / phys.rho0:g}] rho0 ([time] rho_min/rho_max)")
            # out of the domain: more than dx/2 outside the box (the same tolerance as walls,
            # since a tank's walls usually coincide with the box)
            tol = 0.5 * scene.dx
            outside = ((f.x[:, 0] < dom[0, 0] - tol) | (f.x[:, 0] > dom[0, 1] + tol) |
                       (f.x[:, 1] < dom[1, 0] - tol) | (f.x[:, 1] > dom[1, 1] + tol))
            if outside.any():
                k = int(np.argmax(outside))
                return f"particle {k} left the domain at ({f.x[k, 0]:.4g}, {f.x[k, 1]:.4g}) m"
            if profiles:
                # a particle has entered a body when its centre is more than dx/2 on the solid
                # side of a wall: past the plane where the first boundary layer begins (with
                # the wall-contact stage on, only a particle that jumped more than that in one
                # step; see reflect_walls)
                depth = wall_depth(f) if wall_contact is None else wall_contact
                if (depth > 0.5 * scene.dx).any():
                    k = int(np.argmax(depth))
                    return (f"particle {k} entered a body at ({f.x[k, 0]:.4g}, {f.x[k, 1]:.4g}) m, "
                            f"{depth[k] / scene.dx:.2g} dx behind the wall")
            return ""
        finally:
            timer.add("checks", time.perf_counter() - t0)

    times = output_times(scene, t_end)
    next_k = int(np.searchsorted(times, t + 1e-12 * max(1.0, t_end)))
    pending = False  # an output of the current state waits for the next k1's moments
    if resume is None:
        record_probes(fluid, 0.0)
        if reuse:
            pending = True
        else:
            write_output(fluid, 0.0)
    last_probe = t
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=round(t_end / t_ref, 4), initial=round(t / t_ref, 4), unit="t*",
                   mininterval=1.0,  # at most one refresh a second (logs stay small)
                   bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} t* [{elapsed}<{remaining}{postfix}]")
    try:
        while t < t_end * (1 - 1e-12) and step < max_steps:
            if pending:
                gf, mom = grad_fallback[0], []
                k1 = deriv(fluid, t, moments=mom)
                write_output(fluid, t, moments=mom[0], gf=gf)
                pending = False
            else:
                k1 = deriv(fluid, t)
            t0 = time.perf_counter()
            dt = time_step(phys.h, phys.c0, fluid.u, k1[1], cfl)
            target = times[next_k] if next_k < len(times) else t_end
            if t + dt > target:
                dt = target - t
            timer.add("integrate", time.perf_counter() - t0)
            new = rk4_step(fluid, t, dt, deriv, k1)
            if splash:
                new = reset_splash(new)
            depth = None
            if reflect:
                new, depth = reflect_walls(new)
            reason = check(new, depth)
            if reason:
                if bar:
                    bar.close()
                if out is not None:  # keep what was computed: probes up to the last good step
                    _write_probes(out)
                    if o["figures"]:
                        from . import figures
                        figures.run_figures(out, scene)
                run_json("unstable", reason)
                ck = (out / output.CHECKPOINT) if out is not None and (out / output.CHECKPOINT).exists() else None
                raise Unstable(step + 1, t + dt, (t + dt) / t_ref if scene.g > 0 else None, reason, ck)
            fluid, t, step = new, t + dt, step + 1
            dt_min, dt_max = min(dt_min, dt), max(dt_max, dt)
            if o["probe_every"] <= 0 or t - last_probe >= o["probe_every"] * (1 - 1e-9):
                record_probes(fluid, t)
                last_probe = t
            if next_k < len(times) and t >= times[next_k] * (1 - 1e-12):
                if reuse:
                    pending = True
                else:
                    write_output(fluid, t)
                next_k += 1
            if bar:
                bar.n = round(t / t_ref, 4)
                bar.set_postfix_str(f"step {step}, {step / (time.perf_counter() - wall0):.1f} steps/s",
                                    refresh=False)
                bar.update(0)
    except KeyboardInterrupt:   # Ctrl-C (or SIGTERM through the CLI): keep what was computed
        if bar:
            bar.close()
        ck = (out / output.CHECKPOINT) if out is not None and (out / output.CHECKPOINT).exists() else None
        if out is not None:
            _write_probes(out)
            run_json("interrupted", f"interrupted after step {step}")
        raise Interrupted(step, t, t / t_ref if scene.g > 0 else None, ck) from None
    if bar:
        bar.close()
    if pending:  # no next step: the plain detection
        write_output(fluid, t)
    if out is not None and next_k < len(times):
        write_output(fluid, t)  # stopped by max_steps: keep the final state too
    if out is not None and o["figures"]:
        t0 = time.perf_counter()
        from . import figures
        figures.run_figures(out, scene)
        timer.add("figures", time.perf_counter() - t0)
    run_json("ok")
    probes = {}
    if probe_names:
        P = np.asarray(probe_p, float).reshape(-1, len(probe_names))
        probes = {n: (np.asarray(probe_t, float), P[:, k]) for k, n in enumerate(probe_names)}
    state = State(fluid.x, fluid.u, fluid.rho, eos(fluid.rho, phys.c0, phys.rho0), fluid.m)
    return Result(state, t, step, probes, out, dict(timer.s), time.perf_counter() - wall0)


def _threads(name: str) -> int:
    if name != "fast":
        return 1
    import numba
    return int(numba.get_num_threads())


def read_run_json(out) -> dict:
    return json.loads((Path(out) / "run.json").read_text())
