"""A processed take as two-pass retiming needs it: readings, limb rotations and sensor
positions on one uniform grid, and its acted part.

The take is processed through its cache (`mocap process`), so an unprocessed take is
processed first. The slow take's rotations for the prediction are its tilts (heading zero)
from the per-sensor path as its orient stage runs it, but without the flick test
(PREDICTION_COMPENSATION), whether the take is oriented per sensor or jointly (the default);
positions come from the skeleton those tilts pose, without the take's edits and with every
bone as its own tilt has it (no hinge turns: the exported knee leans its true way, and a
prediction built on it measured worse: docs/BENCHMARKS.md): the sensor sits
SENSOR_FRACTION along its bone.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ..core.dynamic import CompensationSettings
from ..core.layout import N_SENSORS
from ..errors import InputError, MocapError
from .acted import acted_start
from .readings import Readings, from_frames

RATE_HZ = 60.0
# The flick test (core/dynamic.py) leans a tilt on the reading where a flick's inward pull
# explains its magnitude: right for the pose, but the reading's own dynamics then enter the
# rotations the prediction adds the dynamics at the mapped pace to. Without it the maps came
# out better on the benches (shared walk p95 6.51 -> 5.02 frames; docs/BENCHMARKS.md, "The slow
# take's rotations without the flick test"); the retimed animation keeps the take's own poses.
PREDICTION_COMPENSATION = CompensationSettings(flick_r2=(1.0, 1.0))
SENSOR_FRACTION = 0.55  # where along its bone a sensor sits (worn mid-limb; unknown per actor)
POSE_EDGE_S = 0.2  # the pose interval's edges left out of its hold (the move into and out of it)


@dataclass(frozen=True)
class TakeSignals:
    name: str
    readings: Readings  # the whole take
    acted_s: tuple[float, float]
    sensors: tuple[str, ...]  # the rig's sensors
    rig_name: str
    result: object  # the TakeResult (for the skeleton of the slow take)


def _on_grid(t_src, values, grid):
    flat = values.reshape(len(values), -1)
    return np.stack([np.interp(grid, t_src, c) for c in flat.T], axis=1).reshape(len(grid), *values.shape[1:])


def sensor_positions(pose, sensors=None) -> np.ndarray:
    """(n, 5, 3) each sensor's world position on the posed skeleton (NaN for sensors without a bone)."""
    from ..skeleton import bone_starts

    joints = pose.joint_positions()
    starts = bone_starts(pose.rig, joints)
    out = np.full((len(joints), N_SENSORS, 3), np.nan)
    for b, bone in enumerate(pose.rig.bones):
        if bone.sensor:
            k = int(bone.sensor[1:]) - 1
            out[:, k] = starts[:, b] + SENSOR_FRACTION * (joints[:, 1 + b] - starts[:, b])
    return out


def _oriented(q: np.ndarray) -> np.ndarray:
    return np.isfinite(q).all(axis=(1, 2))


def from_result(res, name: str) -> TakeSignals:
    rd = from_frames(res.frames, res.calibration, res.mountings, RATE_HZ)
    if _oriented(res.directions.quat).sum() < 2:
        raise InputError(f"take {name}: no oriented frames")
    grid = rd.time_s
    pb = res.pose_table.get("pose_b_s") if isinstance(res.pose_table, dict) else None
    pose_b_end = float(pb[1]) if pb else float(grid[0])
    try:
        acted = (acted_start(grid, pose_b_end, RATE_HZ), float(grid[-1]))
    except MocapError as e:  # which of the two takes
        raise InputError(f"take {name}: {e}") from None
    return TakeSignals(name, rd, acted, tuple(res.pose.rig.sensors), res.pose.rig.name, res)


def limb_frames(sig: TakeSignals) -> tuple[np.ndarray, np.ndarray]:
    """(rot (n, 5, 3, 3) limb -> world, pos (n, 5, 3) sensor positions in m) on the readings'
    grid, as the prediction takes them (the module docstring)."""
    from ..orient import orient_take
    from ..take import orient_settings, pose_from_directions

    res = sig.result
    d = res.directions
    if res.config.dynamic != "none":  # the joint fit's output too: the per-sensor path again, no flick test
        d, _ = orient_take(res.frames, res.calibration, orient_settings(res.config, PREDICTION_COMPENSATION),
                           mountings=res.mountings)
    grid = sig.readings.time_s
    q = d.quat[..., [1, 2, 3, 0]]  # scalar first -> last
    ok = _oriented(q)
    qg = _on_grid(d.time_s[ok], q[ok], grid)
    rot = Rotation.from_quat(qg.reshape(-1, 4)).as_matrix().reshape(len(grid), N_SENSORS, 3, 3)
    pose, _ = pose_from_directions(d, res.pose.rig, hinges=False)
    return rot, _on_grid(pose.times_s, np.nan_to_num(sensor_positions(pose)), grid)


def load(path, progress=None) -> TakeSignals:
    from ..take import process_take

    res = process_take(path, progress=progress)
    return from_result(res, str(path))


def _acted_slice(sig: TakeSignals) -> slice:
    t = sig.readings.time_s
    a, b = np.searchsorted(t, sig.acted_s[0]), np.searchsorted(t, sig.acted_s[1], side="right")
    return slice(int(a), int(b))


def slow_side(sig: TakeSignals, pace: float = 1.0):
    """The slow take's acted part as a prediction model (predict.py); `pace`: its overall
    slowdown against the natural take."""
    from .predict import slow_model

    k = _acted_slice(sig)
    rd = sig.readings
    pb = sig.result.pose_table.get("pose_b_s") if isinstance(sig.result.pose_table, dict) else None
    hold = (rd.time_s >= pb[0] + POSE_EDGE_S) & (rd.time_s <= pb[1] - POSE_EDGE_S) if pb else None
    rot, pos = limb_frames(sig)
    return slow_model(rd.rate_hz, float(rd.time_s[k][0]), rd.f_g[k], rot[k], pos[k], pace,
                      hold_g=None if hold is None else rd.f_g[hold])


def overall_pace(slow: TakeSignals, natural: TakeSignals) -> float:
    """Slow acted time over natural acted time without its idle stretches."""
    from .acted import idle_cut

    _, f, _ = natural_side(natural)
    active = max(int(idle_cut(f, natural.readings.rate_hz).sum()), 2) / natural.readings.rate_hz
    return (slow.acted_s[1] - slow.acted_s[0]) / active


def natural_side(sig: TakeSignals):
    """(time (m,), readings (m, 5, 3), valid (m, 5, 3)) of the natural take's acted part."""
    k = _acted_slice(sig)
    rd = sig.readings
    return rd.time_s[k], rd.f_g[k], rd.valid[k]
