"""Synthetic range recordings and takes with known truth, for the calibration tests.

Readings follow SIGNAL.md: f_sensor = M R^T (e_z + a/g), M the mounting (limb -> sensor),
R the limb's orientation (limb -> world); decoded = offset + gain * f_sensor.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from processing.core.frames import Frames

FS = 60.0
EZ = np.array([0.0, 0.0, 1.0])


def board(seed=1):
    rng = np.random.default_rng(seed)
    offset = rng.uniform(-0.05, 0.05, 15)
    gain = 0.35 * rng.uniform(0.9, 1.1, 15)
    return offset, gain


def mountings(seed=2):
    return Rotation.random(5, random_state=seed).as_matrix()


def frames_from(t, f_sensor, offset, gain, noise=0.0, seed=3):
    """(n, 5, 3) readings in g -> Frames of decoded values."""
    rng = np.random.default_rng(seed)
    v = offset + gain * f_sensor.reshape(len(t), -1) + noise * rng.standard_normal((len(t), 15))
    n = len(t)
    return Frames(seq=np.arange(n, dtype=np.int64), time_s=t, values=v, locked=np.ones(n, bool),
                  clipped=np.zeros(n, bool), suspect=np.zeros(n, bool))


def _schedule(keys, hold_s=1.0, move_s=0.6):
    """Rotations held hold_s each, slerped over move_s between: (t, Rotation)."""
    times, rots = [], []
    t = 0.0
    for r in keys:
        times += [t, t + hold_s]
        rots += [r, r]
        t += hold_s + move_s
    sl = Slerp(times, Rotation.concatenate(rots))
    tt = np.arange(0, times[-1], 1 / FS)
    return tt, sl(tt)


def range_recording(offset, gain, skip=None, jerks=True, noise=2e-4):
    """Every sensor held with each of its axes up and down in turn (sensor frame).

    skip: an orientation name ("-x", ...) never visited. Jerks (0.1 s, 1.5 g) are
    added in the middle of each hold when `jerks`.
    """
    ups = {"+z": [0, 0, 0], "+y": [-90, 0, 0], "-z": [180, 0, 0], "-y": [90, 0, 0],
           "-x": [0, 90, 0], "+x": [0, -90, 0]}
    keys = [Rotation.from_euler("XYZ", e, degrees=True) for k, e in ups.items() if k != skip]
    keys.append(keys[0])
    t, r = _schedule(keys)
    f = r.inv().apply(EZ)  # sensor frame reading, the sensor's own orientation is r
    f = np.repeat(f[:, None, :], 5, axis=1)
    if jerks:
        for c in np.arange(0.5, t[-1], 1.6):
            m = np.abs(t - c) < 0.05
            f[m] += np.array([1.5, -1.0, 0.8])
    return frames_from(t, f, offset, gain, noise)


def take(offset, gain, M, motion_s=6.0, speed=1.0, bursts=0.0, seed=4, sensor_m=0.25):
    """Pose A 0.5-1.8 s, pose B 3.2-4.8 s, then motion: (frames, true directions (n,5,3)).

    The limbs swing in elevation with changing roll and heading about fixed joints,
    each sensor sensor_m along its bone (its acceleration is in the reading); `bursts`
    adds short accelerations of that many g, as steps would.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(0, 6.0 + motion_s, 1 / FS)
    el = np.zeros((len(t), 5))
    roll = np.zeros((len(t), 5))
    yaw = np.zeros((len(t), 5))
    b = (t >= 2.0) & (t < 3.0)
    el[b] = np.radians(-90) * (t[b, None] - 2.0)
    el[t >= 3.0] = np.radians(-90)
    mv = t >= 5.0
    ph = rng.uniform(0, 2 * np.pi, 5)
    tm = (t[mv, None] - 5.0) * speed
    el[mv] = np.radians(-90) + np.radians(80) * (1 - np.cos(0.8 * tm + 0 * ph)) / 2 * (1 + 0.2 * np.sin(ph))
    roll[mv] = np.radians(40) * np.sin(0.5 * tm + ph)
    yaw[mv] = np.radians(30) * np.sin(0.3 * tm + ph)
    R = Rotation.from_euler("ZYX", np.stack([yaw, -el, roll], -1).reshape(-1, 3))
    d = R.apply([1.0, 0, 0]).reshape(len(t), 5, 3)
    from scipy.interpolate import CubicSpline
    acc = CubicSpline(t, sensor_m * d, axis=0)(t, 2) / 9.80665  # world, g
    up = R.inv().apply((EZ + acc).reshape(-1, 3)).reshape(len(t), 5, 3)
    if bursts:
        for c in np.arange(6.3, t[-1], 0.5):
            m = np.abs(t - c) < 0.04
            up[m] += bursts * rng.standard_normal(3)
    f = np.einsum("sij,nsj->nsi", M, up)
    return frames_from(t, f, offset, gain, 2e-4, seed), d
