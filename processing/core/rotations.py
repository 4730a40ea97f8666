"""Batched rotation products and slerp on scalar-last quaternions (scipy's order).

scipy's `Rotation` stays the type everywhere; these are the two operations its current releases
make slow on long arrays: `Rotation.__mul__` costs ~40 ms per 36,000 pairs in scipy 1.17 (25x a
numpy Hamilton product), and `Slerp` takes one bone at a time through it and `as_rotvec`. A
10-minute take composes a few hundred such arrays, so the export's hot paths call these instead.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

# Below this angle between the two quaternions slerp's sin(θ) ratio loses digits; the normalised
# linear blend is exact to rounding there (its error is O(θ³)).
SLERP_LINEAR_RAD = 1e-6


def quat_multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton products p·q of scalar-last quaternions (..., 4), broadcast; not renormalised."""
    p, q = np.asarray(p, float), np.asarray(q, float)
    px, py, pz, pw = (p[..., i] for i in range(4))
    qx, qy, qz, qw = (q[..., i] for i in range(4))
    return np.stack([pw * qx + px * qw + py * qz - pz * qy,
                     pw * qy - px * qz + py * qw + pz * qx,
                     pw * qz + px * qy - py * qx + pz * qw,
                     pw * qw - px * qx - py * qy - pz * qz], axis=-1)


def compose(a: Rotation, b: Rotation) -> Rotation:
    """a * b (b first, then a), as scipy's `a * b`, broadcasting a single rotation."""
    return Rotation.from_quat(quat_multiply(a.as_quat(), b.as_quat()))


def slerp(q0: np.ndarray, q1: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Shortest-arc interpolation from q0 to q1 at fractions f ((...,) in [0, 1]) of unit
    scalar-last quaternions (..., 4): the geodesic scipy's Slerp follows. f = 0 gives q0, to rounding."""
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    f = np.asarray(f, float)[..., None]
    q1 = np.where(np.sum(q0 * q1, axis=-1, keepdims=True) < 0, -q1, q1)  # q, -q: one rotation; short way
    # The angle between them as 4-vectors, well conditioned near 0 (arccos of their dot is not).
    theta = 2.0 * np.arctan2(np.linalg.norm(q1 - q0, axis=-1, keepdims=True),
                             np.linalg.norm(q1 + q0, axis=-1, keepdims=True))
    small = theta < SLERP_LINEAR_RAD
    s = np.sin(np.where(small, 1.0, theta))
    w0 = np.where(small, 1.0 - f, np.sin((1.0 - f) * theta) / s)
    w1 = np.where(small, f, np.sin(f * theta) / s)
    out = w0 * q0 + w1 * q1
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


_AXES = {"X": 0, "Y": 1, "Z": 2}


def euler_quat(order: str, angles: np.ndarray) -> np.ndarray:
    """Scalar-last quaternions (..., 4) of intrinsic Euler angles in radians (..., len(order)):
    R = R_first · R_second · R_third, as scipy's `Rotation.from_euler` with upper-case axes (which
    costs ~2 µs a rotation in scipy 1.17: half a second for a long BVH's joints)."""
    angles = np.asarray(angles, float)
    q = None
    for k, axis in enumerate(order.upper()):
        e = np.zeros(angles.shape[:-1] + (4,))
        e[..., _AXES[axis]] = np.sin(0.5 * angles[..., k])
        e[..., 3] = np.cos(0.5 * angles[..., k])
        q = e if q is None else quat_multiply(q, e)
    return q


def rotvec(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3) of scalar-last quaternions, angle in [0, π], as scipy's
    `as_rotvec` (which costs ~2 µs a rotation in scipy 1.17)."""
    q = np.asarray(q, float)
    q = np.where(q[..., 3:] < 0, -q, q)  # the w ≥ 0 half: the angle is at most π
    v, w = q[..., :3], q[..., 3]
    n = np.linalg.norm(v, axis=-1)
    angle = 2.0 * np.arctan2(n, w)
    # angle / sin(angle / 2) → 2 as the angle → 0 (|q| = 1, so n = sin(angle / 2))
    scale = np.where(n > 1e-12, angle / np.where(n > 1e-12, n, 1.0), 2.0 / np.maximum(w, 1e-300))
    return v * scale[..., None]
