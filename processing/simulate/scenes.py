"""What the five sensors go through: a take (poses A and B, then a motion), a
range-calibration session, or arbitrary smooth tumbling for plain recordings.
Each returns a kinematics.Trajectory (world frame: z up, x the facing direction
during calibration, metres).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from ..bvh import BVH_TO_WORLD, Motion
from ..core.layout import N_SENSORS
from ..errors import MocapError
from ..motions import ramp
from .kinematics import Trajectory

POSE_RATE_HZ = 100.0  # knot rate of the still and transition parts
POSE_B = Rotation.from_euler("y", 90, degrees=True)  # limb x axis turned from forward to down
CMU_UNIT_M = 0.056444  # CMU's BVH length unit (mocap.cs.cmu.edu FAQ)


@dataclass(frozen=True)
class TakeTimeline:
    """Seconds on the take's clock. Pose A is held from 0 to a_end, B from b_start to b_end;
    the truth intervals (`pose_a_s`, `pose_b_s`) leave a margin inside the holds."""
    a_end: float = 2.0
    b_start: float = 3.1
    b_end: float = 5.0
    motion_start: float = 6.0
    tail_s: float = 1.0  # the last frame is held this long after the motion
    margin_s: float = 0.2

    @property
    def pose_a_s(self) -> tuple[float, float]:
        return (0.5, self.a_end - self.margin_s)

    @property
    def pose_b_s(self) -> tuple[float, float]:
        return (self.b_start + self.margin_s / 2, self.b_end - self.margin_s)


def guess_unit_m(motion: Motion) -> float:
    """Metres per file unit from the figure's height in frame 0: cm for ~170, CMU units for ~30."""
    pos, _ = motion.world_transforms()
    height = np.ptp(pos[0, :, 1])
    if height > 60:
        return 0.01
    if height > 8:
        return CMU_UNIT_M
    return 1.0


def resolve_bone(motion: Motion, spec: str) -> tuple[int, int | None]:
    """'A->B' (B a descendant of A) -> (a, b); 'A' -> (a, its only child, or None for its End Site)."""
    if "->" in spec:
        a_name, b_name = (p.strip() for p in spec.split("->", 1))
        a, b = motion.index(a_name), motion.index(b_name)
        k = b
        while k >= 0 and k != a:
            k = motion.joints[k].parent
        if k != a:
            raise MocapError(f"bone {spec!r}: {b_name!r} is not below {a_name!r} in the skeleton")
        return a, b
    a = motion.index(spec.strip())
    kids = motion.children(a)
    if motion.joints[a].end_site is not None and not kids:
        return a, None
    if len(kids) == 1:
        return a, kids[0]
    raise MocapError(f"bone {spec!r}: joint has {len(kids)} children; name one as '{spec}->CHILD'")


def limb_frames(x: np.ndarray, z_hint: np.ndarray) -> Rotation:
    """Rotations whose x axis is x (unit, (n, 3)) and whose z axis is z_hint made orthogonal to it."""
    y = np.cross(z_hint, x)
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    z = np.cross(x, y)
    return Rotation.from_matrix(np.stack([x, y, z], axis=2))


def motion_limbs(motion: Motion, bones: list[str], unit_m: float, fraction: float,
                 facing_deg: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per frame and bone, in our world frame: joint position (m), bone vector (m), limb rotation (quats).

    The limb's x is the bone; its roll is the joint's own frame, chosen so that in
    the first frame the limb's z is as close to up as the bone allows.
    """
    pos, quats = motion.world_transforms()
    ends = motion.end_positions()
    yaw = Rotation.from_euler("z", -facing_deg, degrees=True)
    to_world = yaw * Rotation.from_matrix(BVH_TO_WORLD)
    n = motion.n_frames
    joint_m = np.empty((n, len(bones), 3))
    bone_m = np.empty_like(joint_m)
    limb = np.empty((n, len(bones), 4))
    for s, spec in enumerate(bones):
        a, b = resolve_bone(motion, spec)
        pa = pos[:, a]
        pb = ends[:, a] if b is None else pos[:, b]
        joint_m[:, s] = to_world.apply(pa) * unit_m
        bone_m[:, s] = to_world.apply(pb - pa) * unit_m
        length = np.linalg.norm(bone_m[:, s], axis=1)
        if not np.all(length > 1e-6):
            raise MocapError(f"bone {spec!r} has zero length in some frames")
        x = bone_m[:, s] / length[:, None]
        joint_rot = to_world * Rotation.from_quat(quats[:, a])  # joint frame -> our world
        up = np.array([0.0, 0.0, 1.0]) if abs(x[0, 2]) < 0.95 else np.array([1.0, 0.0, 0.0])
        hint_local = joint_rot[0].inv().apply(up - x[0] * (up @ x[0]))
        limb[:, s] = limb_frames(x, joint_rot.apply(hint_local)).as_quat()
    fraction = np.broadcast_to(np.asarray(fraction, float), (len(bones),))
    return joint_m, bone_m, limb, fraction


def take_trajectory(motion: Motion, bones: list[str], speed: float = 1.0, fraction=0.6,
                    unit_m: float | None = None, facing_deg: float = 0.0,
                    timeline: TakeTimeline = TakeTimeline()) -> Trajectory:
    """Pose A, pose B, then `motion` played at `speed` (0.25: a quarter of natural speed)."""
    if len(bones) != N_SENSORS:
        raise MocapError(f"a take needs {N_SENSORS} bones (one per sensor), got {len(bones)}")
    if not speed > 0:
        raise MocapError(f"speed must be > 0, got {speed}")
    if motion.n_frames < 4:
        raise MocapError(f"the motion has {motion.n_frames} frames; a take needs at least 4")
    unit_m = guess_unit_m(motion) if unit_m is None else unit_m
    joint_m, bone_m, limb_q, frac = motion_limbs(motion, bones, unit_m, fraction, facing_deg)
    sensor_m = joint_m + frac[None, :, None] * bone_m
    tl = timeline

    # Still poses and transitions: the limb turns about its joint, placed where the motion starts.
    tp = np.arange(0.0, tl.motion_start, 1 / POSE_RATE_HZ)
    limb_p = np.empty((len(tp), N_SENSORS, 4))
    lever = frac * np.linalg.norm(bone_m[0], axis=1)
    for s in range(N_SENSORS):
        first = Rotation.from_quat(limb_q[0, s])
        ab = Slerp([0, 1], Rotation.concatenate([Rotation.identity(), POSE_B]))(ramp(tp, tl.a_end, tl.b_start))
        bm = Slerp([0, 1], Rotation.concatenate([POSE_B, first]))(ramp(tp, tl.b_end, tl.motion_start))
        limb_p[:, s] = np.where((tp < tl.b_end)[:, None], ab.as_quat(), bm.as_quat())
    pos_p = joint_m[0][None] + Rotation.from_quat(limb_p.reshape(-1, 4)).apply(
        np.repeat(lever[None], len(tp), 0).reshape(-1, 1) * [1.0, 0.0, 0.0]).reshape(len(tp), N_SENSORS, 3)

    tm = tl.motion_start + motion.times / speed
    tt = tm[-1] + np.arange(1, int(tl.tail_s * POSE_RATE_HZ) + 1) / POSE_RATE_HZ
    t = np.concatenate([tp, tm, tt])
    limb = np.concatenate([limb_p, limb_q, np.repeat(limb_q[-1:], len(tt), 0)])
    position = np.concatenate([pos_p, sensor_m, np.repeat(sensor_m[-1:], len(tt), 0)])
    return Trajectory(t, _continuous(limb), position)


def _continuous(q: np.ndarray) -> np.ndarray:
    """Flip quaternion signs so consecutive knots are on the same hemisphere (cosmetic for splines)."""
    q = q.copy()
    dots = np.einsum("tsk,tsk->ts", q[1:], q[:-1])
    flips = np.cumsum(dots < 0, axis=0) % 2
    q[1:][flips.astype(bool)] *= -1
    return q


# --- range calibration ------------------------------------------------------
AXIS_UP = {  # sensor orientation (in the world) putting that sensor axis up
    "+x": Rotation.from_euler("y", -90, degrees=True), "-x": Rotation.from_euler("y", 90, degrees=True),
    "+y": Rotation.from_euler("x", 90, degrees=True), "-y": Rotation.from_euler("x", -90, degrees=True),
    "+z": Rotation.identity(), "-z": Rotation.from_euler("x", 180, degrees=True),
}
JERK_HZ = 8.0  # the shake between two holds
JERK_SIGMA_S = 0.05


@dataclass(frozen=True)
class RangeSchedule:
    hold_s: float = 1.2
    move_s: float = 0.7
    lead_s: float = 0.4
    jerk_g: float = 1.2  # peak acceleration of the shake between holds
    tilt_deg: float = 0.0  # how far off axis-aligned each hold is (random direction)


def range_trajectory(rng: np.random.Generator, sched: RangeSchedule = RangeSchedule()):
    """Each sensor visits the six axis-up orientations (own random order and heading), all at once.

    The trajectory's frames are the SENSOR frames (render with an identity mount).
    Returns (trajectory, holds) with holds[s] = [(t0, t1, "+x"), ...] (truth intervals with margins).
    """
    step = sched.hold_s + sched.move_s
    total = sched.lead_s + 6 * step - sched.move_s + sched.lead_s
    t = np.arange(0.0, total, 1 / (4 * POSE_RATE_HZ))
    quats = np.empty((len(t), N_SENSORS, 4))
    pos = np.zeros((len(t), N_SENSORS, 3))
    holds = []
    for s in range(N_SENSORS):
        order = list(rng.permutation(list(AXIS_UP)))
        keys = []
        for name in order:
            tilt = Rotation.from_rotvec(np.r_[rng.normal(size=2), 0.0] / np.sqrt(2) * np.radians(sched.tilt_deg))
            keys.append(Rotation.from_euler("z", rng.uniform(0, 360), degrees=True) * tilt * AXIS_UP[name])
        starts = sched.lead_s + step * np.arange(6)
        q = np.tile(keys[0].as_quat(), (len(t), 1))
        for j in range(1, 6):
            m0 = starts[j - 1] + sched.hold_s
            mv = (t >= m0) & (t < m0 + sched.move_s)
            q[mv] = Slerp([0, 1], Rotation.concatenate([keys[j - 1], keys[j]]))(ramp(t[mv], m0, m0 + sched.move_s)).as_quat()
            q[t >= m0 + sched.move_s] = keys[j].as_quat()
            # The shake: a windowed 8 Hz wiggle centred in the move, random direction.
            tc = m0 + sched.move_s / 2
            d = rng.normal(size=3)
            d /= np.linalg.norm(d)
            amp = sched.jerk_g * 9.80665 / (2 * np.pi * JERK_HZ) ** 2
            w = np.exp(-0.5 * ((t - tc) / JERK_SIGMA_S) ** 2) * np.sin(2 * np.pi * JERK_HZ * (t - tc))
            pos[:, s] += amp * w[:, None] * d
        quats[:, s] = q
        margin = 0.1
        holds.append([(float(a + margin), float(a + sched.hold_s - margin), name) for a, name in zip(starts, order)])
    return Trajectory(t, _continuous(quats), pos), holds


# --- plain recordings ----------------------------------------------------------
def tumbling_trajectory(rng: np.random.Generator, duration_s: float) -> Trajectory:
    """Smooth random turning and shaking of the five sensors, for recordings without a take."""
    t = np.arange(0.0, duration_s + 0.5, 1 / POSE_RATE_HZ)
    quats = np.empty((len(t), N_SENSORS, 4))
    pos = np.zeros((len(t), N_SENSORS, 3))
    for s in range(N_SENSORS):
        f = rng.uniform(0.05, 0.6, (3, 3))
        a = rng.uniform(0.3, 1.6, (3, 3))
        ph = rng.uniform(0, 2 * np.pi, (3, 3))
        rotvec = np.einsum("ij,tij->tj", a, np.sin(2 * np.pi * f[None] * t[:, None, None] + ph[None]))
        quats[:, s] = (Rotation.random(random_state=rng) * Rotation.from_rotvec(rotvec)).as_quat()
        fp = rng.uniform(0.5, 3.0, 3)
        ap = rng.uniform(0.1, 0.4, 3) * 9.80665 / (2 * np.pi * fp) ** 2  # 0.1-0.4 g of shaking
        pos[:, s] = ap * np.sin(2 * np.pi * fp * t[:, None] + rng.uniform(0, 2 * np.pi, 3))
    return Trajectory(t, _continuous(quats), pos)
