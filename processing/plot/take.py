"""The pictures a user checks a take with (`mocap plot TAKE/`, processing.take.plot_take):
the raw line-in signal around a few cycles with the slot boundaries the decoder found, each
sensor's elevation with dynamic acceleration shaded, and a stick-figure strip of the skeleton.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from ..core.layout import N_SLOTS
from . import pyplot

RAW_CYCLES = 4  # cycles shown in the raw-signal plot
STRIP_PANELS = 8  # stick figures across the take


def plot_raw(segments, frames, path, at_fraction: float = 0.5) -> None:
    """Both channels over a few cycles around `at_fraction` of the take, slot boundaries drawn
    from the decoded cycle start times (slot 0 solid, the others dotted)."""
    from ..wav import iter_blocks, read_info

    plt = pyplot()
    good = np.flatnonzero(frames.good)
    i = good[int(at_fraction * (len(good) - 1))] if len(good) else 0
    t0 = frames.time_s[i]
    cycle = float(np.median(np.diff(frames.time_s))) if len(frames) > 1 else 1 / 60
    t1 = t0 + RAW_CYCLES * cycle
    start = 0.0  # each segment's start on the stream clock
    for seg in segments:
        info = read_info(seg)
        dur = info.n_frames / info.rate
        if start + dur > t0:
            break
        start += dur
    a = max(0, int((t0 - start - 0.1 * cycle) * info.rate))
    n = min(info.n_frames - a, int((t1 - t0 + 0.2 * cycle) * info.rate))
    window = replace(info, data_offset=info.data_offset + a * info.frame_bytes, n_frames=max(n, 0))
    x = np.concatenate(list(iter_blocks(window)) or [np.zeros((0, info.channels), np.float32)])
    t = (start + (a + np.arange(len(x))) / info.rate - t0) * 1e3
    fig, ax = plt.subplots(figsize=(11, 4))
    for c in range(x.shape[1]):
        ax.plot(t, x[:, c], lw=0.8, label=["left", "right"][c] if c < 2 else f"ch {c + 1}")
    near = np.flatnonzero((frames.time_s >= t0 - cycle) & (frames.time_s <= t1))
    for k in near:
        length = frames.time_s[k + 1] - frames.time_s[k] if k + 1 < len(frames) else cycle
        for s in range(N_SLOTS):
            ts = (frames.time_s[k] + s * length / N_SLOTS - t0) * 1e3
            ax.axvline(ts, color="k", lw=1.0 if s == 0 else 0.4, ls="-" if s == 0 else ":", alpha=0.6)
    ax.set_xlim(t[0] if len(t) else 0, t[-1] if len(t) else 1)
    ax.set_xlabel(f"time (ms) from {t0:.3f} s")
    ax.set_ylabel("full scale")
    ax.set_title(f"Raw line-in around {RAW_CYCLES} cycles; lines: decoded slot boundaries (solid: slot 0)")
    ax.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_sticks(pose, path, panels: int = STRIP_PANELS) -> None:
    """The skeleton at regular times: side view (facing to the right) above, front view below."""
    plt = pyplot()
    rig = pose.rig
    j = pose.joint_positions()
    from ..skeleton import bone_starts
    s = bone_starts(rig, j)
    e = j[:, 1:]
    k = np.linspace(0, len(pose.times_s) - 1, panels).round().astype(int)
    lo, hi = np.nanmin(np.concatenate([s, e], 1), axis=(0, 1)), np.nanmax(np.concatenate([s, e], 1), axis=(0, 1))
    pad = 0.1
    fig, axes = plt.subplots(2, panels, figsize=(1.6 * panels, 5.2), squeeze=False)
    for col, f in enumerate(k):
        for row, (h, label) in enumerate(((0, "side (x forward)"), (1, "front (y left)"))):
            ax = axes[row, col]
            for b, bone in enumerate(rig.bones):
                color = "C3" if bone.sensor else "0.6"
                ax.plot([s[f, b, h], e[f, b, h]], [s[f, b, 2], e[f, b, 2]], color=color, lw=2)
            ax.set_xlim(lo[h] - pad, hi[h] + pad)
            ax.set_ylim(lo[2] - pad, hi[2] + pad)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
            if row == 0:
                ax.set_title(f"{pose.times_s[f]:.1f} s", fontsize=9)
            if col == 0:
                ax.set_ylabel(label, fontsize=9)
    fig.suptitle(f"Rig {rig.name}: bones with a sensor in red, the others grey")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_all(result, out_dir) -> list[Path]:
    """The three take plots for a processing.take.TakeResult; returns the files written."""
    from .orientation import plot_elevation

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "raw.png", out / "elevation.png", out / "sticks.png"]
    plot_raw(result.config.segments, result.frames, paths[0])
    plot_elevation(result.directions, paths[1])
    plot_sticks(result.pose, paths[2])
    return paths
