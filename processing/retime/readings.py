"""A take's calibrated limb-frame readings on a uniform time grid, for two-pass retiming.

A plain multiplexer samples every axis in its own slot of the cycle (SIGNAL.md: input i
in slot i of 16), so each channel is resampled from its own sample times, not the
cycle's start: a slow take's slot offset shrinks by its slowdown on the way to the
natural take, which would otherwise leave a lag of up to ~0.7 frame between the
channels of the predicted and the measured readings. A board that samples all inputs
together at the cycle's start (and the renderer behind ../shared/data) has no such
offsets: `mocap calibrate-range` measures which (the board file's `slot_timing`,
processing/slot_timing.py), and the sample times follow it.

Saturated readings (the sensor's +-2 g range, or a lost/clipped cycle) are marked
invalid per channel; the values there are bridged linearly for the DTW, and the
refinement leaves them out.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.layout import N_SENSORS, N_SLOTS
from ..core.orientation import limb_force
from ..core.saturation import clipped_sensors

SLOT_MIDDLE = 0.625  # a slot's value is its level after the switching transient (first 25 %)
DEFAULT_SLOT_TIMING = 1.0  # a board file that did not measure it: a plain multiplexer, SIGNAL.md
SATURATED_G = 1.8  # predictions are clipped here for the DTW (the sensors' +-2 g range, gains +-10 %)
GAP_CYCLES = 1.6  # a grid point further than this many cycles from a good frame is invalid


@dataclass(frozen=True)
class Readings:
    rate_hz: float
    t0_s: float  # time of the first grid point, seconds in the recording
    f_g: np.ndarray  # (n, 5, 3) calibrated specific force, limb frame, g (bridged where invalid)
    valid: np.ndarray  # (n, 5, 3) bool: a measured, unsaturated reading

    @property
    def time_s(self) -> np.ndarray:
        return self.t0_s + np.arange(len(self.f_g)) / self.rate_hz

    def cut(self, t0: float, t1: float) -> "Readings":
        a = max(0, int(np.ceil((t0 - self.t0_s) * self.rate_hz - 1e-9)))
        b = min(len(self.f_g), int(np.floor((t1 - self.t0_s) * self.rate_hz + 1e-9)) + 1)
        return Readings(self.rate_hz, self.t0_s + a / self.rate_hz, self.f_g[a:b], self.valid[a:b])


def slot_timing(calibration) -> float:
    """The board's measured slot timing, or the plain multiplexer's where it was not measured."""
    return DEFAULT_SLOT_TIMING if calibration.slot_timing is None else float(calibration.slot_timing)


def channel_times(time_s: np.ndarray, slot_timing: float = 1.0) -> np.ndarray:
    """(n, 15) each axis's sample time: its slot's middle within the cycle, times the board's
    slot timing (1: each input read in its own slot; 0: all at the cycle's start)."""
    period = float(np.median(np.diff(time_s))) if len(time_s) > 1 else 1 / 60
    slots = (np.arange(N_SENSORS * 3) + SLOT_MIDDLE) / N_SLOTS
    return time_s[:, None] + slot_timing * period * slots[None, :]


def from_frames(frames, calibration, mountings: np.ndarray, rate_hz: float = 60.0) -> Readings:
    """The locked frames' calibrated readings turned into each limb's frame, on a grid.

    A cycle flagged clipped has one slot at full scale, not fifteen: there only the
    sensors at the rail are left out (core/saturation.clipped_sensors; a clipped axis
    spoils all three limb axes of its sensor), the others are used."""
    fr = frames[frames.locked & ~frames.suspect]
    t = fr.time_s
    keep = np.r_[True, np.diff(t) > 0]
    fr, t = fr[keep], t[keep]
    fs = calibration.apply(fr.values)  # (n, 5, 3) sensor frame
    f = limb_force(fs, mountings)
    sat_sensor = clipped_sensors(fr.clipped, fs)
    grid = np.arange(t[0], t[-1], 1 / rate_hz)
    tc = channel_times(t, slot_timing(calibration)).reshape(len(t), N_SENSORS, 3)
    period = float(np.median(np.diff(t)))
    out = np.empty((len(grid), N_SENSORS, 3))
    valid = np.empty((len(grid), N_SENSORS, 3), bool)
    for s in range(N_SENSORS):
        ok = ~sat_sensor[:, s]
        for a in range(3):
            ts = tc[:, s, a]
            out[:, s, a] = np.interp(grid, ts[ok], f[ok, s, a]) if ok.any() else 0.0
            # valid: both neighbouring good samples close by
            k = np.searchsorted(ts[ok], grid)
            left = ts[ok][np.clip(k - 1, 0, max(ok.sum() - 1, 0))] if ok.any() else grid - 1e9
            right = ts[ok][np.clip(k, 0, max(ok.sum() - 1, 0))] if ok.any() else grid + 1e9
            valid[:, s, a] = (grid - left < GAP_CYCLES * period) & (right - grid < GAP_CYCLES * period) \
                & (right >= grid) & (left <= grid)
    return Readings(rate_hz, float(grid[0]), out, valid)
