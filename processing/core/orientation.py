"""Limb tilt from the limb-frame specific force (derivation: docs/ORIENTATION.md).

Frames: the limb frame has x along the bone and z up in pose A; the world frame is
z up, x the facing direction during calibration. At rest the limb-frame reading f is
R^T e_z, R the rotation limb -> world. Gravity pins two of R's three angles: the
limb's elevation is asin(f_x / |f|) under any roll; the heading is not observable and
comes from a yaw channel (zero by default).

Quaternions cross this module's boundary scalar-first: (w, x, y, z), rotating
limb-frame vectors into the world frame.

Methods:
- "paper": thesis eq. 11-14: S is the smallest rotation turning the rest reading e_z
  onto f, R = S^-1 (eq. 14 as printed, S e_x, mirrors the elevation).
- "pitch-roll" (default): R = Rz(yaw) Ry(pitch) Rx(roll) with pitch = -elevation and
  roll = atan2(f_y, f_z): the heading is exactly the yaw channel, whatever the roll.

The default method is closed-form numpy, not scipy's Rotation: the device decodes
with this module, and importing scipy.spatial alone takes it over its 60 MB memory
budget (docs/BENCHMARKS.md). A test holds it equal to Rotation.from_euler("ZYX").
"""
from __future__ import annotations

import numpy as np

METHODS = ("pitch-roll", "paper")
EX, EZ = np.array([1.0, 0, 0]), np.array([0, 0, 1.0])


def limb_force(f_sensor: np.ndarray, mounting: np.ndarray) -> np.ndarray:
    """(n, 5, 3) sensor-frame readings -> limb frame, f_limb = M^T f_sensor."""
    return np.einsum("sji,nsj->nsi", mounting, f_sensor)


def elevation_deg(d: np.ndarray) -> np.ndarray:
    """Angle above the horizontal of vectors (..., 3), degrees."""
    n = np.linalg.norm(d, axis=-1)
    return np.degrees(np.arcsin(np.clip(d[..., 2] / n, -1, 1)))


def _paper(f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R = S^-1, S the smallest rotation with S e_z = f/|f| (thesis eq. 12-13)."""
    from scipy.spatial.transform import Rotation  # desktop only: see the module docstring

    u = f / np.linalg.norm(f, axis=1, keepdims=True)
    axis = np.cross(EZ, u)
    s = np.linalg.norm(axis, axis=1)
    alpha = np.arctan2(s, u[:, 2])
    # Upside down (f = -e_z) the axis is undefined: turn about the limb's own x, which
    # keeps the bone horizontal as every rotation of pi about a horizontal axis must.
    k = np.where(s[:, None] > 1e-12, axis / np.maximum(s, 1e-300)[:, None], EX)
    r = Rotation.from_rotvec(-alpha[:, None] * k)
    return r.apply(EX), r.as_quat(scalar_first=True)


def _pitch_roll(f: np.ndarray, yaw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R = Rz(yaw) Ry(pitch) Rx(roll): R e_x, and the quaternion qz * qy * qx."""
    pitch = -np.arctan2(f[:, 0], np.hypot(f[:, 1], f[:, 2]))
    roll = np.arctan2(f[:, 1], f[:, 2])
    # Rx leaves e_x alone, Ry(pitch) takes it to (cos p, 0, -sin p), Rz turns that by yaw.
    cp = np.cos(pitch)
    d = np.column_stack([np.cos(yaw) * cp, np.sin(yaw) * cp, -np.sin(pitch)])
    cz, sz = np.cos(yaw / 2), np.sin(yaw / 2)
    cy, sy = np.cos(pitch / 2), np.sin(pitch / 2)
    cx, sx = np.cos(roll / 2), np.sin(roll / 2)
    q = np.column_stack([cz * cy * cx + sz * sy * sx, cz * cy * sx - sz * sy * cx,
                         cz * sy * cx + sz * cy * sx, sz * cy * cx - cz * sy * sx])
    return d, q


def tilt(f_limb: np.ndarray, method: str = "pitch-roll", yaw_rad=0.0) -> tuple[np.ndarray, np.ndarray]:
    """Directions (n, k, 3) of each limb's x in the world and quaternions (n, k, 4), w first.

    f_limb: (n, k, 3) limb-frame readings; rows with a non-finite or zero reading give NaN.
    yaw_rad: heading about world z, scalar or (n, k) (method "pitch-roll" only).
    """
    if method not in METHODS:
        raise ValueError(f"unknown orientation method {method!r}; expected one of {', '.join(METHODS)}")
    f = np.asarray(f_limb, float)
    shape = f.shape[:-1]
    flat = f.reshape(-1, 3)
    yaw = np.broadcast_to(np.asarray(yaw_rad, float), shape).reshape(-1)
    ok = np.all(np.isfinite(flat), axis=1) & (np.linalg.norm(np.nan_to_num(flat), axis=1) > 1e-9)
    d = np.full(flat.shape, np.nan)
    q = np.full((len(flat), 4), np.nan)
    if ok.any():
        d[ok], q[ok] = _paper(flat[ok]) if method == "paper" else _pitch_roll(flat[ok], yaw[ok])
    return d.reshape(*shape, 3), q.reshape(*shape, 4)
