"""Acceleration-magnitude curves, the signals retiming matches (thesis §5.3).

Two curves of one motion, in g, sampled uniformly:
- the keyed object's, from its world position by the central second
  difference (eq. 18) and the vector norm (eq. 19);
- the sensor's, | |a| - 1 g | from CALIBRATED accelerations (eq. 21). The
  thesis fed uncalibrated readings into eq. 21, which mixes each axis's gain
  error into the curve; we take the calibrated ones (processing.core.calibration).

The sensor does not measure the object's acceleration a but the specific force
f = R^T (a - g_vec) (SIGNAL.md: +1 g up at rest), and |f| = |a - g_vec| does not
depend on the unknown rotation R. `predicted_sensor_magnitude` therefore computes
from the animation the very quantity eq. 21 gives for the sensor,
| |a - g_vec| - g |, which the DTW method matches; `object_magnitude` is eq. 19 as
printed, used by the thesis's peak method.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError

G_MPS2 = 9.80665  # standard gravity, m/s^2


def second_difference(pos: np.ndarray, dt: float) -> np.ndarray:
    """Eq. 18 on each column of `pos` (n, d) sampled every `dt` s; the two end
    samples repeat their neighbour's value (the central difference needs both sides)."""
    pos = np.asarray(pos, float)
    if pos.shape[0] < 3:
        raise InputError(f"acceleration needs at least 3 samples, got {pos.shape[0]}")
    acc = np.empty_like(pos)
    acc[1:-1] = (pos[:-2] - 2.0 * pos[1:-1] + pos[2:]) / dt**2
    acc[0], acc[-1] = acc[1], acc[-2]
    return acc


def object_magnitude(pos: np.ndarray, dt: float, unit_m: float) -> np.ndarray:
    """Eq. 19: |f''(t)| of the object's world position, in g. `unit_m`: metres per file unit."""
    return np.linalg.norm(second_difference(pos, dt), axis=1) * unit_m / G_MPS2


def predicted_sensor_excess(pos: np.ndarray, dt: float, unit_m: float, up: np.ndarray) -> np.ndarray:
    """|a - g_vec| - 1 in g, signed, for a sensor riding the object, with g_vec = -1 g along
    `up` (the animation's up axis, a unit vector). Positive when the object is pushed up
    harder than gravity, negative when it falls faster than it."""
    a_g = second_difference(pos, dt) * unit_m / G_MPS2
    return np.linalg.norm(a_g + np.asarray(up, float), axis=1) - 1.0


def predicted_sensor_magnitude(pos: np.ndarray, dt: float, unit_m: float, up: np.ndarray) -> np.ndarray:
    """What eq. 21 would give for a sensor riding the object: | |a - g_vec| - 1 | in g."""
    return np.abs(predicted_sensor_excess(pos, dt, unit_m, up))


def sensor_excess(acc_g: np.ndarray) -> np.ndarray:
    """|a| - 1 in g, signed, from calibrated accelerations (n, 3) in g."""
    acc_g = np.asarray(acc_g, float)
    if acc_g.ndim != 2 or acc_g.shape[1] != 3:
        raise InputError(f"sensor accelerations must be (n, 3) in g, got shape {acc_g.shape}")
    return np.linalg.norm(acc_g, axis=1) - 1.0


def sensor_magnitude(acc_g: np.ndarray) -> np.ndarray:
    """Eq. 21 on calibrated accelerations (n, 3) in g: | |a| - 1 |."""
    return np.abs(sensor_excess(acc_g))


def resample_uniform(t: np.ndarray, x: np.ndarray, rate_hz: float,
                     t0: float | None = None, t1: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Linear resampling of x(t) (uneven, increasing t) onto a grid every 1/rate_hz s
    from t0 to t1 (default the data's span). Returns (grid, values)."""
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    if t.size < 2 or np.any(np.diff(t) <= 0):
        raise InputError("sensor times must be at least two strictly increasing values")
    t0 = t[0] if t0 is None else t0
    t1 = t[-1] if t1 is None else t1
    grid = t0 + np.arange(int(np.floor((t1 - t0) * rate_hz + 1e-9)) + 1) / rate_hz
    if x.ndim == 1:
        return grid, np.interp(grid, t, x)
    return grid, np.stack([np.interp(grid, t, c) for c in x.T], axis=1)
