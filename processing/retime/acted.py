"""A take's acted part, and the idle time in it.

The acted part is everything after pose B (the move out of the pose is acted in both
takes). Idle time is a still stretch longer than an acted pause could be: the actor
standing before or after the motion, in the natural take especially. Idle carries no
timing, and a slope-limited alignment cannot skip it, so it is cut out before
aligning (a short piece is kept, so a still pose still matches a still pose) and the
time map holds the slow take's time across it.

Where a motion starts and stops, to the sample's fraction: its onset after an idle and its
arrival into it (the readings leaving or reaching SETTLE_G of the rest), where the readings
settle for good, and, for a stop from speed, the jolt that timed it.
"""
from __future__ import annotations

import numpy as np
from scipy.ndimage import maximum_filter1d, minimum_filter1d, uniform_filter1d
from scipy.signal import savgol_filter

from ..core.runs import true_runs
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
    half = int(round(IDLE_KEEP_S * rate_hz / 2))
    for a, b in zip(*true_runs(still)):  # runs of stillness [a, b)
        if b - a > min_s * rate_hz:
            keep[a + half:b - half] = False
    return keep


SETTLE_G = 0.03  # readings within this of their final rest (3-axis distance, every sensor) have settled
SETTLE_SMOOTH = 3  # samples of moving mean before judging (sensor noise)
FINAL_REST_S = 0.25  # the final rest's value: the median over this much of the take's end


def _down_through(d: np.ndarray, j: int, level: float) -> float:
    """Fractional index where d falls through `level` between samples j and j + 1."""
    return j + (d[j] - level) / max(d[j] - d[j + 1], 1e-12)


def settle_time(f_g: np.ndarray, t0: float, rate_hz: float, level: float = SETTLE_G) -> float | None:
    """Sub-sample time (from t0 at the first sample) where readings (n, k, 3) last leave
    `level` of their final rest, linear between the two samples either side (None if they
    never settle, or only in the last FINAL_REST_S)."""
    k = max(1, int(round(FINAL_REST_S * rate_hz)))
    if len(f_g) <= 2 * k:
        return None
    rest = np.median(f_g[-k:], axis=0)
    d = uniform_filter1d(np.linalg.norm(f_g - rest, axis=2).max(axis=1), SETTLE_SMOOTH, mode="nearest")
    above = np.flatnonzero(d > level)
    if not len(above) or above[-1] >= len(d) - k:
        return None
    return t0 + _down_through(d, int(above[-1]), level) / rate_hz


STOP_WINDOW_S = 0.1  # a stop's jolt: the readings' farthest from the rest within this before they settle
JOLT_G = 0.1  # ... at least this farther than at the window's start (readings only nearing their rest: no jolt)
JOLT_SHARE = 0.5  # ... and the jolt has passed once they are below this share of it


def stop_time(f_g: np.ndarray, t0: float, rate_hz: float, settle_s: float) -> float | None:
    """Sub-sample time where a motion that stopped from speed stopped: its deceleration is a
    jolt in the readings (n, k, 3), which then ring down to the rest (settled at `settle_s`, a
    few samples later: 2.5-5 frames on the simulator's stops, the jolt's end within 1.4).
    None without a jolt (readings that only near their rest: a gentle settle, whose end the
    readings do not time)."""
    k = max(1, int(round(FINAL_REST_S * rate_hz)))
    d = np.linalg.norm(f_g - np.median(f_g[-k:], axis=0), axis=2).max(axis=1)
    js = min(int(np.floor((settle_s - t0) * rate_hz)), len(d) - 2)
    j0 = max(0, js - int(round(STOP_WINDOW_S * rate_hz)))
    w = d[j0:js + 1]
    if len(w) < 3 or w.max() < w[0] + JOLT_G:
        return None
    level = JOLT_SHARE * w.max()
    return t0 + _down_through(d, j0 + int(np.flatnonzero(w >= level)[-1]), level) / rate_hz


SPAN_REACH_S = 2.0  # an idle's arrival and onset are looked for this far either side of its still mask


def idle_spans(f_g: np.ndarray, t0: float, rate_hz: float,
               min_s: float = IDLE_MIN_S) -> list[tuple[float, float, float]]:
    """(arrival, onset, entry) of each still stretch longer than `min_s` of readings (n, k, 3)
    but one the take ends on: the sub-sample times (from t0 at the first sample) where they
    come within SETTLE_G of its rest and leave it again (the motion's onset after it), and
    how long they took to come from 2 SETTLE_G to SETTLE_G (a stop from speed: a fraction of
    a sample). The still mask itself is half a still window inside the arrival and onset."""
    still = still_mask(f_g, rate_hz)
    out = []
    reach = int(round(SPAN_REACH_S * rate_hz))
    for a, b in zip(*true_runs(still)):
        if b - a <= min_s * rate_hz or b >= len(f_g):
            continue
        lo, hi = max(0, a - reach), min(len(f_g), b + reach)
        m = (a + b) // 2 - lo
        d = uniform_filter1d(np.linalg.norm(f_g[lo:hi] - np.median(f_g[a:b], axis=0), axis=2).max(axis=1),
                             SETTLE_SMOOTH, mode="nearest")
        level = SETTLE_G + d[a - lo:b - lo].min()
        after = np.flatnonzero(d[m:] > level)
        if not len(after):
            continue
        j = m + int(after[0])
        onset = j - 1 + (level - d[j - 1]) / max(d[j] - d[j - 1], 1e-12)

        def last_above(lev):  # where d last came down through lev before the middle (0: not in reach)
            i = np.flatnonzero(d[:m] > lev)
            return 0.0 if not len(i) else _down_through(d, int(i[-1]), lev)

        arrival = last_above(level)
        out.append((t0 + (lo + arrival) / rate_hz, t0 + (lo + onset) / rate_hz,
                    (arrival - last_above(level + SETTLE_G)) / rate_hz))
    return out


FROZEN_WINDOW_S = 0.1  # a frozen limb: its readings' range over this short a window ...
FROZEN_FACTOR = 3.0  # ... within this many times the take's own range while it held pose B,
FROZEN_GROW = 6.0  # ... and around such a stretch, as far as it stays within this many times


def window_range(f_g: np.ndarray, rate_hz: float, window_s: float = FROZEN_WINDOW_S) -> np.ndarray:
    """(n,) the largest range of any channel of readings (n, ...) over window_s around each sample."""
    x = f_g.reshape(len(f_g), -1)
    k = max(2, int(round(window_s * rate_hz)))
    return (maximum_filter1d(x, k, axis=0) - minimum_filter1d(x, k, axis=0)).max(axis=1)


def frozen_spans(f_g: np.ndarray, t0: float, rate_hz: float, hold_range_g: float,
                 min_s: float) -> list[tuple[float, float]]:
    """(start, end) of each stretch where readings (n, k, 3) from time t0 hold as still as the
    take's own pose hold (`hold_range_g`: FROZEN_FACTOR times its range for at least `min_s`,
    grown while within FROZEN_GROW times): the actor holding still mid-motion, not a limb
    moving slowly (a slowed raise's top, a wave's turn: 3-25 times the hold's range)."""
    if hold_range_g <= 0:
        return []
    r = window_range(f_g, rate_hz)
    seeds = [(a, b) for a, b in zip(*true_runs(r <= FROZEN_FACTOR * hold_range_g)) if b - a >= min_s * rate_hz]
    grown = [(a, b) for a, b in zip(*true_runs(r <= FROZEN_GROW * hold_range_g))
             if any(a <= sa and sb <= b for sa, sb in seeds)]
    return [(t0 + a / rate_hz, t0 + b / rate_hz) for a, b in grown]
