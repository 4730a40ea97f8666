"""The RC (555) timer: when each multiplexer slot starts (SIGNAL.md, "The board").

The slot clock runs at 16 x the cycle rate. The rate drifts linearly
(temperature, battery), wobbles slowly, and every slot's length jitters a
little; slot boundaries are the running sum of slot lengths, so jitter
accumulates as phase noise, as it does in a free-running oscillator.
"""
from __future__ import annotations

import numpy as np

from ..core.layout import N_SLOTS

JITTER_CLIP_STD = 3.0  # a 555's period noise is bounded in practice: no outliers beyond 3 std


def cycle_rate_hz(t: np.ndarray, cycle_hz: float, drift_per_s: float, wobble: float,
                  wobble_period_s: float, wobble_phase: float) -> np.ndarray:
    """Instantaneous cycle rate at times t (seconds from the first recorded sample)."""
    t = np.asarray(t, float)
    return cycle_hz * (1 + drift_per_s * t) * (1 + wobble * np.sin(2 * np.pi * t / wobble_period_s + wobble_phase))


def slot_boundaries(t_start: float, t_end: float, s, rng: np.random.Generator) -> tuple[np.ndarray, int]:
    """Slot start times covering [t_start, t_end], and the index of the first slot of cycle 0.

    Returns (bounds, k0): bounds[k] is the start of slot k (k = 0 .. n, the last one
    closing slot n-1); slot k carries input k % 16. Slot k0 is slot 0 of the first
    cycle that starts at or after t = 0 (`seq` 0). `s` is a LineInSettings.
    """
    wobble_phase = rng.uniform(0, 2 * np.pi)
    rate = lambda t: cycle_rate_hz(t, s.cycle_hz, s.drift_per_s, s.wobble, s.wobble_period_s, wobble_phase)  # noqa: E731
    first = -s.start_phase / s.cycle_hz  # the cycle in progress at t = 0 started here
    # Cycles before it, back to t_start, and after it, to t_end; rate bounded so this over-covers.
    slowest = 1 / (s.cycle_hz * (1 - s.wobble) * max(0.2, 1 - abs(s.drift_per_s) * max(abs(t_start), abs(t_end))))
    n_before = int(np.ceil((first - t_start) / slowest * 1.1)) + 2 if t_start < first else 0
    n_after = int(np.ceil((t_end - first) * s.cycle_hz * (1 + s.wobble) * (1 + abs(s.drift_per_s) * abs(t_end)) * 1.1)) + 2
    k = np.arange(-n_before * N_SLOTS, n_after * N_SLOTS + 1)
    eps = np.clip(rng.standard_normal(len(k) - 1), -JITTER_CLIP_STD, JITTER_CLIP_STD) * s.jitter
    zero = n_before * N_SLOTS  # slot 0 of the cycle in progress at t = 0
    t = first + (k - k[zero]) / (N_SLOTS * s.cycle_hz)
    for _ in range(4):  # fixed point: slot lengths follow the rate at their own time
        d = (1 + eps) / (N_SLOTS * rate(0.5 * (t[1:] + t[:-1])))
        t = np.concatenate(([0.0], np.cumsum(d)))
        t += first - t[zero]
    keep_lo = max(0, np.searchsorted(t, t_start, "right") - 1 - N_SLOTS)
    keep_lo -= keep_lo % N_SLOTS  # whole cycles only, so slot index mod 16 stays the input
    keep_hi = np.searchsorted(t, t_end, "left") + 1
    bounds = t[keep_lo:keep_hi + 1]
    k0 = zero - keep_lo
    if first < -1e-12:  # start_phase > 0: cycle 0 is the next one
        k0 += N_SLOTS
    return bounds, k0
