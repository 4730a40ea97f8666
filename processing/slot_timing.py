"""When within its cycle a board samples each input, measured from a range recording.

A plain multiplexer reads input i during slot i (SIGNAL.md), so sensor k's three axes are
about 3k slots (up to 14 ms at 60 Hz) later than the cycle's start that stamps the frame; a
board that samples all inputs together at the cycle's start (sample-and-hold, and the
renderer behind ../shared/data) has them all at the stamp. Which one a board is matters
wherever one sensor's timing is set against another's or against keyed animation (two-pass
retiming), and it can be measured: in a range recording the sensors turn together (one
block, or held together), and the rate at which the gravity direction turns,
|d(f/|f|)/dt| = |omega x g|, is the same for every sensor on a rigid block whatever its
mounting. Sensor k's curve therefore lags sensor 1's by its slot offset times the fraction
measured here: 1 each input in its own slot, 0 all at the cycle's start.
"""
from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from .core.layout import N_SENSORS, N_SLOTS

MIN_CORRELATION = 0.5  # sensors whose turn rates agree less than this did not turn together
SEARCH_CYCLES = 1.0  # lags searched over +- this many cycles
STEP_CYCLES = 0.01
SNAP = 0.2  # a measured fraction this close to 0 or 1 is that kind of board (scatter ~0.1)
MAX_MISFIT = 0.5  # rms of the lags about the fitted line, in units of one sensor's 3 slots (the two timings differ by 1 per sensor)


def turn_rate(time_s: np.ndarray, f: np.ndarray) -> np.ndarray:
    """(n, k) |d(f/|f|)/dt| per sensor from readings f (n, k, 3), rad/s."""
    u = f / np.linalg.norm(f, axis=-1, keepdims=True)
    return np.linalg.norm(np.gradient(u, time_s, axis=0), axis=-1)


def _lag(time_s, a, b, period) -> float:
    """The shift l (s) that best puts b(t + l) on a(t), sub-frame (cubic interpolation)."""
    spline = CubicSpline(time_s, b)
    inner = slice(3, len(time_s) - 3)
    shifts = np.arange(-SEARCH_CYCLES, SEARCH_CYCLES + STEP_CYCLES / 2, STEP_CYCLES) * period
    cost = np.array([np.mean((spline(time_s[inner] + s) - a[inner]) ** 2) for s in shifts])
    i = int(np.clip(np.argmin(cost), 1, len(cost) - 2))
    c0, c1, c2 = cost[i - 1:i + 2]
    curv = c0 - 2 * c1 + c2
    return float(shifts[i] + (0.5 * (c0 - c2) / curv if curv > 0 else 0.0) * (shifts[1] - shifts[0]))


def measure(time_s: np.ndarray, f: np.ndarray) -> float | None:
    """The board's slot timing (0: every input at the cycle's start .. 1: each in its own
    slot) from range-recording readings f (n, 5, 3) at their frames' times, or None when the
    sensors did not turn together or the lags do not line up."""
    time_s = np.asarray(time_s, float)
    if len(time_s) < 20 or np.any(np.diff(time_s) <= 0):
        return None
    period = float(np.median(np.diff(time_s)))
    rate = turn_rate(time_s, np.asarray(f, float))
    offsets, lags = [], []
    for k in range(1, N_SENSORS):
        if np.corrcoef(rate[:, 0], rate[:, k])[0, 1] < MIN_CORRELATION:
            continue
        offsets.append(3 * k * period / N_SLOTS)  # sensor k's slots after sensor 1's
        lags.append(_lag(time_s, rate[:, 0], rate[:, k], period))
    if len(offsets) < 2:
        return None
    d, lag = np.array(offsets), np.array(lags)
    # a sensor sampled later reads the turn sooner on the frame's clock: lag = -fraction * offset
    fraction = float(-np.sum(lag * d) / np.sum(d * d))
    misfit = np.sqrt(np.mean((lag + fraction * d) ** 2)) / (3 * period / N_SLOTS)
    if misfit > MAX_MISFIT or not -0.25 <= fraction <= 1.25:
        return None
    fraction = float(np.clip(fraction, 0.0, 1.0))
    for kind in (0.0, 1.0):  # the two kinds of board there are, where the scatter allows
        if abs(fraction - kind) <= SNAP:
            return kind
    return round(fraction, 2)
