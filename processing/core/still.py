"""Still intervals: where every axis of a sensor holds its level (docs/CALIBRATION.md).

A frame is still when, over a window centred on it, each axis's standard deviation
stays below `max_std` (in the same units as the data: g after range calibration,
a fraction of the axis's swing before it). Intervals never span a gap in `seq`.

The moving mean is numpy (a window view), not scipy.ndimage: the device searches for
the calibration poses with this module, and scipy.ndimage alone costs it 25 MB of its
60 MB budget (docs/BENCHMARKS.md, "recorderd").
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .layout import N_SENSORS
from .runs import true_runs


@dataclass(frozen=True)
class StillSettings:
    window_s: float = 0.3  # long enough to average hiss, shorter than a held pose
    max_std: float = 0.01  # per-axis std allowed over the window (g, or fraction of scale)
    min_duration_s: float = 0.4  # a pose must be held at least this long to count
    trim_s: float = 0.1  # dropped at both ends of an interval: settling after a move


def moving_mean(z: np.ndarray, w: int) -> np.ndarray:
    """Mean over a window of w rows centred on each row (for even w, one more row
    before than after), edges extended with the first and last row: what
    scipy.ndimage.uniform_filter1d(z, w, axis=0, mode="nearest") gives."""
    before = w // 2
    zp = np.concatenate([np.repeat(z[:1], before, axis=0), z,
                         np.repeat(z[-1:], w - 1 - before, axis=0)])
    return np.lib.stride_tricks.sliding_window_view(zp, w, axis=0).mean(axis=-1)


def still_mask(time_s: np.ndarray, x: np.ndarray, scale=1.0,
               settings: StillSettings = StillSettings(), seq: np.ndarray | None = None) -> np.ndarray:
    """(n,) bool: frames around which every column of x (n, k) holds still.

    `scale` (scalar or (k,)) divides the data first, so raw decoded values can be judged
    against their own 1 g level. Frames next to a gap in `seq` are never still.
    """
    x = np.asarray(x, float)
    if x.ndim == 1:
        x = x[:, None]
    n = len(x)
    if n < 3:
        return np.zeros(n, bool)
    dt = float(np.median(np.diff(time_s)))
    w = max(int(round(settings.window_s / dt)), 3)
    z = x / np.asarray(scale, float)
    m = moving_mean(z, w)
    v = moving_mean(z * z, w) - m * m
    ok = np.all(np.sqrt(np.maximum(v, 0)) < settings.max_std, axis=1) & np.all(np.isfinite(z), axis=1)
    if seq is not None:
        gap = np.flatnonzero(np.diff(seq) != 1)
        for g in gap:  # a window reaching over the gap mixes two unrelated stretches
            ok[max(g - w // 2, 0): g + w // 2 + 2] = False
    return ok


def still_intervals(time_s: np.ndarray, mask: np.ndarray,
                    settings: StillSettings = StillSettings()) -> list[tuple[float, float]]:
    """The still runs of `mask` as (t0, t1) seconds, trimmed, at least min_duration_s long."""
    out = []
    for a, b in zip(*true_runs(mask)):
        t0, t1 = time_s[a] + settings.trim_s, time_s[b - 1] - settings.trim_s
        if t1 - t0 >= settings.min_duration_s:
            out.append((float(t0), float(t1)))
    return out


def in_intervals(time_s: np.ndarray, intervals) -> np.ndarray:
    """(n,) bool: frames inside any (t0, t1) interval."""
    m = np.zeros(len(time_s), bool)
    for t0, t1 in intervals:
        m |= (time_s >= t0) & (time_s <= t1)
    return m


# Range recordings hold each orientation ~1 s between jerks: short windows find the holds.
RANGE_STILL = StillSettings(window_s=0.1, max_std=0.003, min_duration_s=0.1, trim_s=0.03)


def range_still(time_s: np.ndarray, seq: np.ndarray, values: np.ndarray, s: StillSettings = RANGE_STILL) -> np.ndarray:
    """(n, 5) bool: where each sensor held still, judged against its own swing (~1 g).
    values: (n, 15), decoded or in g."""
    dev = np.abs(values - np.median(values, 0))
    scale = np.percentile(dev, 99.5, axis=0).reshape(N_SENSORS, 3).max(1)
    cols = []
    for k in range(N_SENSORS):
        m = still_mask(time_s, values[:, 3 * k:3 * k + 3], max(scale[k], 1e-9), s, seq)
        cols.append(in_intervals(time_s, still_intervals(time_s, m, s)))
    return np.column_stack(cols)
