"""Figures of a run (matplotlib, Agg): particles coloured by pressure, probe signals."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import io  # noqa: E402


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


def run_figures(out: Path, scene) -> list[Path]:
    """Write snapshots.png (a few snapshots) and probes.png (when there are probes)."""
    out = Path(out)
    written = []
    files = snapshot_files(out)
    if files:
        pick = files if len(files) <= 4 else [files[0], files[len(files) // 3],
                                               files[2 * len(files) // 3], files[-1]]
        fig, axes = plt.subplots(1, len(pick), figsize=(4.2 * len(pick), 4), squeeze=False)
        bnd = None
        if scene.bodies:
            bnd = scene.particles().boundary.x
        for ax, f in zip(axes[0], pick):
            with np.load(f) as z:
                sc = plot_snapshot(ax, dict(z), scene, boundary=bnd)
        fig.colorbar(sc, ax=axes[0].tolist(), shrink=0.8,
                     label="p / (rho0 g H)" if scene.g > 0 else "p (Pa)")
        written.append(_save(fig, out / "snapshots.png"))
    if (out / "probes.csv").exists():
        d = io.read_probes_csv(out / "probes.csv")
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
    io.atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=110, bbox_inches="tight"))
    plt.close(fig)
    return path
