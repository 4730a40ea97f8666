"""Export a posed rig: BVH for animation packages, CSV for analysis tools (docs/RIG.md, "Export").

BVH: the rig's axis convention (default Y up, facing +Z), the rest pose in
the OFFSETs (ROOT OFFSET zero, absolute root position in its channels, so
readers that add and readers that replace agree), one Euler order for every
joint, angles kept continuous from frame to frame (no ±180° or gimbal-branch
jumps), uniform frame time at a chosen rate resampled from the capture's
uneven frame times: rotations by slerp, the root position linearly.
"""
from __future__ import annotations

import os
import warnings

import numpy as np
from scipy.spatial.transform import Rotation

from .bvh import Joint, Motion, write_bvh
from .core.rotations import compose, slerp
from .errors import InputError
from .rig import Rig
from .skeleton import Pose

EXPORT_FPS = (24, 25, 30, 60)
END_SLACK = 1e-3  # of a frame
EULER_ORDER = "ZXY"  # intrinsic, as BVH channels: R = Rz · Rx · Ry
# |cos(middle angle)| below this is gimbal lock: the outer angles are then held continuous.
# 1e-4 keeps the pose error of holding under 0.01 degrees.
GIMBAL_COS = 1e-4
_CHANNEL = {"X": "Xrotation", "Y": "Yrotation", "Z": "Zrotation"}


def resample(pose: Pose, fps: float) -> Pose:
    """The pose at uniform times t0 + k/fps over the capture (slerp per bone, root linear)."""
    if fps not in EXPORT_FPS:
        raise InputError(f"export rate must be one of {', '.join(map(str, EXPORT_FPS))} fps, got {fps:g}")
    t = pose.times_s
    keep = np.concatenate([[True], np.diff(t) > 0])
    if not np.all(np.diff(t[keep]) > 0):
        raise InputError("frame times must increase to be resampled")
    t = t[keep]
    if len(t) < 2:
        raise InputError("need at least two frames to export")
    times = frame_times(t[0], t[-1], fps)
    at = np.minimum(times, t[-1])
    # Every bone at once: the interval each output time falls in, and how far along it.
    i = np.clip(np.searchsorted(t, at, side="right") - 1, 0, len(t) - 2)
    f = (at - t[i]) / (t[i + 1] - t[i])
    q = pose.rotations[keep]
    rot = slerp(q[i], q[i + 1], np.broadcast_to(f[:, None], q[i].shape[:2]))
    root = np.stack([np.interp(at, t, pose.root_m[keep, a]) for a in range(3)], axis=1)
    return Pose(rig=pose.rig, times_s=times, rotations=rot, root_m=root)


def frame_times(t0: float, t_last: float, fps: float) -> np.ndarray:
    """The BVH's frame times on the take's clock: frame k at t0 + k/fps, t0 the first pose's time,
    up to the last pose (a last pose short of a frame by rounding only, up to END_SLACK of a frame,
    still gets it: CSV times have 7 decimals)."""
    return t0 + np.arange(int(np.floor((t_last - t0) * fps + END_SLACK)) + 1) / fps


def continuous_euler(rot: Rotation, order: str = EULER_ORDER, start_near: np.ndarray | None = None) -> np.ndarray:
    """(n, 3) Euler degrees for the rotations, continuous from frame to frame:
    1. per frame, of the two equivalent Tait–Bryan solutions (a, b, c) and
       (a + 180°, 180° - b, c + 180°), the one nearer the previous frame's choice (the first
       frame's: the one nearer `start_near`, degrees, if given; else scipy's);
    2. at gimbal lock (middle angle ±90°, where only the sum or difference of the outer two is
       defined) the first angle is held at its last unlocked value and the third takes the rest;
    3. each angle unwrapped (no ±360° jumps)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # gimbal lock: handled below
        a = rot.as_euler(order)
    n = len(a)
    if n == 0:
        return a
    b = np.stack([a[:, 0] + np.pi, np.pi - a[:, 1], a[:, 2] + np.pi], axis=1)
    locked = np.abs(np.cos(a[:, 1])) < GIMBAL_COS

    def dist(x, y):  # summed wrapped angle differences, frame i to i+1
        return np.abs((y[1:] - x[:-1] + np.pi) % (2 * np.pi) - np.pi).sum(axis=1)

    # Greedy: from state s (0: solution a, 1: b) at frame i, go to the nearer solution at i+1.
    # Each step is a map of {0, 1} into itself (a constant, the identity or a swap), so the state
    # after step i is the last constant's value flipped once per swap since: no loop over frames.
    to0 = dist(a, b) < dist(a, a)  # the step's image of state 0 (True: 1)
    to1 = dist(b, b) < dist(b, a)  # ... of state 1
    s0 = False  # frame 0's solution (True: b)
    if start_near is not None:
        ref = np.radians(np.asarray(start_near, float))
        near = lambda x: np.abs((x - ref + np.pi) % (2 * np.pi) - np.pi).sum()  # noqa: E731
        s0 = bool(near(b[0]) < near(a[0]))
    const = to0 == to1
    swap_count = np.cumsum(to0 & ~to1)
    last = np.maximum.accumulate(np.where(const, np.arange(n - 1), -1))
    since = np.where(last >= 0, swap_count - swap_count[np.maximum(last, 0)], swap_count)
    start = np.where(last >= 0, to0[np.maximum(last, 0)], s0)
    pick = np.concatenate([[s0], start ^ (since % 2 == 1)])
    out = np.where(pick[:, None], b, a)
    if locked.any():
        free = np.where(~locked, np.arange(n), -1)
        last = np.maximum.accumulate(free)  # the last unlocked frame at or before each frame
        first = np.where(last >= 0, out[np.maximum(last, 0), 0], 0.0)[locked]
        out[locked] = _held(rot[np.flatnonzero(locked)], order, a[locked], first)
    return np.degrees(np.unwrap(out, axis=0))


def _held(r: Rotation, order: str, angles: np.ndarray, first: np.ndarray) -> np.ndarray:
    """Locked frames' angles with the first set to `first`: of the two ways the third can
    compensate (sum or difference), the one that reproduces the rotation."""
    cands = [np.stack([first, angles[:, 1], angles[:, 2] + s * (angles[:, 0] - first)], axis=1)
             for s in (1.0, -1.0)]
    err = [compose(Rotation.from_euler(order, c), r.inv()).magnitude() for c in cands]
    return np.where((err[0] <= err[1])[:, None], cands[0], cands[1])


AUTO_ORDERS = {"X": "ZXY", "Y": "ZYX", "Z": "XZY"}
TAIT_BRYAN = ("ZXY", "ZYX", "XZY", "XYZ", "YXZ", "YZX")
# "auto" keeps the bone's default order unless another makes its largest frame-to-frame
# Euler step smaller by more than this many degrees.
AUTO_MARGIN_DEG = 5.0
AUTO_SMOOTH_DEG = 20.0  # a default order whose steps all stay below this is kept without a search


def euler_order(rig: Rig, b: int, rot: Rotation | None = None) -> tuple[str, np.ndarray | None]:
    """The bone's Euler order and its angles for `rot` (export axes; None: not computed): the
    rig's order; or with "auto", of the six Tait–Bryan orders the one whose continuous curves
    have the smallest largest step between frames, preferring the order with the bone's own
    rest axis in the middle (lock then needs a 90° twist about the bone rather than an everyday
    swing such as a knee bent 90°)."""
    if rig.euler_order != "auto":
        return rig.euler_order, None if rot is None else continuous_euler(rot, rig.euler_order)
    axis = "XYZ"[int(np.argmax(np.abs(rig.export_axes @ rig.bones[b].rest)))]
    default = AUTO_ORDERS[axis]
    if rot is None or len(rot) < 2:
        return default, None if rot is None else continuous_euler(rot, default)
    curves = {default: continuous_euler(rot, default)}
    step = {default: float(np.abs(np.diff(curves[default], axis=0)).max())}
    if step[default] <= AUTO_SMOOTH_DEG:
        return default, curves[default]
    for o in TAIT_BRYAN:
        if o not in curves:
            curves[o] = continuous_euler(rot, o)
            step[o] = float(np.abs(np.diff(curves[o], axis=0)).max())
    best = min(TAIT_BRYAN, key=lambda o: step[o])
    order = best if step[best] < step[default] - AUTO_MARGIN_DEG else default
    return order, curves[order]


def to_motion(pose: Pose) -> Motion:
    """The pose as a BVH Motion in the rig's export axes and units (frames at pose.times_s)."""
    rig = pose.rig
    m = rig.export_axes
    u = rig.units_per_m
    rest = rig.rest_vectors()
    local = pose.local_rotations()
    # Each bone's rotation in export axes, M·R·Mᵀ: the same angle about the axis turned by M.
    rots = [Rotation.from_quat(np.concatenate([local[:, b, :3] @ m.T, local[:, b, 3:]], 1))
            for b in range(len(rig.bones))]
    chosen = [euler_order(rig, b, rots[b]) for b in range(len(rig.bones))]
    orders = [o for o, _ in chosen]
    joints = [Joint(rig.root_name, -1, np.zeros(3),
                    ("Xposition", "Yposition", "Zposition", *(_CHANNEL[c] for c in EULER_ORDER)))]
    for b, bone in enumerate(rig.bones):
        offset = bone.offset_m if bone.parent < 0 else rest[bone.parent]
        joints.append(Joint(bone.name, 0 if bone.parent < 0 else 1 + bone.parent, m @ offset * u,
                            tuple(_CHANNEL[c] for c in orders[b])))
    for b in range(len(rig.bones)):
        if not rig.children(b):
            joints[1 + b].end_site = m @ rest[b] * u
    n = len(pose.times_s)
    cols = [pose.root_m @ m.T * u, np.zeros((n, 3))]
    cols += [angles for _, angles in chosen]
    frame_time = float(np.median(np.diff(pose.times_s))) if n > 1 else 1.0 / 30
    return Motion(joints, frame_time, np.concatenate(cols, axis=1))


def export_bvh(path: str | os.PathLike, pose: Pose, fps: float = 30) -> Pose:
    """Write the BVH at `fps`; returns the resampled pose it wrote (for checks and CSVs)."""
    uniform = resample(pose, fps)
    write_pose_bvh(path, uniform, fps)
    return uniform


def write_pose_bvh(path: str | os.PathLike, uniform: Pose, fps: float) -> None:
    """Write a pose already at the BVH's frames (`resample`'s output) at `fps`."""
    motion = to_motion(uniform)
    motion.frame_time = 1.0 / fps
    write_bvh(path, motion)


def joint_names(rig: Rig) -> list[str]:
    """Names of `Pose.joint_positions()`'s columns: the root, then each bone's end joint."""
    return [rig.root_name, *(f"{b.name}_end" for b in rig.bones)]


def write_positions_csv(path: str | os.PathLike, pose: Pose) -> None:
    """Joint world positions per frame: time_s, then x,y,z (m, world frame z up) per joint."""
    joints = pose.joint_positions()
    names = joint_names(pose.rig)
    header = ["time_s"] + [f"{j}_{a}" for j in names for a in "xyz"]
    data = np.column_stack([pose.times_s, joints.reshape(len(joints), -1)])
    _write(path, header, data, ["%.7f"] + ["%.6f"] * (data.shape[1] - 1))


def write_bones_csv(path: str | os.PathLike, pose: Pose, flags: np.ndarray | None = None) -> None:
    """Per frame and bone: the final direction (after heading and warp), the world rotation as
    a quaternion (qw first; it turns the rig's rest pose, in world axes, to the bone's pose) and
    a flag (1: the bone's sensor read dynamic acceleration over the directions' `dyn_flag_g`, or
    a saturated reading bridged from its neighbours; 0 for bones without a sensor)."""
    rig = pose.rig
    d = pose.directions
    q = pose.rotations
    n = len(pose.times_s)
    flags = np.zeros((n, len(rig.bones)), bool) if flags is None else np.asarray(flags, bool)
    header, cols = ["time_s"], [pose.times_s[:, None]]
    for b, bone in enumerate(rig.bones):
        header += [f"{bone.name}_{c}" for c in ("dx", "dy", "dz", "qw", "qx", "qy", "qz", "flag")]
        cols += [d[:, b], q[:, b, 3:4], q[:, b, :3], flags[:, b:b + 1].astype(float)]
    data = np.concatenate(cols, axis=1)
    fmt = ["%.7f"] + (["%.6f"] * 7 + ["%d"]) * len(rig.bones)
    _write(path, header, data, fmt)


def _write(path, header, data, fmt) -> None:
    with open(path, "w", newline="") as f:
        f.write(",".join(header) + "\n")
        if len(data):
            np.savetxt(f, data, fmt=fmt, delimiter=",")
