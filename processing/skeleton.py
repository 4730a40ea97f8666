"""The kinematic chain (thesis §5.2, eq. 15–17) and each bone's rotation for export.

Positions follow eq. 16: a bone starts where its parent ends (or at the root
joint plus its offset) and ends `length × direction` further on. For export
every bone also needs a full rotation, not only a direction: the rest
direction aimed at the captured direction, plus a twist about the bone.

Twist (docs/RIG.md, "The chain"): a reference frame is parallel-transported
along the direction curve (each frame turned by the smallest rotation from
the previous direction to the next), which can never flip. The wanted twist
is the sensor's tilt quaternion's where it tells the twist (the bone is not
near vertical, so gravity shows the roll), or without tilts the smallest
rotation from the rest direction's (away from the opposite of the rest
direction); it is measured against the reference, unwrapped, and
interpolated across the stretches where it is not known.

Quaternions crossing this module's boundary are scalar-LAST (scipy).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from .core.rotations import compose, quat_multiply, rotvec
from .heading import HeadingCurve, heading_rotations
from .hinge import behind_parent, half_turns
from .rig import Rig

X_AXIS = np.array([1.0, 0.0, 0.0])  # the limb frame's x: along the bone (SIGNAL.md)
# Roll about the bone is unobservable when the bone is near vertical (gravity along it);
# beyond this elevation the tilt's twist is replaced by interpolation.
TWIST_MAX_ELEVATION_DEG = 75.0
# Without a tilt the twist is the smallest rotation from rest, except within this angle of the
# opposite of the rest direction, where that rotation is undefined.
REST_OPPOSITE_DEG = 60.0
WARP_CHANGED_TOL = 1e-9  # a warped direction differing less than this from the input is unchanged

Warp = Callable[[np.ndarray, np.ndarray], np.ndarray]  # (times (n,), directions (n, bones, 3)) -> directions


def swing(a: np.ndarray, b: np.ndarray) -> Rotation:
    """The smallest rotations taking unit vectors a to b (broadcast over (..., 3)); 180° about a
    perpendicular axis where they are opposite."""
    a, b = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float))
    a = a.reshape(-1, 3)
    b = b.reshape(-1, 3)
    # b's part across a, p, fixes both the axis (a x p) and the angle (atan2(|p|, a . b)), and
    # a turned by them is (a . b) a + p: b to rounding even where b is nearly -a (where the
    # half-angle forms lose it)
    c = np.einsum("ij,ij->i", a, b)
    p = b - c[:, None] * a
    p -= np.einsum("ij,ij->i", p, a)[:, None] * a  # twice: what rounding left along a goes too
    size = np.linalg.norm(p, axis=1)
    across = size > 1e-15  # below: b is a or -a to rounding
    axis = np.cross(a, p / np.where(across, size, 1.0)[:, None])
    opposite = ~across & (c < 0)
    if np.any(opposite):
        ao = a[opposite]
        helper = np.where(np.abs(ao[:, :1]) < 0.9, X_AXIS, np.array([0.0, 1.0, 0.0]))
        perp = np.cross(ao, helper)
        axis[opposite] = perp / np.linalg.norm(perp, axis=1, keepdims=True)
    # half-angle sine and cosine, each from the side where it is well conditioned (sin θ = |p|)
    near = c >= 0
    big = np.sqrt(0.5 * (1.0 + np.where(near, c, -c)))
    small = size / (2.0 * big)
    q = np.concatenate([axis * np.where(near, small, big)[:, None], np.where(near, big, small)[:, None]], axis=1)
    return Rotation.from_quat(q)


def _cumulative(steps: Rotation) -> Rotation:
    """Prefix products P_k = s_k · … · s_1 · s_0, vectorised (Hillis–Steele scan, log2 n passes
    of batched quaternion products, normalised once at the end)."""
    q = steps.as_quat()
    shift = 1
    while shift < len(q):
        q[shift:] = quat_multiply(q[shift:], q[:-shift])
        shift *= 2
    return Rotation.from_quat(q)


def transported_frames(directions: np.ndarray, rest: np.ndarray) -> Rotation:
    """(n,) rotations R with R·rest = directions, moving from frame to frame by the smallest
    rotation (parallel transport): continuous whatever the directions do, no flips."""
    d = np.asarray(directions, float)
    first = swing(rest, d[:1])
    if len(d) == 1:
        return first
    steps = swing(d[:-1], d[1:])
    return _exact(_cumulative(Rotation.concatenate([first, steps])), rest, d)


def _exact(r: Rotation, rest: np.ndarray, d: np.ndarray) -> Rotation:
    """r corrected by the (tiny, well-conditioned) swing that makes r·rest equal d to rounding:
    a swing between nearly opposite vectors, and long products of them, lose digits."""
    return compose(swing(r.apply(rest), d), r)


def aimed_frames(directions: np.ndarray, rest: np.ndarray) -> Rotation:
    """Rotations aiming `rest` at `directions` without a tilt to tell the twist: the smallest
    rotation from the rest direction (no twist relative to the rest pose, whatever the path),
    except near the opposite of the rest direction, where that is undefined and the twist is
    carried over continuously instead."""
    d = np.asarray(directions, float)
    seen = np.einsum("ij,j->i", d, rest) > -np.cos(np.radians(REST_OPPOSITE_DEG))
    return _with_twist(d, rest, swing(rest, d), seen)


def twisted_frames(directions: np.ndarray, rest: np.ndarray, tilts: Rotation) -> Rotation:
    """Rotations aiming `rest` at `directions` with the twist the tilt quaternions (limb to
    world) show where the bone is not near vertical; never flipping between frames."""
    d = np.asarray(directions, float)
    # The rest pose relates to calibration pose A (limb x forward, z up) by the smallest
    # rotation from the rest direction to x: a T-pose arm keeps its up, a leg's front faces forward.
    cand = compose(tilts, swing(rest, X_AXIS))
    seen = np.abs(d[:, 2]) < np.sin(np.radians(TWIST_MAX_ELEVATION_DEG))
    return _with_twist(d, rest, cand, seen)


def _with_twist(d: np.ndarray, rest: np.ndarray, wanted: Rotation, seen: np.ndarray) -> Rotation:
    """Rotations aiming rest at d, twisted about d like `wanted` where `seen`; elsewhere the
    twist (measured against a parallel-transported frame, unwrapped) is interpolated."""
    ref = transported_frames(d, rest)
    wanted = compose(swing(wanted.apply(rest), d), wanted)  # aim exactly at d, keep the twist
    rv = rotvec(compose(wanted, ref.inv()).as_quat())  # a rotation about d: the twist of `wanted` against ref
    phi = np.einsum("ij,ij->i", rv, d)
    seen = np.flatnonzero(seen)
    if len(seen) == 0:
        return ref
    phi = np.interp(np.arange(len(d)), seen, np.unwrap(phi[seen]))
    return _exact(compose(Rotation.from_rotvec(phi[:, None] * d), ref), rest, d)


@dataclass
class Pose:
    """A posed rig over time: every bone's world rotation; positions follow from it."""
    rig: Rig
    times_s: np.ndarray  # (n,)
    rotations: np.ndarray  # (n, bones, 4) world rotation of each bone from its rest pose, scalar-last
    root_m: np.ndarray  # (n, 3) root joint position, world frame

    def rotation(self, b: int) -> Rotation:
        return Rotation.from_quat(self.rotations[:, b])

    @property
    def directions(self) -> np.ndarray:
        """(n, bones, 3) unit direction of each bone (the eq. 15 aim)."""
        return np.stack([self.rotation(b).apply(bone.rest) for b, bone in enumerate(self.rig.bones)], axis=1)

    def joint_positions(self) -> np.ndarray:
        """(n, 1 + bones, 3): the root, then each bone's end joint (eq. 16), metres."""
        return chain_positions(self.rig, self.directions, self.root_m)

    def local_rotations(self) -> np.ndarray:
        """(n, bones, 4) each bone's rotation relative to its parent's (scalar-last)."""
        out = self.rotations.copy()
        for b, bone in enumerate(self.rig.bones):
            if bone.parent >= 0:
                out[:, b] = compose(self.rotation(bone.parent).inv(), self.rotation(b)).as_quat()
        return out


def chain_positions(rig: Rig, directions: np.ndarray, root_m: np.ndarray) -> np.ndarray:
    """Eq. 16: j_n = j_(n-1) + l_n · B_n, over (n, bones, 3) unit directions."""
    n = directions.shape[0]
    out = np.empty((n, 1 + len(rig.bones), 3))
    out[:, 0] = root_m
    for b, bone in enumerate(rig.bones):
        start = out[:, 0] + bone.offset_m if bone.parent < 0 else out[:, 1 + bone.parent]
        out[:, 1 + b] = start + bone.length_m * directions[:, b]
    return out


def bone_starts(rig: Rig, joints: np.ndarray) -> np.ndarray:
    """(n, bones, 3) each bone's start joint from `chain_positions`' output."""
    return np.stack([joints[:, 0] + bone.offset_m if bone.parent < 0 else joints[:, 1 + bone.parent]
                     for bone in rig.bones], axis=1)


def solve_pose(rig: Rig, times_s: np.ndarray, directions: dict[str, np.ndarray],
               tilts: dict[str, np.ndarray] | None = None,
               headings: dict[str, HeadingCurve] | None = None,
               warp: Warp | None = None, hinges: bool = True) -> Pose:
    """The rig posed by the sensors' directions ((n, 3) per sensor name, world frame, unit) and
    optionally their tilt quaternions ((n, 4) scalar-last, limb to world), with per-bone heading
    curves (eq. 17) and then a warp of the bone directions (eq. 24–25) applied in that order.
    With tilts, a bone below a hinge (`joint = "hinge"`) is turned half round where it leans
    behind its parent (hinge.py; `hinges=False`: every bone as its own tilt has it), and takes
    its parent's heading curve unless it has its own."""
    t = np.asarray(times_s, float)
    n = len(t)
    rig.check_sensors(directions.keys(), "the directions")
    headings = headings or {}
    for name in headings:
        rig.index(name)
    identity = Rotation.identity(n)

    def follow(b: int, placed: list[Rotation]) -> Rotation:
        bone = rig.bones[b]
        base = placed[bone.parent] if bone.unsensed == "parent" and bone.parent >= 0 else identity
        return compose(heading_rotations(t, headings.get(bone.name)), base) if bone.name in headings else base

    first: list[Rotation] = []
    leans: dict[int, Rotation] = {}  # each sensed bone's tilt, after its hinge's half turns
    curves: dict[int, HeadingCurve | None] = {}  # each sensed bone's heading (a hinge's: its parent's)
    for b, bone in enumerate(rig.bones):
        if bone.sensor:
            tilt = Rotation.from_quat(tilts[bone.sensor]) if tilts is not None and bone.sensor in tilts else None
            curve = headings.get(bone.name)
            d = _unit(directions[bone.sensor])
            if bone.joint == "hinge" and hinges and tilt is not None and bone.parent in leans:
                curve = curve or curves[bone.parent]
                half = half_turns(behind_parent(leans[bone.parent], tilt))
                d, tilt = half.apply(d), compose(half, tilt)
            if tilt is not None:
                leans[b] = tilt
            curves[b] = curve
            turn = heading_rotations(t, curve)
            d = turn.apply(d)
            if tilt is not None:
                first.append(twisted_frames(d, bone.rest, compose(turn, tilt)))
            else:
                first.append(aimed_frames(d, bone.rest))
        else:
            first.append(follow(b, first))
    placed = first if warp is None else _warped(rig, t, first, warp)
    rotations = np.stack([r.as_quat() for r in placed], axis=1)
    return Pose(rig=rig, times_s=t, rotations=rotations, root_m=rig.root_positions(t))


def warp_pose(pose: Pose, warp: Warp) -> Pose:
    """The pose with its bone directions warped (eq. 24–25), as solve_pose(..., warp=warp) does:
    e.g. for a pose already resampled to the BVH's frames."""
    rig = pose.rig
    placed = _warped(rig, pose.times_s, [pose.rotation(b) for b in range(len(rig.bones))], warp)
    return Pose(rig=rig, times_s=pose.times_s, rotations=np.stack([r.as_quat() for r in placed], axis=1),
                root_m=pose.root_m)


def _warped(rig: Rig, t: np.ndarray, first: list[Rotation], warp: Warp) -> list[Rotation]:
    """Each bone turned by the smallest rotation onto its warped direction; an unsensed bone that
    follows its parent keeps its rotation relative to the (warped) parent. Bones the warp leaves
    alone, under parents it leaves alone, keep their rotations bit for bit."""
    before = np.stack([r.apply(bone.rest) for r, bone in zip(first, rig.bones)], axis=1)
    after = np.asarray(warp(t, before.copy()), float)
    changed = np.max(np.linalg.norm(after - before, axis=2), axis=0) > WARP_CHANGED_TOL
    placed: list[Rotation] = []
    moved: list[bool] = []
    for b, bone in enumerate(rig.bones):
        base = first[b]
        follows = not bone.sensor and bone.unsensed == "parent" and bone.parent >= 0 and moved[bone.parent]
        if follows:  # first[b] = heading · first[parent]: the same heading on the warped parent
            base = compose(compose(first[b], first[bone.parent].inv()), placed[bone.parent])
        if changed[b]:
            base = compose(swing(base.apply(bone.rest), _unit(after[:, b])), base)
        placed.append(base)
        moved.append(bool(changed[b] or follows))
    return placed


def _unit(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)
