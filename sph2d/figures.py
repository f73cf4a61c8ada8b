"""Figures of a run (matplotlib, Agg): particles coloured by pressure, probe signals."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import output  # noqa: E402


def snapshot_files(out: Path) -> list[Path]:
    return sorted(Path(out).glob("snap_*.npz"))


def plot_snapshot(ax, snap: dict, scene, vmax=None, boundary=None, size=None):
    """Particles coloured by p/(rho0 g H) (or p in Pa without gravity), free surface marked."""
    H = scene.H
    ph = scene.data["physics"]
    pref = ph["rho0"] * ph["g"] * H if ph["g"] > 0 else 1.0
    x = snap["x"] / H
    s = size if size is not None else max(0.3, 2000.0 / max(len(x), 1))
    if boundary is not None and len(boundary):
        ax.scatter(boundary[:, 0] / H, boundary[:, 1] / H, s=s, c="0.6", lw=0)
    sc = ax.scatter(x[:, 0], x[:, 1], c=snap["p"] / pref, s=s, lw=0, cmap="viridis",
                    vmin=0, vmax=vmax)
    if "is_surface" in snap:
        fs = snap["is_surface"].astype(bool)
        ax.scatter(x[fs, 0], x[fs, 1], s=s, c="red", lw=0)
    ax.set_aspect("equal")
    ax.set_xlabel("x / H")
    ax.set_ylabel("y / H")
    tn = float(snap["t"]) / scene.t_ref
    ax.set_title(f"t sqrt(g/H) = {tn:.3g}" if ph["g"] > 0 else f"t = {float(snap['t']):.4g} s")
    return sc


def _snap_times(files) -> np.ndarray:
    out = []
    for f in files:
        with np.load(f) as z:
            out.append(float(z["t"]))
    return np.asarray(out)


def pick_snapshots(files, scene, n: int = 4) -> list[Path]:
    """The snapshots at the scene's times_nd instants (plus the last), else n evenly spaced."""
    if len(files) <= n:
        return list(files)
    want = [tn * scene.t_ref for tn in scene.data["output"]["times_nd"]]
    if want:
        ts = _snap_times(files)
        idx = sorted({int(np.argmin(np.abs(ts - w))) for w in want} | {len(files) - 1})
        return [files[k] for k in idx]
    idx = np.linspace(0, len(files) - 1, n).round().astype(int)
    return [files[k] for k in idx]


def animate(out: Path, scene, path: Path | None = None, max_frames: int = 80, fps: int = 8) -> Path:
    """A GIF of the snapshots (particles coloured by pressure), written atomically."""
    from matplotlib.animation import PillowWriter

    out = Path(out)
    files = snapshot_files(out)
    if len(files) > max_frames:
        files = [files[k] for k in np.linspace(0, len(files) - 1, max_frames).round().astype(int)]
    path = out / "animation.gif" if path is None else Path(path)
    bnd = scene.particles().boundary.x if scene.bodies else None
    with np.load(files[0]) as z:
        first = dict(z)
    vmax = float(np.percentile(first["p"], 99.5)) / _pref(scene) or None
    fig, ax = plt.subplots(figsize=(7, 4.5))

    def draw(f):
        ax.clear()
        with np.load(f) as z:
            plot_snapshot(ax, dict(z), scene, vmax=vmax, boundary=bnd)
        d = scene.domain() / scene.H
        ax.set_xlim(d[0]), ax.set_ylim(d[1])

    def write(tmp):
        w = PillowWriter(fps=fps)
        with w.saving(fig, tmp, dpi=80):
            for f in files:
                draw(f)
                w.grab_frame()

    output.atomic_write_path(path, write)
    plt.close(fig)
    return path


def _pref(scene) -> float:
    ph = scene.data["physics"]
    return ph["rho0"] * ph["g"] * scene.H if ph["g"] > 0 else 1.0


def velocity_figure(out: Path, scene, t_nd: float, window, path: Path | None = None) -> Path:
    """Velocity vectors near a feature (the paper's Fig. 5 right: the knife edge at t* = 2.02)."""
    out = Path(out)
    files = snapshot_files(out)
    ts = _snap_times(files)
    f = files[int(np.argmin(np.abs(ts - t_nd * scene.t_ref)))]
    with np.load(f) as z:
        snap = dict(z)
    H = scene.H
    x, u = snap["x"] / H, snap["u"] / np.sqrt(scene.g * H) if scene.g > 0 else snap["u"]
    x0, x1, y0, y1 = window
    sel = (x[:, 0] > x0) & (x[:, 0] < x1) & (x[:, 1] > y0) & (x[:, 1] < y1)
    fig, ax = plt.subplots(figsize=(6, 6 * (y1 - y0) / (x1 - x0)))
    if scene.bodies:
        b = scene.particles().boundary.x / H
        bs = (b[:, 0] > x0) & (b[:, 0] < x1) & (b[:, 1] > y0) & (b[:, 1] < y1)
        ax.scatter(b[bs, 0], b[bs, 1], s=2, c="0.6", lw=0)
    speed = np.linalg.norm(u[sel], axis=1)
    q = ax.quiver(x[sel, 0], x[sel, 1], u[sel, 0], u[sel, 1], speed, cmap="plasma",
                  scale=40, width=0.002)
    fig.colorbar(q, ax=ax, shrink=0.8, label="|u| / sqrt(g H)")
    ax.set_xlim(x0, x1), ax.set_ylim(y0, y1), ax.set_aspect("equal")
    ax.set_title(f"velocity at t sqrt(g/H) = {float(snap['t']) / scene.t_ref:.3g}")
    ax.set_xlabel("x / H"), ax.set_ylabel("y / H")
    return _save(fig, out / "velocity.png" if path is None else Path(path))


def run_figures(out: Path, scene) -> list[Path]:
    """Write snapshots.png, probes.png (with probes), velocity.png (with a velocity window)
    and animation.gif (with more than two snapshots)."""
    out = Path(out)
    written = []
    files = snapshot_files(out)
    o = scene.data["output"]
    if files:
        pick = pick_snapshots(files, scene)
        # colour scale from the first snapshot (impact peaks would wash out the flow)
        with np.load(files[0]) as z:
            p0 = float(np.percentile(z["p"], 99.5)) / _pref(scene)
        vmax = 1.2 * p0 if p0 > 0 else None
        fig, axes = plt.subplots(1, len(pick), figsize=(4.2 * len(pick), 4), squeeze=False)
        bnd = None
        if scene.bodies:
            bnd = scene.particles().boundary.x
        for ax, f in zip(axes[0], pick):
            with np.load(f) as z:
                sc = plot_snapshot(ax, dict(z), scene, vmax=vmax, boundary=bnd)
        fig.colorbar(sc, ax=axes[0].tolist(), shrink=0.8,
                     label="p / (rho0 g H)" if scene.g > 0 else "p (Pa)")
        written.append(_save(fig, out / "snapshots.png"))
        if o["velocity_window"] and len(files) > 1:
            written.append(velocity_figure(out, scene, o["velocity_t_nd"], o["velocity_window"]))
        if o["animation"] and len(files) > 2:
            written.append(animate(out, scene))
    if (out / "probes.csv").exists():
        d = output.read_probes_csv(out / "probes.csv")
        names = [k for k in d if k not in ("t", "t_nd") and not k.endswith("_nd")]
        if names:
            fig, ax = plt.subplots(figsize=(7, 4))
            for n in names:
                ax.plot(d["t_nd"], d[f"{n}_nd"], lw=0.8, label=n)
            ax.set_xlabel("t sqrt(g/H)")
            ax.set_ylabel("p / (rho0 g H)")
            ax.legend(ncol=3, fontsize=8)
            ax.grid(alpha=0.3)
            written.append(_save(fig, out / "probes.png"))
    return written


def _save(fig, path: Path) -> Path:
    output.atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=110, bbox_inches="tight"))
    plt.close(fig)
    return path
