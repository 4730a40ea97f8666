"""The sync channel: which channel it is, and where its edges are.

The counter's MSB is a square wave at the cycle rate: low in slots 0-7, high
in slots 8-15 (SIGNAL.md). AC coupling makes it droop towards zero between
edges but never across the midpoint, so edges are threshold crossings whose
step is about twice the wave's amplitude. The ADC's band-limiting and the
board's output settling smear each edge into a step with an exponential tail;
`measure_edges` times the start of the step from the area it encloses, with
the tail's time constant measured from the recording (`settle_tau`).
"""
from __future__ import annotations

import numpy as np

from .layout import CYCLE_HZ_RANGE
from .stretches import stretches

# Where the levels on either side of an edge are measured, in seconds from
# the crossing: the pre window ends before a band-limited step's pre-ringing,
# the post window starts after the settling tail (tens of microseconds) has
# died out; both are short against a half cycle (>= 7 ms).
PRE_S = (-250e-6, -80e-6)
POST_S = (350e-6, 700e-6)
# A crossing whose step is smaller than this fraction of the typical sync step
# is noise, hum or a missing sync channel, not an edge.
MIN_STEP_FRACTION = 0.5
TAIL_RANGE = (0.02, 0.5)  # normalised tail residuals used to measure tau


class EdgeWindows:
    """Sample offsets and line-fit weights for one sample rate."""

    def __init__(self, fs: float):
        self.pre = np.arange(int(round(PRE_S[0] * fs)), int(round(PRE_S[1] * fs)) + 1)
        self.post = np.arange(int(round(POST_S[0] * fs)), int(round(POST_S[1] * fs)) + 1)
        self.margin = int(self.post[-1]) + 2  # room a crossing needs on each side
        self.area = np.arange(self.pre[-1] + 1, self.post[0])
        self.span = int(self.post[-1] - self.pre[0]) + 1  # pre, area and post follow each other
        self.pre_w = _line_weights(self.pre)
        self.post_w = _line_weights(self.post)


def _line_weights(k: np.ndarray) -> np.ndarray:
    """Weights giving (intercept at offset 0, slope) of a least-squares line through y[k]."""
    a = np.column_stack([np.ones(len(k)), k])
    return np.linalg.pinv(a)  # (2, len(k))


def crossings(y: np.ndarray, threshold: float) -> np.ndarray:
    """Indices n where y crosses threshold between sample n and n+1."""
    above = y > threshold
    return np.flatnonzero(above[1:] != above[:-1])


def _around(y, idx, w: EdgeWindows) -> np.ndarray:
    """(n, w.span): the samples from offset w.pre[0] to w.post[-1] around each crossing."""
    return stretches(y, idx + w.pre[0], w.span)


def _part(rows: np.ndarray, w: EdgeWindows, k: np.ndarray) -> np.ndarray:
    """The columns of `rows` at the consecutive offsets k, as float64."""
    return rows[:, k[0] - w.pre[0]: k[-1] - w.pre[0] + 1].astype(np.float64)


def _levels(rows, w: EdgeWindows):
    pre = _part(rows, w, w.pre) @ w.pre_w.T  # (n, 2): level, slope
    post = _part(rows, w, w.post) @ w.post_w.T
    return pre, post


def measure_edges(y: np.ndarray, idx: np.ndarray, w: EdgeWindows, tau: float = 0.0,
                  offset: int = 0):
    """Time the edges at crossings `idx` (each with w.margin samples of room).

    An edge from level `pre` to `post` at time t0 that settles as
    exp(-(t - t0)/tau) encloses, against the post level, an area
    (t0 - k0 + 1/2 + tau) * (pre - post) over samples k0..k1; band-limiting
    only rings around the step and leaves that area alone. So
    t0 = k0 - 1/2 + area/(pre - post) - tau, with the levels taken from line
    fits on either side (the sync droops under AC coupling).
    Returns (t0 in samples of y plus `offset`, step = post - pre); the
    offset is added as an integer first, so the same samples give the same
    t0 wherever the stream was cut.
    """
    if len(idx) == 0:
        return np.zeros(0), np.zeros(0)
    rows = _around(y, idx, w)
    pre, post = _levels(rows, w)
    d = pre[:, 0] - post[:, 0]
    post_line = post[:, [0]] + post[:, [1]] * w.area[None, :]
    area = (_part(rows, w, w.area) - post_line).sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = (w.area[0] - 0.5 - tau) + area / d
    return idx + offset + frac, -d


def settle_tau(y: np.ndarray, idx: np.ndarray, w: EdgeWindows) -> float:
    """The edges' settling time constant in samples (0 if they have no tail).

    Along an exponential tail, log residual falls by 1/tau per sample, so
    the mean step of log residual between neighbouring tail samples of many
    edges gives tau without knowing where each edge starts.
    """
    if len(idx) < 4:
        return 0.0
    rows = _around(y, idx, w)
    pre, post = _levels(rows, w)
    k = np.arange(0, w.post[0])
    d = (_part(rows, w, k) - (post[:, [0]] + post[:, [1]] * k)) / (pre[:, [0]] - post[:, [0]])
    with np.errstate(divide="ignore", invalid="ignore"):
        ld = np.log(np.where(d > 0, d, np.nan))
    use = (d[:, 1:] > TAIL_RANGE[0]) & (d[:, 1:] < TAIL_RANGE[1]) & \
          (d[:, :-1] > TAIL_RANGE[0]) & (d[:, :-1] < 2 * TAIL_RANGE[1])
    steps = (ld[:, 1:] - ld[:, :-1])[use]
    if len(steps) < 8 or not np.median(steps) < 0:
        return 0.0
    return float(np.clip(-1.0 / np.median(steps), 0.0, w.post[0] / 6))


def find_edges(y: np.ndarray, threshold: float, min_step: float, w: EdgeWindows,
               tau: float, first: int = 0, offset: int = 0):
    """Edges of y (1-D) whose crossing lies at index >= first and has w.margin
    samples of room on both sides. Returns (t0, rising), t0 in samples of y
    plus `offset`."""
    idx = crossings(y, threshold)
    idx = idx[(idx >= max(w.margin, first)) & (idx < len(y) - w.margin)]
    pos, step = measure_edges(y, idx, w, tau, offset)
    keep = np.abs(step) >= min_step
    pos, step = pos[keep], step[keep]
    # A noisy crossing can be counted twice for one edge: keep the first.
    if len(pos) > 1:
        dup = np.concatenate([[False], pos[1:] - pos[:-1] < w.margin])
        pos, step = pos[~dup], step[~dup]
    return pos, step > 0


def sync_score(y: np.ndarray, fs: float) -> float:
    """How much y looks like the MSB square wave (lower is better, inf: not at all).

    Crossings of the median come in a regular train at twice the cycle rate;
    the score is the spread of their spacing relative to its median.
    """
    if len(y) < 4 or not np.ptp(y) > 0:
        return np.inf
    idx = crossings(y, float(np.median(y)))
    if len(idx) < 8:
        return np.inf
    gaps = np.diff(idx)
    gaps = gaps[gaps > fs * 0.001]  # a noisy crossing splits into close pairs
    if len(gaps) < 6:
        return np.inf
    half = np.median(gaps)
    lo, hi = fs / (2 * CYCLE_HZ_RANGE[1]) * 0.9, fs / (2 * CYCLE_HZ_RANGE[0]) * 1.1
    if not lo <= half <= hi:
        return np.inf
    return float(np.median(np.abs(gaps - half)) / half + abs(len(gaps) * half / len(y) - 1))
