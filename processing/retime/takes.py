"""Two takes in, the slow take's skeleton at the natural take's timing out (docs/RETIMING.md,
"Two passes"): checks that the takes can be matched, aligns them (twopass.py) and poses
the slow skeleton on the map.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from ..errors import InputError
from ..skeleton import Pose
from . import take_signals
from .twopass import TwoPassResult, TwoPassSettings, align_twopass

DEAD_SENSOR_G = 0.005  # a sensor whose readings vary less than this over the acted part is not there


@dataclass(frozen=True)
class TakesResult:
    match: TwoPassResult
    pose: Pose  # the slow skeleton at natural times (uniform at fps)
    fps: int
    slow: take_signals.TakeSignals
    natural: take_signals.TakeSignals
    left_out: tuple[str, ...]  # sensors not used in the match (dead in a take)


def check_pair(slow: take_signals.TakeSignals, nat: take_signals.TakeSignals) -> None:
    """Same rig sensors on both sides, driving the same bones."""
    def drive(sig):
        return {b.sensor: b.name for b in sig.result.pose.rig.bones if b.sensor}

    a, b = drive(slow), drive(nat)
    if set(a) != set(b):
        raise InputError(f"the takes' rigs use different sensors: {slow.name} has {', '.join(sorted(a))}, "
                         f"{nat.name} has {', '.join(sorted(b))} (retime needs the same sensors on the same limbs)")
    diff = sorted(s for s in a if a[s] != b[s])
    if diff:
        s = diff[0]
        raise InputError(f"the takes use different rigs: sensor {s} drives {a[s]!r} in {slow.name} "
                         f"but {b[s]!r} in {nat.name}")


def _dead(sig: take_signals.TakeSignals) -> set[int]:
    t, f, v = take_signals.natural_side(sig)
    out = set()
    for k in range(f.shape[1]):
        ok = v[:, k].all(axis=1)
        if ok.sum() < 2 or np.max(np.std(f[ok, k], axis=0)) < DEAD_SENSOR_G:
            out.add(k)
    return out


def pose_on_map(pose: Pose, t_nat: np.ndarray, u_of_t: np.ndarray, fps: int) -> Pose:
    """The pose at natural times t0 + k / fps: each bone's rotation slerped at slow time u(t)."""
    t = np.arange(t_nat[0], t_nat[-1] + 1e-9, 1.0 / fps)
    u = np.clip(np.interp(t, t_nat, u_of_t), pose.times_s[0], pose.times_s[-1])
    rot = np.stack([Slerp(pose.times_s, Rotation.from_quat(pose.rotations[:, b]))(u).as_quat()
                    for b in range(pose.rotations.shape[1])], axis=1)
    root = np.stack([np.interp(u, pose.times_s, pose.root_m[:, a]) for a in range(3)], axis=1)
    return Pose(pose.rig, t, rot, root)


def retime_takes(slow_path, natural_path, fps: int | None = None,
                 settings: TwoPassSettings = TwoPassSettings(), progress=None) -> TakesResult:
    slow = take_signals.load(slow_path, progress)
    nat = take_signals.load(natural_path, progress)
    check_pair(slow, nat)
    dead = _dead(slow) | _dead(nat)
    used = [k for k in range(5) if f"s{k + 1}" in slow.sensors and k not in dead]
    if not used:
        raise InputError(f"no sensor of the rig reads anything in both takes ({slow.name}, {nat.name})")
    model = take_signals.slow_side(slow)
    t, y, v = take_signals.natural_side(nat)
    v = v.copy()
    v[:, [k for k in range(5) if k not in used]] = False
    match = align_twopass(model, t, y, v, settings, sensors=used)
    fps = fps or nat.result.config.fps
    pose = pose_on_map(slow.result.pose, match.fit.t_s, match.fit.u_s, fps)
    return TakesResult(match, pose, fps, slow, nat, tuple(f"s{k + 1}" for k in sorted(dead)))
