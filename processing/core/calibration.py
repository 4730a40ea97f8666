"""Range calibration (once per board) and pose calibration (once per session).

Conventions (SIGNAL.md; derivations in docs/CALIBRATION.md):
- decoded value v_i = offset_i + gain_i * f_i, f the specific force in g along the
  sensor's axis (+1 g up at rest); `RangeCalibration.apply` inverts it per axis.
- the mounting rotation M of a sensor maps limb-frame vectors to sensor-frame vectors:
  f_sensor = M f_limb. At rest in pose A (limb x horizontal, z up) f_limb = +e_z; in
  pose B (x pointing down) f_limb = -e_x.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .layout import N_SENSORS, AXES

POSE_A_LIMB = np.array([0.0, 0.0, 1.0])  # rest reading in pose A, limb frame
POSE_B_LIMB = np.array([-1.0, 0.0, 0.0])  # rest reading in pose B: x points down
MIN_POSE_ANGLE_DEG = 45.0  # two poses closer than this (or 180 minus this) pin no rotation
COVERAGE_G = 0.7  # each axis must have pointed up and down: still readings beyond +-this
RANGE_WINDOW_S = 0.5  # thesis 4.1's t_max: an extreme must hold this long


class CalibrationError(ValueError):
    """Input that cannot be calibrated; the message is one line for the user."""


@dataclass(frozen=True)
class RangeCalibration:
    offset: np.ndarray  # (15,) decoded units at 0 g
    gain: np.ndarray  # (15,) decoded units per g
    method: str  # "minmax" (thesis eq. 4) or "ellipsoid"
    residual_g: float = float("nan")  # rms of |f| - 1 over the still frames it was fit to
    cross: np.ndarray = field(default_factory=lambda: np.tile(np.eye(3), (N_SENSORS, 1, 1)))
    # When in its cycle the board samples each input (processing/slot_timing.py): 1 each in its
    # own slot (a plain multiplexer), 0 all at the cycle's start; None: not measured.
    slot_timing: float | None = None

    def apply(self, values: np.ndarray) -> np.ndarray:
        """(n, 15) decoded values -> (n, 5, 3) specific force in g, sensor frame."""
        u = ((np.asarray(values, float) - self.offset) / self.gain).reshape(-1, N_SENSORS, 3)
        return np.einsum("sij,nsj->nsi", self.cross, u)

    def to_values(self, f: np.ndarray) -> np.ndarray:
        """Inverse of apply: (n, 5, 3) g -> (n, 15) decoded values."""
        u = np.einsum("sij,nsj->nsi", np.linalg.inv(self.cross), np.asarray(f, float))
        return u.reshape(len(u), -1) * self.gain + self.offset


def range_minmax(time_s: np.ndarray, values: np.ndarray, window_s: float = RANGE_WINDOW_S):
    """Thesis 4.1 with a sliding window: per axis, the extremes held for window_s.

    Returns (vmin, vmax), each (15,); offset and gain of eq. 4 follow as their mean
    and half difference.
    """
    from scipy.ndimage import maximum_filter1d, minimum_filter1d

    n = max(int(round(window_s / np.median(np.diff(time_s)))), 1)
    cut = slice(n // 2, len(values) - n // 2)
    lo = minimum_filter1d(values, n, axis=0, mode="nearest")[cut]
    hi = maximum_filter1d(values, n, axis=0, mode="nearest")[cut]
    if not len(lo):
        raise CalibrationError(f"range recording shorter than the {window_s} s window")
    return hi.min(0), lo.max(0)


def fit_minmax(time_s, values, still: np.ndarray) -> RangeCalibration:
    """Thesis eq. 4: offset and gain from the held extremes; residual over `still` (n, 5)."""
    vmin, vmax = range_minmax(time_s, values)
    cal = RangeCalibration((vmax + vmin) / 2, (vmax - vmin) / 2, "minmax")
    return _with_residual(cal, values, still)


def _with_residual(cal: RangeCalibration, values, still) -> RangeCalibration:
    r = (np.linalg.norm(cal.apply(values), axis=2) - 1)[still]
    return RangeCalibration(cal.offset, cal.gain, cal.method, float(np.sqrt(np.mean(r ** 2))), cal.cross)


def _fit_sensor(v: np.ndarray, cross: bool):
    """One sensor's still samples (m, 3) -> offset (3,), gain (3,), T (3,3), rms |f|-1.

    Minimises sum (|T (v - o) / g| - 1)^2; T upper triangular with unit diagonal models
    axes that are not quite perpendicular. Start: the axis-aligned algebraic fit
    a x^2 + b y^2 + c z^2 + d x + e y + f z = 1.
    """
    A = np.column_stack([v ** 2, v])
    p, *_ = np.linalg.lstsq(A, np.ones(len(v)), rcond=None)
    quad, lin = p[:3], p[3:]
    if np.any(quad <= 0):
        o0, g0 = v.mean(0), np.full(3, np.std(v) * np.sqrt(3) + 1e-9)
    else:
        o0 = -lin / (2 * quad)
        g0 = np.sqrt((1 + np.sum(lin ** 2 / (4 * quad))) / quad)

    def unpack(q):
        T = np.eye(3)
        if cross:
            T[0, 1], T[0, 2], T[1, 2] = q[6:9]
        return q[:3], q[3:6], T

    def resid(q):
        o, g, T = unpack(q)
        return np.linalg.norm(((v - o) / g) @ T.T, axis=1) - 1

    q0 = np.concatenate([o0, g0, np.zeros(3 if cross else 0)])
    from scipy.optimize import least_squares  # only for a fit: keeps the device's import light

    sol = least_squares(resid, q0, x_scale=np.concatenate([np.abs(g0), np.abs(g0), np.ones(3 if cross else 0)]))
    o, g, T = unpack(sol.x)
    sv = np.linalg.svd(sol.jac, compute_uv=False)
    if sv[-1] < 1e-6 * sv[0]:
        raise CalibrationError("the range recording's still orientations do not pin this model's "
                               + ("cross-axis terms; use the axis-aligned ellipsoid" if cross
                                  else "offsets and gains; hold each sensor in all six orientations"))
    return o, g, T, float(np.sqrt(np.mean(sol.fun ** 2)))


def distinct_orientations(v: np.ndarray, apart_deg: float = 20.0) -> int:
    """How many still readings (m, 3) point at least apart_deg away from all earlier ones."""
    u = v - np.median(v, axis=0)
    u = u / np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-12)
    seen: list[np.ndarray] = []
    for x in u:
        if all(x @ y < np.cos(np.radians(apart_deg)) for y in seen):
            seen.append(x)
    return len(seen)


def fit_ellipsoid(values: np.ndarray, still: np.ndarray, cross: bool = False) -> RangeCalibration:
    """Per sensor, the ellipsoid through still readings: |f| = 1 g in every orientation.

    values: (n, 15) decoded values; still: (n, 5) bool, the frames where each sensor
    was at rest (in several orientations).
    """
    need = 9 if cross else 6
    off, gain, Ts, res = np.zeros(15), np.zeros(15), [], []
    for s in range(N_SENSORS):
        if still[:, s].sum() < need:
            raise CalibrationError(f"sensor {s + 1}: {still[:, s].sum()} still frames in the range "
                                   f"recording, need at least {need}")
        if cross and (k := distinct_orientations(values[still[:, s], 3 * s:3 * s + 3])) < need:
            raise CalibrationError(f"sensor {s + 1}: the cross-axis fit needs {need} distinct still "
                                   f"orientations, the range recording has {k}; use the axis-aligned ellipsoid")
        o, g, T, r = _fit_sensor(values[still[:, s], 3 * s:3 * s + 3], cross)
        off[3 * s:3 * s + 3], gain[3 * s:3 * s + 3] = o, g
        Ts.append(T)
        res.append(r)
    cal = RangeCalibration(off, gain, "ellipsoid-cross" if cross else "ellipsoid", cross=np.array(Ts))
    return _with_residual(cal, values, still)


def check_coverage(values: np.ndarray, still: np.ndarray) -> None:
    """Every axis of every sensor must have been held still pointing up and down."""
    miss = uncovered(values, still)
    if miss is not None:
        s, a, side = miss
        raise CalibrationError(f"sensor {s + 1} axis {AXES[a]} was never held still pointing {side} in the "
                               "range recording; hold each sensor still in all six orientations")


def uncovered(values: np.ndarray, still: np.ndarray, sensors=range(N_SENSORS), in_g: bool = False):
    """The first (sensor, axis, "up" | "down") of `sensors` never held still pointing that way, or
    None when each axis of each was: what a range recording holds (and a take does not).

    values: (n, 15), decoded (in_g False: each axis's zero level is taken as the median of its
    still values, an axis being horizontal in most orientations, the scale as the typical still
    magnitude about it, ~ the gain) or range-calibrated g (in_g True: zero 0, scale 1). An axis
    points up or down when it carries most of the reading and reaches beyond COVERAGE_G.
    """
    for s in sensors:
        v = values[still[:, s], 3 * s:3 * s + 3]
        if len(v) and not in_g:
            v = v - np.median(v, axis=0)
        scale = np.median(np.linalg.norm(v, axis=1)) if len(v) and not in_g else 1.0
        c = v / (scale if scale > 0 else 1.0)
        dominant = c ** 2 > 0.5 * np.sum(c ** 2, axis=1, keepdims=True)
        for a in range(3):
            for side, sign in (("up", 1), ("down", -1)):
                if not np.any(dominant[:, a] & (sign * c[:, a] > COVERAGE_G)):
                    return s, a, side
    return None


# ---- pose calibration -------------------------------------------------------------


@dataclass(frozen=True)
class PoseReport:
    angle_deg: float  # angle between the measured pose vectors (ideal: 90)
    residual_deg: float  # rms angle between M r_i and the measured s_i


def angle_deg(a, b) -> np.ndarray:
    a, b = np.asarray(a, float), np.asarray(b, float)
    c = np.sum(a * b, -1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.degrees(np.arccos(np.clip(c, -1, 1)))


def _check_separation(measured: np.ndarray, sensor: int | None = None) -> float:
    ang = float(angle_deg(measured[0], measured[1]))
    if not MIN_POSE_ANGLE_DEG <= ang <= 180 - MIN_POSE_ANGLE_DEG:
        who = f"sensor {sensor + 1}: " if sensor is not None else ""
        raise CalibrationError(
            f"{who}poses A and B read {ang:.0f} deg apart (expected about 90); "
            f"the sensor did not turn between them")
    return ang


def pose_two(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Thesis eq. 5-9: M from the readings in pose A and B, rotated apart to 90 degrees.

    The two unit readings are turned about a x b by equal and opposite angles
    (symmetric orthogonalisation, thesis fig. 6); then M e_z = a', M (-e_x) = b'.
    """
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    m, d = a + b, a - b
    m, d = m / np.linalg.norm(m), d / np.linalg.norm(d)
    an, bn = (m + d) / np.sqrt(2), (m - d) / np.sqrt(2)
    ex, ez = -bn, an
    return np.column_stack([ex, np.cross(ez, ex), ez])


def pose_wahba(measured: np.ndarray, reference: np.ndarray, weights=None) -> np.ndarray:
    """Least-squares M with measured_i ~ M reference_i (Wahba's problem, SVD solution).

    measured, reference: (k, 3), k >= 2 non-parallel directions (normalised here).
    """
    s = measured / np.linalg.norm(measured, axis=1, keepdims=True)
    r = reference / np.linalg.norm(reference, axis=1, keepdims=True)
    w = np.ones(len(s)) if weights is None else np.asarray(weights, float)
    B = (w[:, None, None] * s[:, :, None] * r[:, None, :]).sum(0)
    U, _, Vt = np.linalg.svd(B)
    D = np.diag([1.0, 1.0, np.linalg.det(U) * np.linalg.det(Vt)])
    return U @ D @ Vt


def pose_calibrate(measured: np.ndarray, reference: np.ndarray | None = None,
                   method: str = "wahba", sensor: int | None = None) -> tuple[np.ndarray, PoseReport]:
    """One sensor's mounting rotation from its mean still readings in k poses.

    measured: (k, 3) sensor-frame readings; reference: (k, 3) limb-frame rest readings
    (default: poses A and B). method "two" is the thesis's (k == 2 only).
    """
    measured = np.asarray(measured, float)
    reference = np.array([POSE_A_LIMB, POSE_B_LIMB]) if reference is None else np.asarray(reference, float)
    if measured.shape != reference.shape or measured.ndim != 2 or len(measured) < 2:
        raise CalibrationError(f"need at least two pose readings, got {len(measured)}")
    ang = _check_separation(measured, sensor)
    if method == "two":
        if len(measured) != 2:
            raise CalibrationError("method 'two' takes exactly poses A and B; use 'wahba' for more")
        M = pose_two(measured[0], measured[1])
    elif method == "wahba":
        M = pose_wahba(measured, reference)
    else:
        raise CalibrationError(f"unknown pose method {method!r}; expected 'two' or 'wahba'")
    res = angle_deg(measured, reference @ M.T)
    return M, PoseReport(ang, float(np.sqrt(np.mean(res ** 2))))
