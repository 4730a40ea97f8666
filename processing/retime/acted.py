"""A take's acted part, and the idle time in it.

The acted part is everything after pose B (the move out of the pose is acted in both
takes). Idle time is a still stretch longer than an acted pause could be: the actor
standing before or after the motion, in the natural take especially. Idle carries no
timing, and a slope-limited alignment cannot skip it, so it is cut out before
aligning (a short piece is kept, so a still pose still matches a still pose) and the
time map holds the slow take's time across it.
"""
from __future__ import annotations

import numpy as np
from scipy.ndimage import maximum_filter1d, minimum_filter1d
from scipy.signal import savgol_filter

from ..errors import MocapError

SMOOTH_S = 0.2  # readings smoothed over this before judging stillness (sensor noise ~5 mg)
STILL_WINDOW_S = 0.5  # still: every channel within STILL_RANGE_G over this long
STILL_RANGE_G = 0.03  # ~1.7 deg of tilt
IDLE_MIN_S = 1.0  # a still stretch longer than this is idle (cut before aligning)
IDLE_KEEP_S = 0.25  # ... keeping this much of it
AFTER_POSE_B_S = 0.3  # the acted part starts this long after pose B's interval (its end is inside the hold)
MIN_ACTED_S = 0.5


def acted_start(time_s: np.ndarray, pose_b_end_s: float, rate_hz: float) -> float:
    t0 = pose_b_end_s + AFTER_POSE_B_S
    if time_s[-1] - t0 < MIN_ACTED_S:
        raise MocapError(f"the take holds {max(time_s[-1] - t0, 0):.1f} s after pose B; nothing acted to retime")
    return float(t0)


def still_mask(f_g: np.ndarray, rate_hz: float) -> np.ndarray:
    """(n,) True where every channel of readings (n, ...) stays within STILL_RANGE_G over
    STILL_WINDOW_S around the sample."""
    x = f_g.reshape(len(f_g), -1)
    w = int(round(SMOOTH_S * rate_hz)) | 1
    if w >= 5 and len(x) > w:
        x = savgol_filter(x, w, 2, axis=0, mode="interp")
    k = max(3, int(round(STILL_WINDOW_S * rate_hz)))
    rng = maximum_filter1d(x, k, axis=0) - minimum_filter1d(x, k, axis=0)
    return (rng < STILL_RANGE_G).all(axis=1)


def idle_cut(f_g: np.ndarray, rate_hz: float, min_s: float = IDLE_MIN_S) -> np.ndarray:
    """(n,) True for the samples kept for aligning: idle stretches longer than `min_s`
    shortened to IDLE_KEEP_S (their middle part dropped)."""
    still = still_mask(f_g, rate_hz)
    keep = np.ones(len(f_g), bool)
    edges = np.flatnonzero(np.diff(np.r_[0, still.astype(np.int8), 0]))
    half = int(round(IDLE_KEEP_S * rate_hz / 2))
    for a, b in zip(edges[::2], edges[1::2]):  # runs of stillness [a, b)
        if b - a > min_s * rate_hz:
            keep[a + half:b - half] = False
    return keep
