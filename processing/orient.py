"""From decoded frames and a board's range calibration to limb directions (a take).

    d, session = orient_take(frames, cal, OrientSettings(), pose_a=(0.5, 1.8), pose_b=(3.2, 4.8))

Steps: range calibration -> pose intervals (given, or the first two still poses found)
-> mounting rotations -> limb-frame readings -> dynamic-acceleration compensation ->
smoothing (never across a gap) -> tilt (method "pitch-roll" or "paper").
Only good frames (locked, unclipped, not suspect) are used and written; the frames
left out are gaps in `seq`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .core import dynamic, poses
from .core.dynamic import CompensationSettings
from .core.calibration import RangeCalibration
from .core.frames import Frames
from .core.layout import N_SENSORS
from .core.orientation import limb_force, tilt
from .core.saturation import bridge, saturated
from .core.poses import POSE_MAX_STD_G, POSE_MIN_APART_DEG, POSE_STILL  # noqa: F401 (re-exported)
from .core.still import StillSettings
from .directions import Directions
from .errors import InputError
from .smoothing import Smoothing, smooth

@dataclass(frozen=True)
class OrientSettings:
    method: str = "pitch-roll"  # or "paper" (thesis 4.3)
    pose_method: str = "wahba"  # or "two" (thesis 4.2)
    dynamic: str = "compensate"  # or "none": gravity alone, as the thesis
    smoothing: Smoothing | None = None
    still: StillSettings = POSE_STILL
    compensation: CompensationSettings = CompensationSettings()


def find_poses(time_s: np.ndarray, seq: np.ndarray, f: np.ndarray, s: StillSettings = POSE_STILL,
               sensors=range(N_SENSORS)):
    """The first still interval (pose A) and the next one that differs on every sensor worn (B)."""
    try:
        return poses.find_poses(time_s, seq, f, s, sensors)
    except poses.RangeRecordingError as e:
        raise RangeRecording(e.reason) from None
    except poses.PoseError as e:
        raise InputError(str(e)) from None


class RangeRecording(InputError):
    """The capture is a range recording, not a take: the caller names the file before `reason`."""

    def __init__(self, reason: str):
        super().__init__(f"the recording {reason}")
        self.reason = reason


def calibrate_poses(time_s, f, pose_a, pose_b, method="wahba", sensors=range(N_SENSORS)):
    """Mountings (5, 3, 3) and the per-sensor report table for the session file (sensors: the
    indices worn; the others keep the identity)."""
    try:
        return poses.calibrate_poses(time_s, f, pose_a, pose_b, method, sensors)
    except poses.PoseError as e:
        raise InputError(str(e)) from None


def orient_take(frames: Frames, cal: RangeCalibration, s: OrientSettings = OrientSettings(),
                pose_a=None, pose_b=None, mountings=None, yaw_rad=0.0,
                sensors=range(N_SENSORS)) -> tuple[Directions, dict]:
    """Directions of the good frames and the pose table for the session file.

    mountings: (5, 3, 3) from an earlier session instead of the poses; yaw_rad: each
    limb's heading about world z, scalar or (n_good, 5) (method "pitch-roll" only);
    sensors: the indices worn, which the poses calibrate (the others keep the identity).
    """
    fr = frames[frames.good]
    if len(fr) < 3:
        raise InputError(f"the capture holds {len(fr)} good frames; nothing to orient")
    f = cal.apply(fr.values)
    if mountings is None:
        if pose_a is None or pose_b is None:
            pose_a, pose_b = find_poses(fr.time_s, fr.seq, f, s.still, sensors)
        mountings, rows = calibrate_poses(fr.time_s, f, pose_a, pose_b, s.pose_method, sensors)
        pose = {"method": s.pose_method, "pose_a_s": list(pose_a), "pose_b_s": list(pose_b), "sensor": rows}
    else:
        pose = {"method": "given"}
    fl = limb_force(f, mountings)
    # An axis at its rail is not a value: bridged from its neighbours, confidence 0.
    rail = saturated(f.reshape(len(f), N_SENSORS, 3))
    if s.dynamic == "compensate":
        fl, dyn = dynamic.compensate(fr.time_s, fr.seq, fl, s.compensation, bad=rail)
    elif s.dynamic == "none":
        dyn = dynamic.magnitude_deviation(fl)
        fl = bridge(fr.seq, fl, rail)
    else:
        raise InputError(f"unknown dynamic mode {s.dynamic!r}; expected 'compensate' or 'none'")
    conf = np.where(rail, 0.0, dynamic.confidence(dyn))
    if s.smoothing is not None:
        fl = smooth(fr.seq, fl, s.smoothing)
    d, q = tilt(fl, s.method, yaw_rad)
    meta = {"method": s.method, "dynamic": s.dynamic, "dyn_flag_g": dynamic.DynamicSettings().max_dev_g,
            "conf": f"1 / (1 + (unexplained g / {dynamic.CONFIDENCE_HALF_G})^2); 0 at a saturated reading",
            "quaternion": "scalar first (w, x, y, z), limb -> world; world z up, x facing at pose A"}
    if s.smoothing is not None:
        meta["smoothing"] = [s.smoothing.width, s.smoothing.order]
    if fr.polarity_uncertain.any():  # the capture's flag has no column here: said, not dropped
        meta["polarity_uncertain_frames"] = int(fr.polarity_uncertain.sum())
    return Directions(fr.seq, fr.time_s, d, dyn, q, meta, conf), pose
