"""Orientation plots: limb elevation over time, and a range recording's coverage."""
from __future__ import annotations

import numpy as np

from ..core.layout import N_SENSORS
from ..core.orientation import elevation_deg
from ..core.runs import true_runs
from . import pyplot

AXIS_TARGETS = {"+x": (1, 0, 0), "-x": (-1, 0, 0), "+y": (0, 1, 0), "-y": (0, -1, 0),
                "+z": (0, 0, 1), "-z": (0, 0, -1)}


def plot_elevation(d, path, flag_g: float | None = None) -> None:
    """Per sensor, elevation (deg) over time; frames whose dynamic part exceeds flag_g
    (default: the CSV's dyn_flag_g, else 0.05 g) are shaded; gaps in seq stay gaps."""
    plt = pyplot()
    flag_g = flag_g if flag_g is not None else float(d.meta.get("dyn_flag_g", 0.05))
    el = elevation_deg(d.direction)
    gap = np.concatenate([[False], np.diff(d.seq) != 1])
    t = d.time_s
    fig, axes = plt.subplots(N_SENSORS, 1, figsize=(10, 1.8 * N_SENSORS), sharex=True, squeeze=False)
    for k, ax in enumerate(axes[:, 0]):
        y = el[:, k].copy()
        tt = t.copy()
        if gap.any():  # a NaN between runs breaks the line at each gap
            idx = np.flatnonzero(gap)
            y, tt = np.insert(y, idx, np.nan), np.insert(tt, idx, np.nan)
        ax.plot(tt, y, lw=1, color="C0")
        for a, b in zip(*true_runs(d.dyn[:, k] > flag_g)):
            ax.axvspan(t[a], t[min(b, len(t) - 1)], color="C3", alpha=0.2, lw=0)
        ax.set_ylim(-95, 95)
        ax.set_yticks([-90, -45, 0, 45, 90])
        ax.set_ylabel(f"s{k + 1} elev. (deg)")
        if f"s{k + 1}" in d.meta.get("unused_sensors", []):
            ax.text(0.5, 0.5, "not worn (the rig does not use it)", transform=ax.transAxes, ha="center", va="center")
        if d.conf is not None:  # the confidence (0..1) on the right axis, scaled to 0..90
            c = d.conf[:, k].copy()
            if gap.any():
                c = np.insert(c, np.flatnonzero(gap), np.nan)
            ax.plot(tt, 90 * c, lw=0.6, color="C2", alpha=0.8)
        ax.grid(alpha=0.3)
    conf = "; green: confidence x 90" if d.conf is not None else ""
    axes[0, 0].set_title(f"Limb elevation; shaded: dynamic acceleration > {flag_g:g} g{conf}")
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_coverage(f: np.ndarray, still: np.ndarray, path, title: str = "") -> None:
    """Which orientations a range recording visited: per sensor, the direction of its
    reading (sensor frame) as longitude/latitude; still frames dark, the rest light;
    the six axis-aligned targets marked."""
    plt = pyplot()
    n = np.linalg.norm(f, axis=-1, keepdims=True)
    u = f / np.where(n > 0, n, 1)
    lon = np.degrees(np.arctan2(u[..., 1], u[..., 0]))
    lat = np.degrees(np.arcsin(np.clip(u[..., 2], -1, 1)))
    fig, axes = plt.subplots(1, N_SENSORS, figsize=(3.2 * N_SENSORS, 3.4), squeeze=False, sharey=True)
    for k, ax in enumerate(axes[0]):
        ax.scatter(lon[:, k], lat[:, k], s=2, color="0.75", label="moving")
        ax.scatter(lon[still[:, k], k], lat[still[:, k], k], s=4, color="C0", label="still")
        for name, v in AXIS_TARGETS.items():
            tl = np.degrees(np.arctan2(v[1], v[0])) if (v[0] or v[1]) else 0.0
            ta = np.degrees(np.arcsin(v[2]))
            hit = np.any(still[:, k] & (u[:, k] @ np.array(v, float) > np.cos(np.radians(20))))
            ax.scatter([tl], [ta], marker="o", s=120, facecolors="none",
                       edgecolors="C2" if hit else "C3", linewidths=2)
            ax.annotate(name, (tl, ta), textcoords="offset points", xytext=(6, 6), fontsize=8,
                        color="C2" if hit else "C3")
        ax.set_xlim(-190, 190)
        ax.set_ylim(-95, 95)
        ax.set_title(f"sensor {k + 1}")
        ax.set_xlabel("longitude (deg)")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("latitude (deg)")
    fig.suptitle(title or "Range calibration coverage (green: visited while still, red: missing)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
