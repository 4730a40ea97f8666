"""Pose calibration from a take's frames: find the two standard still poses (A, then B) and
fit each sensor's mounting from them (the math itself: calibration.pose_calibrate).

Shared by the desktop (`mocap orient`, take folders) and the device (a `calibrate` request
to recorderd), so it lives in the core: arrays in, arrays and a report table out, no I/O.
A take that does not hold the poses raises PoseError with a one-line message.
"""
from __future__ import annotations

import numpy as np

from .calibration import CalibrationError, angle_deg, pose_calibrate, uncovered
from .layout import N_SENSORS
from .still import StillSettings, in_intervals, range_still, still_intervals, still_mask


class PoseError(ValueError):
    """The frames do not hold usable poses; the message says what is missing."""


class RangeRecordingError(PoseError):
    """The frames are a range recording, not a take: `reason` completes "REC ..." for the user."""

    def __init__(self, reason: str):
        super().__init__(f"the recording {reason}")
        self.reason = reason


GIVE_POSES = "give --pose-a/--pose-b"  # mocap orient's remedy; a take folder names its own
POSE_STILL = StillSettings(window_s=0.3, max_std=0.01, min_duration_s=0.5, trim_s=0.1)
POSE_MAX_STD_G = 0.03  # a given pose interval whose readings wander more is not still
POSE_MIN_APART_DEG = 45.0  # pose B must differ from pose A by this much on every sensor
# |f| of a sensor held still: 1 g within the range calibration's few %, another board's calibration
# within its +-10 % gains. Outside this the sensor reads no gravity at all (unplugged: about 0 g,
# still and never turning, which the pose search would report as "no pose B"; shorted: a rail).
POSE_GRAVITY_G = (0.5, 1.5)


def find_poses(time_s: np.ndarray, seq: np.ndarray, f: np.ndarray, s: StillSettings = POSE_STILL,
               sensors=range(N_SENSORS)):
    """The first still interval (pose A) and the next one that differs on every sensor (B).
    sensors: the indices worn (a rig's); the others may lie anywhere, unworn."""
    sensors = list(sensors)
    check_not_range(time_s, seq, f, sensors)
    f = f.reshape(len(f), N_SENSORS, 3)[:, sensors]
    mask = np.all([still_mask(time_s, f[:, k], 1.0, s, seq) for k in range(len(sensors))], axis=0)
    found = still_intervals(time_s, mask, s)
    if not found:
        raise PoseError("no still interval in the take: it must start with pose A then pose B, "
                        f"each held for at least {s.min_duration_s} s (or {GIVE_POSES})")
    a = found[0]
    ma = f[in_intervals(time_s, [a])].mean(0)
    _reads_gravity(ma, f"pose A ({a[0]:.1f}-{a[1]:.1f} s)", sensors)
    for b in found[1:]:
        mb = f[in_intervals(time_s, [b])].mean(0)
        if np.all(angle_deg(ma, mb) > POSE_MIN_APART_DEG):
            return a, b
    raise PoseError(f"found pose A at {a[0]:.1f}-{a[1]:.1f} s but no later still pose that differs "
                    "from it on every sensor (pose B: limbs hanging); " + GIVE_POSES)


def check_not_range(time_s: np.ndarray, seq: np.ndarray, f: np.ndarray, sensors=range(N_SENSORS)) -> None:
    """Refuse a range recording (RangeRecordingError): every sensor worn held still with each of
    its axes up and down. A take holds pose A, pose B, then the motion: a limb is not held still
    in all six orientations, each worn sensor in them, and the pose search would take two of a
    range recording's holds for A and B (a "calibration" rotating each sensor by 180 degrees,
    or two holds 180 degrees apart that no pose calibration takes)."""
    sensors = list(sensors)
    f = np.asarray(f, float).reshape(len(f), N_SENSORS * 3)
    if len(f) < 3 or uncovered(f, range_still(time_s, seq, f), sensors, in_g=True) is not None:
        return
    worn = ", ".join(str(k + 1) for k in sensors)
    raise RangeRecordingError(f"looks like a range recording (sensor{'s' * (len(sensors) > 1)} {worn} "
                              "each held still with every axis up and down): use it with "
                              "`mocap calibrate-range`; a take starts with pose A and pose B")


def _reads_gravity(mean_f: np.ndarray, where: str, sensors) -> None:
    """Every sensor held still reads about 1 g; one that does not is named, as the cause.
    mean_f: (len(sensors), 3), the readings of those sensors."""
    g = np.linalg.norm(mean_f, axis=1)
    bad = np.flatnonzero((g < POSE_GRAVITY_G[0]) | (g > POSE_GRAVITY_G[1]))
    if bad.size:
        k = int(bad[0])
        raise PoseError(f"sensor {sensors[k] + 1} reads {g[k]:.2f} g held still in {where}; at rest a sensor reads 1 g: "
                        "is it plugged in and working, and is the range calibration this board's?")


def _pose_mean(time_s, f, interval, name, sensors):
    m = in_intervals(time_s, [interval])
    if m.sum() < 3:
        raise PoseError(f"pose {name} {interval[0]:g}:{interval[1]:g} s holds {m.sum()} good frames; "
                        "expected an interval inside the take")
    sd = f[m].std(0).max(1)
    if np.any(sd > POSE_MAX_STD_G):
        k = int(np.argmax(sd))
        raise PoseError(f"pose {name} {interval[0]:g}:{interval[1]:g} s is not still: sensor {sensors[k] + 1} "
                        f"varies by {sd[k]:.2f} g (at most {POSE_MAX_STD_G} g)")
    mean = f[m].mean(0)
    _reads_gravity(mean, f"pose {name} ({interval[0]:g}-{interval[1]:g} s)", sensors)
    return mean


def calibrate_poses(time_s, f, pose_a, pose_b, method="wahba", sensors=range(N_SENSORS)):
    """Mountings (5, 3, 3) and the per-sensor report table for the session file. A sensor not
    in `sensors` (not worn: the rig does not use it) keeps the identity, its row says so."""
    sensors = list(sensors)
    f = f.reshape(len(f), N_SENSORS, 3)
    ma, mb = (_pose_mean(time_s, f[:, sensors], p, n, sensors) for p, n in ((pose_a, "A"), (pose_b, "B")))
    Ms = [np.eye(3)] * N_SENSORS
    rows = [{"mounting": np.eye(3).tolist(), "unused": True}] * N_SENSORS
    for j, k in enumerate(sensors):
        try:
            M, rep = pose_calibrate(np.array([ma[j], mb[j]]), method=method, sensor=k)
        except CalibrationError as e:
            raise PoseError(str(e)) from None
        Ms[k] = M
        rows[k] = {"mounting": M.tolist(), "angle_deg": round(rep.angle_deg, 3),
                   "residual_deg": round(rep.residual_deg, 4)}
    return np.array(Ms), rows
