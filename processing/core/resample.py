"""Resampling many rotations and values at once, at new times (shared math, no I/O).

`slerp_many` is spherical linear interpolation for every joint of a skeleton in one
vectorised pass over (frames x joints): the same result as scipy's Slerp per joint
(tests check it), without a Python round trip per joint. It is written on quaternion
arrays because scipy's Rotation products cost about 20x more per element here.
`euler_to_quat` builds intrinsic Euler rotations the same way (scipy's from_euler
is likewise slow on millions of angles).
"""
from __future__ import annotations

import numpy as np

SMALL_ANGLE = 1e-6  # rad: below this, sin(s theta) / sin(theta) = s to double precision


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
    q0, q1 = quats[i], quats[i + 1]
    dot = np.einsum("ijk,ijk->ij", q0, q1)
    q1 = np.where(dot[..., None] < 0, -q1, q1)  # q and -q are one rotation: take the short way
    theta = np.arccos(np.clip(np.abs(dot), -1.0, 1.0))
    s = np.broadcast_to(s[:, None], theta.shape)
    small = theta < SMALL_ANGLE
    sin_t = np.where(small, 1.0, np.sin(theta))
    w0 = np.where(small, 1.0 - s, np.sin((1.0 - s) * theta) / sin_t)
    w1 = np.where(small, s, np.sin(s * theta) / sin_t)
    out = w0[..., None] * q0 + w1[..., None] * q1
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of scalar-last quaternions (..., 4): the rotation a then b applied
    in a's frame (a * b, as scipy's Rotation)."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz], axis=-1)


def euler_to_quat(order: str, angles_deg: np.ndarray) -> np.ndarray:
    """Intrinsic Euler angles (..., 3) in degrees about the axes of `order` (upper case,
    e.g. 'ZXY': R = R_Z R_X R_Y) as scalar-last quaternions (..., 4)."""
    half = np.radians(np.asarray(angles_deg, float)) / 2
    out = None
    for k, axis in enumerate(order.upper()):
        q = np.zeros(half.shape[:-1] + (4,))
        q[..., "XYZ".index(axis)] = np.sin(half[..., k])
        q[..., 3] = np.cos(half[..., k])
        out = q if out is None else quat_multiply(out, q)
    return out
