"""Resampling many rotations and values at once, at new times (shared math, no I/O).

`slerp_many` is spherical linear interpolation for every joint of a skeleton in one
vectorised pass over (frames x joints): the same result as scipy's Slerp per joint
(tests check it), without a Python round trip per joint; the quaternion arithmetic is
`rotations.py`'s (why it is not scipy's `Rotation` is said there).
"""
from __future__ import annotations

import numpy as np

from .rotations import slerp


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
    """Unit scalar-last quaternions quats (n, J, 4) at times t, spherically interpolated at
    times u (clipped into t's span): (len(u), J, 4), each on the short arc."""
    i, s = brackets(t, u)
    return slerp(quats[i], quats[i + 1], np.broadcast_to(s[:, None], (len(s), quats.shape[1])))
