"""The time map: keyed (original) time -> performance time, strictly increasing.

Built from a DTW path or from paired peaks; evaluated piecewise linearly
between its samples (which keeps it monotone) and extrapolated with slope 1
(the keys' own spacing) beyond them. Each sample carries the confidence of its
segment: the correlation, in [0, 1], of the two feature curves over that
segment once the map is applied (1: the curves agree in shape after warping;
0: no agreement, the map there is a guess).
"""
from __future__ import annotations

import csv
import os
from dataclasses import dataclass

import numpy as np
from scipy.signal import savgol_filter

from ..csvformat import fixed_field, table_text
from ..errors import InputError, MocapError

MIN_SLOPE = 1e-3  # a strictly increasing map: never flatter than this (s per s)


@dataclass(frozen=True)
class TimeMap:
    src_s: np.ndarray  # keyed time, strictly increasing
    dst_s: np.ndarray  # performance time, strictly increasing
    confidence: np.ndarray  # per sample, [0, 1]; NaN where unknown

    def __post_init__(self) -> None:
        if self.src_s.size < 2 or np.any(np.diff(self.src_s) <= 0) or np.any(np.diff(self.dst_s) <= 0):
            raise MocapError("a time map needs at least two strictly increasing samples")

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, float)
        out = np.interp(t, self.src_s, self.dst_s)
        out = np.where(t < self.src_s[0], self.dst_s[0] + (t - self.src_s[0]), out)
        return np.where(t > self.src_s[-1], self.dst_s[-1] + (t - self.src_s[-1]), out)

    def inverse(self, t: np.ndarray) -> np.ndarray:
        return TimeMap(self.dst_s, self.src_s, self.confidence)(t)

    def confidence_at(self, t: np.ndarray) -> np.ndarray:
        idx = np.clip(np.searchsorted(self.src_s, t), 0, self.src_s.size - 1)
        return self.confidence[idx]

    def between(self, a: float, b: float) -> TimeMap:
        """The map over keyed times [a, b] only (its ends evaluated there): the matching may
        have run on a longer keyed curve (held end poses) than the keys themselves."""
        gap = 1e-4  # rows closer to an end than this would print as the same time in a CSV
        inside = (self.src_s > a + gap) & (self.src_s < b - gap)
        src = np.concatenate([[a], self.src_s[inside], [b]])
        conf = np.concatenate([self.confidence_at(np.array([a])), self.confidence[inside],
                               self.confidence_at(np.array([b]))])
        return TimeMap(src, self(src), conf)


def strictly_increasing(v: np.ndarray, step: float) -> np.ndarray:
    """The smallest change to v that makes it increase by at least `step` per sample."""
    ramp = np.arange(v.size) * step
    return np.maximum.accumulate(v - ramp) + ramp


def from_path(path: np.ndarray, rate_hz: float, src_t0: float = 0.0, dst_t0: float = 0.0,
              smooth_s: float = 0.25) -> TimeMap:
    """A DTW path's rows averaged to one performance sample per keyed sample, smoothed
    over `smooth_s` (the path is a staircase), and made strictly increasing."""
    i, j = path[:, 0], path[:, 1]
    rows = np.arange(i.min(), i.max() + 1)
    jbar = np.bincount(i - i.min(), weights=j) / np.bincount(i - i.min())
    win = int(round(smooth_s * rate_hz)) | 1
    if win > 3 and rows.size > win:
        jbar = np.clip(savgol_filter(jbar, win, 2, mode="interp"), j.min(), j.max())  # no overshoot at the ends
    jbar = strictly_increasing(jbar, MIN_SLOPE)
    if jbar.size > 1 and jbar[-1] > j.max() > jbar[0]:  # the ramp may push the end past the path's
        jbar = jbar[0] + (jbar - jbar[0]) * (j.max() - jbar[0]) / (jbar[-1] - jbar[0])
    return TimeMap(src_t0 + rows / rate_hz, dst_t0 + jbar / rate_hz, np.full(rows.size, np.nan))


def with_confidence(tm: TimeMap, x: np.ndarray, y: np.ndarray, rate_hz: float,
                    src_t0: float, dst_t0: float, segment_s: float = 1.0) -> TimeMap:
    """Attach per-segment confidence: correlation of feature x (keyed, sampled from
    src_t0) with feature y (performance, from dst_t0) read through the map."""
    x = np.asarray(x, float).reshape(len(x), -1)
    y = np.asarray(y, float).reshape(len(y), -1)
    xi = np.clip(np.round((tm.src_s - src_t0) * rate_hz).astype(int), 0, len(x) - 1)
    yj = (tm.dst_s - dst_t0) * rate_hz
    yv = np.stack([np.interp(yj, np.arange(len(y)), col) for col in y.T], axis=1)
    xv = x[xi]
    seg = np.floor((tm.src_s - tm.src_s[0]) / segment_s).astype(int)
    if seg.max() > 0 and (tm.src_s[-1] - tm.src_s[0]) - seg.max() * segment_s < 0.5 * segment_s:
        seg[seg == seg.max()] -= 1  # a short tail joins the segment before it
    # Pearson r per segment from per-segment sums (all feature columns pooled)
    k = seg.max() + 1
    cnt = np.bincount(seg, minlength=k) * xv.shape[1]

    def total(v):
        return np.bincount(np.repeat(seg, xv.shape[1]), weights=v.ravel(), minlength=k)

    sx, sy = total(xv), total(yv)
    sxx, syy, sxy = total(xv * xv), total(yv * yv), total(xv * yv)
    cov = sxy - sx * sy / cnt
    den = np.sqrt(np.maximum(sxx - sx**2 / cnt, 0) * np.maximum(syy - sy**2 / cnt, 0))
    r = np.where(den > 0, cov / np.where(den > 0, den, 1), 0.0)
    conf = np.clip(r, 0.0, 1.0)[seg]
    return TimeMap(tm.src_s, tm.dst_s, conf)


def piecewise_linear(src: np.ndarray, dst: np.ndarray) -> TimeMap:
    """Through given (src, dst) pairs (peaks); both must increase strictly."""
    src, dst = np.asarray(src, float), np.asarray(dst, float)
    if np.any(np.diff(src) <= 0) or np.any(np.diff(dst) <= 0):
        raise MocapError("paired peaks must be in the same order on both curves (times strictly increasing)")
    return TimeMap(src, dst, np.full(src.size, np.nan))


def write_csv(path: str | os.PathLike, tm: TimeMap) -> None:
    """One row a sample, times to 1 us, confidence to 0.001 (empty where unknown); CRLF lines
    (the csv module's dialect, as before). All rows formatted at once (csvformat.py)."""
    body = table_text([fixed_field(tm.src_s, 6), fixed_field(tm.dst_s, 6),
                       fixed_field(tm.confidence, 3, nan_empty=True)], line_end=b"\r\n")
    with open(path, "wb") as f:
        f.write(b"key_time_s,performance_time_s,confidence\r\n" + body)


def read_csv(path: str | os.PathLike) -> TimeMap:
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        src = np.array([float(r["key_time_s"]) for r in rows])
        dst = np.array([float(r["performance_time_s"]) for r in rows])
        conf = np.array([float(r["confidence"]) if r["confidence"] else np.nan for r in rows])
    except (KeyError, ValueError) as e:
        raise InputError(f"{path}: not a time map CSV (key_time_s,performance_time_s,confidence): {e}")
    return TimeMap(src, dst, conf)
