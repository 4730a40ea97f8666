#!/usr/bin/env python3
"""The worked example of docs/WARPING.md: warp the built-in `reach` motion's right arm through
two pose constraints added with `mocap warp`, and draw before/after pictures.

    .venv/bin/python tools/warp_example.py --out out/warp-example

Writes OUT/take/take.toml and OUT/take/edits.toml (by running `mocap warp`), OUT/warp_elevation.png and
OUT/warp_strip.png, and prints each constraint's error and the warnings. Needs no data files.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from processing.bvh import bvh_to_world  # noqa: E402
from processing.cli import main as mocap  # noqa: E402
from processing.motions import reach  # noqa: E402
from processing.rig import load_rig  # noqa: E402
from processing.skeleton import bone_starts, chain_positions  # noqa: E402
from processing.warp import apply_warp, warp_curves  # noqa: E402
from processing.edits import load_edits  # noqa: E402

# (BVH joint at the bone's start, at its end (None: the joint's end site)) for the arm rig's bones
BONES = {"upper_arm_r": ("RightArm", "RightForeArm"), "forearm_r": ("RightForeArm", "RightHand"),
         "hand_r": ("RightHand", None)}
STRIP_TIMES_S = [1.0, 1.6, 2.0, 2.4, 2.8, 3.4, 3.8, 4.3, 4.8, 5.4, 6.0]
STRIP_SPACING_M = 0.75


def arm_directions():
    """Frame times and the right arm's unit bone directions (n, 3, 3) in our world frame (z up)."""
    m = reach()
    pos, _ = m.world_transforms()
    end = m.end_positions()
    dirs = []
    for start, stop in BONES.values():
        a = pos[:, m.index(start)]
        b = pos[:, m.index(stop)] if stop else end[:, m.index(start)]
        d = bvh_to_world(b - a)
        dirs.append(d / np.linalg.norm(d, axis=1, keepdims=True))
    return m.times, np.stack(dirs, axis=1)


def elevation_deg(d):
    return np.degrees(np.arcsin(np.clip(d[..., 2], -1, 1)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("out/warp-example"), help="folder for the take and PNGs")
    out = ap.parse_args(argv).out
    take = out / "take"
    take.mkdir(parents=True, exist_ok=True)
    (take / "take.toml").write_text('rig = "arm"\n')  # the take's rig, which `mocap warp` checks bones against
    (take / "edits.toml").unlink(missing_ok=True)

    rig = load_rig("arm")
    times, before = arm_directions()
    # The animator's edits, as they would type them.
    joints = chain_positions(rig, before, rig.root_positions(times))
    k = int(np.argmin(np.abs(times - 4.3)))
    hand_start = bone_starts(rig, joints)[k, 2]
    # Bend the hand forward overhead: its tip 0.09 m from the wrist, 37° above the horizontal, typed to the cm.
    hand_target = np.round(hand_start + rig.bones[2].length_m * np.array([0.8, 0.0, 0.6]), 2)
    for argv in (["--bone", "forearm_r", "--at", "2.4", "--dir", "0.766,0,0.643", "--radius", "1.0"],
                 ["--bone", "hand_r", "--at", "2.4", "--dir", "0.766,0,0.643", "--radius", "1.0"],
                 ["--bone", "hand_r", "--at", "4.3", "--pos", ",".join(f"{x:g}" for x in hand_target),
                  "--mode", "scale", "--radius", "0.6"]):
        if mocap(["warp", str(take), *argv]) != 0:
            return 1
    mocap(["warp", str(take), "--list"])

    constraints = load_edits(take / "edits.toml").warp_constraints()
    after, warnings = apply_warp(times, before, rig.names, constraints, rig)
    curves = warp_curves(times, before, rig.names, constraints, rig)
    for w in warnings:
        print("warning:", w)
    joints_after = chain_positions(rig, after, rig.root_positions(times))
    for i, c in enumerate(constraints, 1):
        f = int(np.argmin(np.abs(times - c.at_s)))
        b = rig.names.index(c.bone)
        want = (np.asarray(c.direction) if c.direction is not None
                else np.asarray(c.position) - bone_starts(rig, joints_after)[f, b])
        err = np.arctan2(np.linalg.norm(np.cross(after[f, b], want)), after[f, b] @ want)
        extra = (f", end joint {1000 * np.linalg.norm(joints_after[f, 1 + b] - c.position):.2e} mm from the target"
                 if c.position is not None else "")
        print(f"constraint {i}: direction error {err:.1e} rad{extra}")
    moved = np.degrees(np.arctan2(np.linalg.norm(np.cross(before, after), axis=2),
                                  np.einsum("nbk,nbk->nb", before, after)))
    for b, name in enumerate(rig.names):
        changed = times[np.any(after[:, b] != before[:, b], axis=1)]
        span = f", changed {changed[0]:.2f}–{changed[-1]:.2f} s" if len(changed) else " (unchanged, bit for bit)"
        print(f"{name}: largest change {moved[:, b].max():.1f}°" + span)

    _plot_elevation(out / "warp_elevation.png", times, before, after, constraints, curves, rig)
    _plot_strip(out / "warp_strip.png", times, joints, joints_after, constraints)
    print(f"wrote {out / 'warp_elevation.png'} and {out / 'warp_strip.png'}")
    return 0


def _plot_elevation(path, times, before, after, constraints, curves, rig):
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(8, 5.6), sharex=True, height_ratios=[3, 2])
    for b, (name, colour, lw) in enumerate(zip(rig.names[1:], ("tab:blue", "tab:orange"), (3.5, 1.5)), 1):
        ax.plot(times, elevation_deg(before[:, b]), color=colour, ls="--", lw=1, alpha=0.8, label=f"{name} captured")
        ax.plot(times, elevation_deg(after[:, b]), color=colour, lw=lw, alpha=0.8, label=f"{name} warped")
    for c in constraints:
        colour = "tab:blue" if c.bone == "forearm_r" else "tab:orange"
        if c.bone == "forearm_r" or c.position is not None:
            ax.axvspan(c.at_s - c.radius_s, c.at_s + c.radius_s, color=colour, alpha=0.08)
        f = int(np.argmin(np.abs(times - c.at_s)))
        ax.plot(times[f], elevation_deg(after[f, rig.names.index(c.bone)]), "o", color=colour, ms=7, mfc="none")
    ax.set_ylabel("elevation (°)")
    ax.set_title("Elevation above the horizontal, before and after warping (circles: constraints)")
    ax.legend(fontsize=8, loc="lower center", ncol=2)
    ax.grid(alpha=0.3)
    for (bone, mode, k), style in {("forearm_r", "offset", 0): "tab:blue", ("forearm_r", "offset", 2): "navy",
                                   ("hand_r", "scale", 0): "tab:orange", ("hand_r", "scale", 2): "saddlebrown"}.items():
        c = curves[bone][mode, k]
        ax2.plot(times, c(times) - c.identity, color=style, label=f"{bone} {mode} {'xyz'[k]} (− identity)")
    ax2.set_ylabel("displacement")
    ax2.set_xlabel("time (s)")
    ax2.legend(fontsize=8, ncol=2)
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _plot_strip(path, times, joints, joints_after, constraints):
    fig, ax = plt.subplots(figsize=(11, 3.3))
    for i, t in enumerate(STRIP_TIMES_S):
        f = int(np.argmin(np.abs(times - t)))
        dx = i * STRIP_SPACING_M - joints[f, 0, 0]
        for j, style in ((joints, dict(color="0.6", ls="--", lw=1.5)), (joints_after, dict(color="tab:blue", lw=2.2))):
            ax.plot(j[f, :, 0] + dx, j[f, :, 2], marker="o", ms=3, **style)
        ax.text(i * STRIP_SPACING_M, 2.2, f"{times[f]:.1f} s", ha="center", fontsize=8)
        for c in constraints:
            if c.position is not None and abs(c.at_s - t) < 1e-6:
                ax.plot(c.position[0] + dx, c.position[2], "x", color="red", ms=8)
    ax.plot([], [], color="0.6", ls="--", label="captured")
    ax.plot([], [], color="tab:blue", label="warped")
    ax.plot([], [], "x", color="red", label="position target")
    ax.set_aspect("equal")
    ax.set_ylim(0.75, 2.35)
    ax.set_xlabel("forward (m; poses spaced for display)")
    ax.set_ylabel("up (m)")
    ax.set_title("Right arm seen from its side: shoulder, elbow, wrist, hand tip")
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
