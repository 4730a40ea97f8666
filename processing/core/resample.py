"""Resampling many rotations and values at once, at new times (shared math, no I/O).

`slerp_many` is scipy's Slerp for every joint of a skeleton in one batched call: between
the samples before and after each new time, r0 * exp(s * log(r0^-1 r1)). Per-joint Slerp
objects cost a Python round trip per joint; one call over (frames x joints) does not.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def brackets(t: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For new times u (clipped into [t[0], t[-1]]): the index i of the sample at or before
    each, and the fraction of the way to sample i + 1. t strictly increasing, >= 2 samples."""
    t = np.asarray(t, float)
    u = np.clip(np.asarray(u, float), t[0], t[-1])
    i = np.clip(np.searchsorted(t, u, "right") - 1, 0, len(t) - 2)
    return i, (u - t[i]) / (t[i + 1] - t[i])


def lerp_many(t: np.ndarray, values: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Linear interpolation of every column of values (n, ...) at times u (clipped)."""
    i, s = brackets(t, u)
    s = s.reshape((-1,) + (1,) * (values.ndim - 1))
    return values[i] * (1.0 - s) + values[i + 1] * s


def slerp_many(t: np.ndarray, quats: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Scalar-last quaternions quats (n, J, 4) at times t, spherically interpolated at times
    u (clipped into t's span): (len(u), J, 4)."""
    i, s = brackets(t, u)
    J = quats.shape[1]
    r0 = Rotation.from_quat(quats[i].reshape(-1, 4))
    step = (r0.inv() * Rotation.from_quat(quats[i + 1].reshape(-1, 4))).as_rotvec()
    out = r0 * Rotation.from_rotvec(step * np.repeat(s, J)[:, None])
    return out.as_quat().reshape(len(i), J, 4)
