"""Heading: the rotation about the vertical that gravity cannot show (thesis §5.2, eq. 17).

Per bone a curve θ(t) from user keys (time, degrees), linear or cubic
between keys and held constant outside them; with no keys θ = 0. The bone's
captured direction (and its whole rotation) is turned by θ about world z.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from .errors import InputError

INTERPOLATIONS = ("linear", "cubic")


@dataclass(frozen=True)
class HeadingCurve:
    bone: str
    keys: np.ndarray  # (k, 2): time_s, degrees; strictly increasing times
    interp: str = "cubic"

    def __post_init__(self):
        k = np.asarray(self.keys, float)
        if k.ndim != 2 or k.shape[1] != 2 or len(k) == 0 or not np.all(np.isfinite(k)):
            raise InputError(f"heading for bone {self.bone!r}: keys must be a list of [time_s, degrees]")
        if np.any(np.diff(k[:, 0]) <= 0):
            raise InputError(f"heading for bone {self.bone!r}: key times must be strictly increasing")
        if self.interp not in INTERPOLATIONS:
            raise InputError(f"heading for bone {self.bone!r}: interp must be one of "
                             f"{', '.join(INTERPOLATIONS)}, got {self.interp!r}")
        object.__setattr__(self, "keys", k)

    def degrees(self, times_s: np.ndarray) -> np.ndarray:
        """θ(t) in degrees; constant before the first and after the last key."""
        t = np.asarray(times_s, float)
        k = self.keys
        if len(k) == 1:
            return np.full(t.shape, k[0, 1])
        if self.interp == "linear" or len(k) == 2:
            return np.interp(t, k[:, 0], k[:, 1])
        # Natural end conditions: no invented curvature at the first and last key.
        from scipy.interpolate import CubicSpline  # here: importing scipy.interpolate costs ~0.5 s

        spline = CubicSpline(k[:, 0], k[:, 1], bc_type="natural")
        return spline(np.clip(t, k[0, 0], k[-1, 0]))


def heading_rotations(times_s: np.ndarray, curve: HeadingCurve | None) -> Rotation:
    """(n,) rotations about world z by θ(t) (eq. 17); identity without a curve."""
    t = np.asarray(times_s, float)
    deg = np.zeros(len(t)) if curve is None else curve.degrees(t)
    return Rotation.from_euler("z", deg[:, None], degrees=True)


def rotate_directions(directions: np.ndarray, degrees: np.ndarray) -> np.ndarray:
    """Eq. 17: each (n, 3) direction turned about world z by its angle."""
    return Rotation.from_euler("z", np.asarray(degrees, float).reshape(-1, 1), degrees=True).apply(directions)
