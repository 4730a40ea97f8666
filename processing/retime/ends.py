"""The keys' ends: how much held pose to add before the first key and after the last.

Keys hold their end values, so the keyed curve can be extended by its held first and
last pose; the keys' own ends are then matched inside both curves, where the motion's
onset and stop time them, not at the curves' edges (where the features' moving windows
see different context on the two sides and a free end slides inwards). That is right
only where the actor rested there too, and only for as long as the keys do not already
rest: a held pose put where the performance has no matching rest squeezes the last keys
early (docs/RETIMING.md, "Ends"). So each end is held by the rest the performance shows
there beyond the keys' own, read from the two curves |f| - 1 g.
"""
from __future__ import annotations

import numpy as np

from ..core.still import moving_mean
from ..errors import MocapError
from .accel import G_MPS2

HOLDS = ("still", "always", "never")
STILL_G = 0.05  # | |f| - 1 g | below this (5x a sensor's noise) is at rest
STILL_WINDOW_S = 0.1  # ... on average over this window (a single noisy sample does not end a rest)
REST_SPEED_MPS = STILL_G * G_MPS2 * STILL_WINDOW_S  # a stop from this speed within the window is a
# jolt of STILL_G: keys slower than this at an end are at rest there
REST_RATIO = 1.5  # the performance's rest at an end counts as longer than the keys' beyond this ratio
# (local paces differ: in the add-on's known-warp test the same final rest measures 11 % apart)


def rest_s(signed: np.ndarray, rate_hz: float) -> tuple[float, float]:
    """How long a curve |f| - 1 g (signed, in g) stays at rest from its start and up to its
    end: |f| within STILL_G of 1 g, on average over STILL_WINDOW_S."""
    w = max(1, int(round(STILL_WINDOW_S * rate_hz)))
    moving = moving_mean(np.abs(np.asarray(signed, float))[:, None], w)[:, 0] > STILL_G
    if not moving.any():
        return (len(signed) / rate_hz,) * 2
    return float(np.argmax(moving)) / rate_hz, float(np.argmax(moving[::-1])) / rate_hz


def held_ends(position: np.ndarray, unit_m: float, key_signed: np.ndarray, perf_signed: np.ndarray,
              rate_hz: float, hold_s: float, how: str = "still") -> tuple[int, int]:
    """Samples of held pose to put before the first key and after the last (at most hold_s).
    "always": hold_s at both ends. "still": at each end, the rest the performance has there
    beyond the keys' own. Keys still moving at an end (faster than REST_SPEED_MPS) have no
    rest there: held, their stop is a jolt the sensor saw if the actor stopped too, and the
    hold is as long as the performance's rest (none where it ends moving). Keys that end at
    rest already hold the stop; they get the performance's extra rest only where it is
    clearly longer (REST_RATIO), since pace differences make the two rests differ anyway."""
    if how not in HOLDS:
        raise MocapError(f"held ends {how!r}: expected one of {', '.join(HOLDS)}")
    cap = int(round(hold_s * rate_hz))
    if cap <= 0 or how == "never" or len(position) < 2:
        return 0, 0
    if how == "always":
        return cap, cap
    pace = (len(perf_signed) - 1) / max(len(key_signed) - 1, 1)
    speed = np.linalg.norm(position[[1, -1]] - position[[0, -2]], axis=1) * unit_m * rate_hz
    keys = [0.0 if v >= REST_SPEED_MPS else k * pace for v, k in zip(speed, rest_s(key_signed, rate_hz))]
    perf = rest_s(perf_signed, rate_hz)
    return tuple(int(np.clip(round((p - k) * rate_hz), 0, cap)) if p > REST_RATIO * k else 0
                 for k, p in zip(keys, perf))


def matched_span(key_signed: np.ndarray, perf_signed: np.ndarray, rate_hz: float, open_s: float,
                 keep_s: float) -> tuple[int, int]:
    """The performance samples [i0, i1) the keys are matched on: a rest at either end longer
    than the keys' own there (at the acted motion's pace) by more than open_s is cut to keep_s
    beyond it. The keys are matched whole and their ends may float only open_s into the
    performance, so a still tail longer than that (the actor stood on after the motion) drew
    the last keys across it, up to the whole tail late; cut, the keys after the motion's end
    follow the motion's end at their own spacing (docs/RETIMING.md, "Ends")."""
    m = len(perf_signed)
    p0, p1 = rest_s(perf_signed, rate_hz)
    k0, k1 = rest_s(key_signed, rate_hz)
    key_motion = len(key_signed) / rate_hz - k0 - k1
    perf_motion = m / rate_hz - p0 - p1
    if key_motion <= 0 or perf_motion <= 0:  # one side never moves: nothing to time by
        return 0, m
    pace = perf_motion / key_motion
    cut = [int(round((p - k * pace - keep_s) * rate_hz)) if p - k * pace > open_s else 0
           for k, p in ((k0, p0), (k1, p1))]
    return max(cut[0], 0), m - max(cut[1], 0)
