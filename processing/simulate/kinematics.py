"""From limb motion to what each accelerometer reads.

A sensor measures specific force, the acceleration of its box minus gravity,
expressed in its own axes:

    f = R_sensorᵀ · (a_world − g_world),   g_world = (0, 0, −1 g)   (world z up)

so a still axis pointing up reads +1 g (SIGNAL.md). R_sensor = R_limb · M, with
M the sensor's mounting rotation in the limb frame (x along the bone, z up in
calibration pose A). a_world is the second derivative of a cubic spline through
the sensor's sampled world positions; limb orientations between samples come
from a rotation spline (scipy.interpolate.CubicSpline, scipy.spatial.transform.RotationSpline).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, RotationSpline

G_M_S2 = 9.80665  # standard gravity
GRAVITY_G = np.array([0.0, 0.0, -1.0])  # world frame, z up, in g


@dataclass(frozen=True)
class Trajectory:
    """Sampled limb motion for the five sensors: knots in time, world frame (z up), metres."""

    t_s: np.ndarray  # (m,) strictly increasing knot times, seconds on the take's timeline
    limb: np.ndarray  # (m, 5, 4) limb frame in the world, scalar-last quaternions
    position_m: np.ndarray  # (m, 5, 3) sensor position in the world, metres

    def __post_init__(self) -> None:
        if not np.all(np.diff(self.t_s) > 0):
            raise ValueError("trajectory knot times must increase strictly")

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    def _limb_at(self, t: np.ndarray) -> list[Rotation]:
        t = np.clip(t, self.t_s[0], self.t_s[-1])
        return [RotationSpline(self.t_s, Rotation.from_quat(self.limb[:, i]))(t) for i in range(self.limb.shape[1])]

    def directions(self, t: np.ndarray) -> np.ndarray:
        """(n, 5, 3) each limb's x axis (unit bone vector) in the world at times t."""
        return np.stack([r.apply([1.0, 0.0, 0.0]) for r in self._limb_at(np.asarray(t, float))], axis=1)

    def acceleration_g(self, t: np.ndarray) -> np.ndarray:
        """(n, 5, 3) world acceleration of each sensor, g (zero outside the knots: held still)."""
        t = np.asarray(t, float)
        a = CubicSpline(self.t_s, self.position_m, axis=0, bc_type="clamped")(t, 2) / G_M_S2
        a[(t < self.t_s[0]) | (t > self.t_s[-1])] = 0.0
        return a

    def specific_force_g(self, t: np.ndarray, mount: Rotation) -> np.ndarray:
        """(n, 5, 3) what each sensor reads, g, in its own axes; mount: 5 rotations (sensor in limb)."""
        t = np.asarray(t, float)
        a = self.acceleration_g(t) - GRAVITY_G
        limbs = self._limb_at(t)
        return np.stack([(limbs[i] * mount[i]).inv().apply(a[:, i]) for i in range(len(limbs))], axis=1)
