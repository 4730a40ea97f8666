"""Applying a time map: move keys, or resample a BVH.

Keys: every key of every channel moves to map(old time); values and
interpolation modes stay, so the curve between keys is re-drawn by the same
rule at the new spacing (what the thesis's redistribution does in Maya).

BVH: the output keeps the input's frame rate. Frame k of the output lies at
performance time t0 + k / fps, where t0 = map(time of the first input frame);
its pose is the input's at original time map^-1(t0 + k / fps): rotations by
spherical linear interpolation between the neighbouring frames (one batched
call for every joint), re-expressed in each joint's own Euler order and unwrapped so no
channel jumps by 360 degrees; position channels linearly.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ..bvh import ROTATION_CHANNELS, Motion
from ..core.resample import lerp_many, slerp_many
from ..core.rotations import euler_quat
from ..errors import MocapError
from ..export import continuous_euler
from .keys import KeyedAnimation
from .timemap import TimeMap


def check_inside(tm: TimeMap, times: np.ndarray, perf_span: tuple[float, float], tol_s: float) -> np.ndarray:
    new = tm(times)
    bad = (new < perf_span[0] - tol_s) | (new > perf_span[1] + tol_s)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise MocapError(f"keys outside the performance: {int(bad.sum())} key(s), the first at {times[k]:.3f} s, "
                         f"would move to {new[k]:.3f} s; the performance spans "
                         f"{perf_span[0]:.3f}-{perf_span[1]:.3f} s")
    return new


def retime_keys(anim: KeyedAnimation, tm: TimeMap, perf_span: tuple[float, float],
                tol_s: float = 0.01) -> KeyedAnimation:
    check_inside(tm, anim.key_times(), perf_span, tol_s)
    return anim.retimed(tm)


def resample_motion(motion: Motion, u: np.ndarray, frame_time: float | None = None) -> Motion:
    """A motion whose frame k shows `motion`'s pose at its time u[k] (clipped into its span),
    at `frame_time` (default the input's). Rotations: one batched slerp over every joint
    (processing.core.resample), back to each joint's own Euler order, continuous (no channel
    jumps by a turn or a half turn, processing.export.continuous_euler), on the branch of the
    input's first frame; positions linearly."""
    t_in = motion.times
    cols = motion_columns(motion)
    frames = np.empty((len(u), motion.frames.shape[1]))
    position = [c for jc in cols for name, c in jc.items() if name not in ROTATION_CHANNELS]
    frames[:, position] = lerp_many(t_in, motion.frames[:, position], u)  # rotation channels below
    for order, group in rotation_groups(motion).items():
        idx = np.array([[cols[i][f"{a}rotation"] for a in order] for i in group])  # (g, 3) columns
        quats = slerp_many(t_in, euler_quat(order, np.radians(motion.frames[:, idx])), u)
        # per joint, continuous through the middle angle's +-90 deg and gimbal lock, as the export's
        new = np.stack([continuous_euler(Rotation.from_quat(quats[:, g]), order, motion.frames[0][idx[g]])
                        for g in range(len(group))], axis=1)  # each from the input's own first solution
        new += 360.0 * np.round((motion.frames[0][idx] - new[0]) / 360.0)  # keep the input's branch
        frames[:, idx] = new
    return Motion(motion.joints, motion.frame_time if frame_time is None else frame_time, frames,
                  motion.root_position)


def rotation_groups(motion: Motion) -> dict[str, list[int]]:
    """The joints with rotation channels, grouped by Euler order (a file may mix orders)."""
    out: dict[str, list[int]] = {}
    for i, j in enumerate(motion.joints):
        if j.rotation_order:
            out.setdefault(j.rotation_order, []).append(i)
    return out


def motion_columns(motion: Motion) -> list[dict[str, int]]:
    """Per joint, its channels' column numbers in `motion.frames`."""
    out, k = [], 0
    for j in motion.joints:
        out.append({name: k + c for c, name in enumerate(j.channels)})
        k += len(j.channels)
    return out


def retime_bvh(motion: Motion, tm: TimeMap, perf_span: tuple[float, float],
               tol_s: float = 0.01, crop: bool = False) -> tuple[Motion, float]:
    """Returns (resampled motion, performance time of its first frame). With `crop`, frames the
    map puts outside the performance are left out instead of refused (a whole take's animation
    whose map runs past the recording's ends)."""
    if crop:
        ends = np.clip(tm(motion.times[[0, -1]]), *perf_span)
        if not ends[1] > ends[0]:
            check_inside(tm, motion.times[[0, -1]], perf_span, tol_s)  # says where they went
    else:
        ends = check_inside(tm, motion.times[[0, -1]], perf_span, tol_s)
    n_out = int(np.floor((ends[1] - ends[0]) * motion.fps + 1e-6)) + 1
    t_out = ends[0] + np.arange(n_out) / motion.fps
    return resample_motion(motion, tm.inverse(t_out)), float(ends[0])
