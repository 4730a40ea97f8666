"""Saturated readings: an axis held at the sensor's rail is not a value (docs/ORIENTATION.md).

The board's accelerometers saturate at +-2 g (SIGNAL.md): past it an axis reads its
rail, whatever the body does, and the tilt from it is wrong. The decoder cannot see
this (the line-in did not clip). After range calibration a rail is the take's extreme
on that axis, reached again and again to within noise; a real extreme is reached once.
`saturated` marks such readings; `bridge` replaces marked readings by interpolation
between their neighbours within a gap-free run, so that filters never take them as
values. `clipped_sensors` says which sensors of a cycle the decoder flagged clipped
(the line-in hit full scale in some slot) are not values. numpy only: the module is
importable on the device.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .runs import runs


# A cycle flagged clipped has one slot at full scale, not fifteen: a sensor reading this much
# on an axis there is taken as the clipped one (its rail; the board's is 2 g, +-10 % gains).
CLIPPED_SENSOR_G = 1.5


@dataclass(frozen=True)
class SaturationSettings:
    min_rail_g: float = 1.5  # a rail lies beyond this (the board's is 2 g, +-10 % calibration spread)
    tol_g: float = 0.02  # readings this close to the extreme sit on it (decoder noise ~ 5 mg)
    min_frames: int = 3  # an extreme reached this often is a rail, not a peak


def saturated(f_sensor: np.ndarray, s: SaturationSettings = SaturationSettings()) -> np.ndarray:
    """(n, k, 3) calibrated sensor-frame readings (g) -> (n, k) bool: some axis at its rail."""
    f = np.asarray(f_sensor, float)
    if len(f) == 0:
        return np.zeros(f.shape[:2], bool)
    out = np.zeros(f.shape, bool)
    for sign in (1.0, -1.0):
        x = sign * np.where(np.isfinite(f), f, -np.inf * sign)
        top = np.max(x, axis=0)
        near = x >= top - s.tol_g
        rail = (top > s.min_rail_g) & (near.sum(axis=0) >= s.min_frames)
        out |= near & rail
    return out.any(axis=-1)


def clipped_sensors(clipped: np.ndarray, f_sensor: np.ndarray) -> np.ndarray:
    """clipped (n,) the decoder's flag per cycle, f_sensor (n, k, 3) calibrated sensor-frame
    readings (g) -> (n, k) bool: the sensors of a clipped cycle that are not values, those
    reading beyond CLIPPED_SENSOR_G on some axis (a clipped axis spoils all three limb-frame
    axes of its sensor). The other sensors of the cycle are values."""
    return np.asarray(clipped, bool)[:, None] & (np.abs(f_sensor).max(axis=2) > CLIPPED_SENSOR_G)


def bridge(seq: np.ndarray, f: np.ndarray, bad: np.ndarray) -> np.ndarray:
    """f (n, k, 3) with each sensor's `bad` (n, k) readings interpolated, on seq, between the
    good ones of the same gap-free run (held at a run's ends); a run with no good reading of
    a sensor keeps NaN there."""
    out = np.array(f, float)
    seq = np.asarray(seq)
    for r in runs(seq):
        for k in range(f.shape[1]):
            b = bad[r, k]
            if not b.any():
                continue
            good = ~b
            if not good.any():
                out[r, k] = np.nan
                continue
            q = seq[r]
            for i in range(3):
                out[r, k, i] = np.where(b, np.interp(q, q[good], f[r, k, i][good]), f[r, k, i])
    return out
