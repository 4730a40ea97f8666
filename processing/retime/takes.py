"""Two takes in, the slow take's skeleton at the natural take's timing out (docs/RETIMING.md,
"Two passes"): checks that the takes can be matched, aligns them (twopass.py) and poses
the slow skeleton on the map.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from ..errors import InputError, MocapError
from ..skeleton import Pose
from . import take_signals
from .twopass import TwoPassResult, TwoPassSettings, align_twopass

GRAVITY_BAND_G = (0.6, 1.4)  # a working sensor's median |f|: gravity, give or take the body's acceleration
# The slow pass acts the motion 2x-8x slower (docs/RETIMING.md); two passes at one speed read
# about 1 (the shared walk onto itself 1.00). A slow take that acts it clearly faster than the
# natural one is the natural pass (the takes the wrong way round: the shared pairs swapped read
# 0.26 and 0.40) or another motion (the shared raise_slow onto walk_natural: 0.67); matched
# anyway it gives the fast pass's poses, so the result is marked LOW CONFIDENCE with that cause.
MIN_OVERALL_PACE = 0.75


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
    """Sensors that do not read gravity over the acted part (unplugged, broken)."""
    t, f, v = take_signals.natural_side(sig)
    out = set()
    for k in range(f.shape[1]):
        ok = v[:, k].all(axis=1)
        g = np.median(np.linalg.norm(f[ok, k], axis=1)) if ok.sum() >= 2 else 0.0
        if not GRAVITY_BAND_G[0] < g < GRAVITY_BAND_G[1]:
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
    return retime_signals(take_signals.load(slow_path, progress), take_signals.load(natural_path, progress),
                          fps, settings)


def retime_signals(slow: take_signals.TakeSignals, nat: take_signals.TakeSignals, fps: int | None = None,
                   settings: TwoPassSettings = TwoPassSettings()) -> TakesResult:
    check_pair(slow, nat)
    dead = _dead(slow) | _dead(nat)
    used = [k for k in range(5) if f"s{k + 1}" in slow.sensors and k not in dead]
    if not used:
        raise InputError(f"no sensor of the rig reads anything in both takes ({slow.name}, {nat.name})")
    pace = take_signals.overall_pace(slow, nat)
    model = take_signals.slow_side(slow, pace)
    t, y, v = take_signals.natural_side(nat)
    v = v.copy()
    v[:, [k for k in range(5) if k not in used]] = False
    try:
        match = align_twopass(model, t, y, v, settings, sensors=used)
    except MocapError as e:  # which two takes
        raise InputError(f"{slow.name} onto {nat.name}: {e}") from None
    if pace < MIN_OVERALL_PACE:  # written, as any doubtful match, and marked with the likely cause
        acted = slow.acted_s[1] - slow.acted_s[0]
        why = (f"{slow.name} (the slow pass) acts its motion in {acted:.1f} s, {nat.name} (the natural pass) in "
               f"{acted / pace:.1f} s, but the slow pass should be the slower one: the takes may be the wrong way round "
               "(mocap retime SLOW_TAKE --take NATURAL_TAKE; [retime] slow in the natural take's take.toml) "
               "or of different motions, the slow recording cut short, or the natural take holding long idle "
               "that is not still (it counts as acted)")
        match = replace(match, low_confidence=True, doubt=why + (f"; {match.doubt}" if match.doubt else ""))
    fps = fps or nat.result.config.fps
    pose = pose_on_map(slow.result.pose, match.fit.t_s, match.fit.u_s, fps)
    return TakesResult(match, pose, fps, slow, nat, tuple(f"s{k + 1}" for k in sorted(dead)))


def directions_on_map(d, t_nat: np.ndarray, u_of_t: np.ndarray):
    """The slow take's directions and tilts (processing.directions.Directions) at natural
    times t: each limb as it was at slow time u(t)."""
    from ..directions import Directions

    u = np.clip(u_of_t, d.time_s[0], d.time_s[-1])
    n, k = len(t_nat), d.direction.shape[1]
    direction = np.stack([np.stack([np.interp(u, d.time_s, d.direction[:, s, a]) for a in range(3)], axis=1)
                          for s in range(k)], axis=1)
    direction /= np.linalg.norm(direction, axis=2, keepdims=True)
    quat = np.empty((n, k, 4))
    for s in range(k):
        q = d.quat[:, s][:, [1, 2, 3, 0]]
        quat[:, s] = Slerp(d.time_s, Rotation.from_quat(q))(u).as_quat()[:, [3, 0, 1, 2]]
    dyn = np.stack([np.interp(u, d.time_s, d.dyn[:, s]) for s in range(k)], axis=1)
    meta = {**(d.meta if isinstance(d.meta, dict) else {}), "retimed": "slow take on the natural take's timing"}
    return Directions(np.arange(n, dtype=np.int64), np.asarray(t_nat, float), direction, dyn, quat, meta)
