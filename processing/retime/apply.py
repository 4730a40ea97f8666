"""Applying a time map: move keys, or resample a BVH.

Keys: every key of every channel moves to map(old time); values and
interpolation modes stay, so the curve between keys is re-drawn by the same
rule at the new spacing (what the thesis's redistribution does in Maya).

BVH: the output keeps the input's frame rate. Frame k of the output lies at
performance time t0 + k / fps, where t0 = map(time of the first input frame);
its pose is the input's at original time map^-1(t0 + k / fps): rotations by
spherical linear interpolation between the neighbouring frames (scipy Slerp,
per joint), re-expressed in each joint's own Euler order and unwrapped so no
channel jumps by 360 degrees; position channels linearly.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from ..bvh import POSITION_CHANNELS, Motion
from ..errors import MocapError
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


def retime_bvh(motion: Motion, tm: TimeMap, perf_span: tuple[float, float],
               tol_s: float = 0.01) -> tuple[Motion, float]:
    """Returns (resampled motion, performance time of its first frame)."""
    t_in = motion.times
    ends = check_inside(tm, t_in[[0, -1]], perf_span, tol_s)
    fps = motion.fps
    n_out = int(np.floor((ends[1] - ends[0]) * fps + 1e-6)) + 1
    t_out = ends[0] + np.arange(n_out) / fps
    u = np.clip(tm.inverse(t_out), t_in[0], t_in[-1])
    frames = np.empty((n_out, motion.frames.shape[1]))
    col = 0
    for i, j in enumerate(motion.joints):
        order = j.rotation_order
        if order:
            angles = np.stack([motion.channel(i, f"{a}rotation") for a in order], axis=1)
            rots = Slerp(t_in, Rotation.from_euler(order, angles, degrees=True))(u)
            new = np.unwrap(rots.as_euler(order, degrees=True), period=360.0, axis=0)
            # keep the input's branch: shift by whole turns towards its first frame
            new += 360.0 * np.round((angles[0] - new[0]) / 360.0)
        for name in j.channels:
            if name in POSITION_CHANNELS:
                frames[:, col] = np.interp(u, t_in, motion.channel(i, name))
            else:
                frames[:, col] = new[:, order.index(name[0])]
            col += 1
    return Motion(motion.joints, motion.frame_time, frames, motion.root_position), float(ends[0])
