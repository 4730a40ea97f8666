"""Built-in procedural motions on a tiny skeleton, so the demo and tests need no data files.

Each is an ordinary `processing.bvh.Motion` (cm, Y up, the actor facing +Z, 120 fps,
rotations ZXY): it can be written as BVH, and drives the simulator exactly as a
captured file does. Joint names follow the common BVH style (RightArm, RightForeArm...).
Angles are smooth (minimum-jerk ramps and sines), so accelerations are finite.
"""
from __future__ import annotations

import numpy as np

from .bvh import Joint, Motion
from .errors import MocapError

FPS = 120.0
ROT = ("Zrotation", "Xrotation", "Yrotation")
POS = ("Xposition", "Yposition", "Zposition")
HIP_HEIGHT_CM = 95.0

# name, parent, offset (cm; +X is the actor's left, +Y up, +Z forward), end site
SKELETON = [
    ("Hips", None, (0, 0, 0), None),
    ("Spine", "Hips", (0, 12, 0), None),
    ("Chest", "Spine", (0, 20, 0), None),
    ("Neck", "Chest", (0, 20, 0), None),
    ("Head", "Neck", (0, 10, 0), (0, 18, 0)),
    ("RightArm", "Chest", (-18, 16, 0), None),
    ("RightForeArm", "RightArm", (0, -28, 0), None),
    ("RightHand", "RightForeArm", (0, -25, 0), (0, -9, 0)),
    ("LeftArm", "Chest", (18, 16, 0), None),
    ("LeftForeArm", "LeftArm", (0, -28, 0), None),
    ("LeftHand", "LeftForeArm", (0, -25, 0), (0, -9, 0)),
    ("RightUpLeg", "Hips", (-9, -5, 0), None),
    ("RightLeg", "RightUpLeg", (0, -43, 0), None),
    ("RightFoot", "RightLeg", (0, -42, 0), (0, -6, 14)),
    ("LeftUpLeg", "Hips", (9, -5, 0), None),
    ("LeftLeg", "LeftUpLeg", (0, -43, 0), None),
    ("LeftFoot", "LeftLeg", (0, -42, 0), (0, -6, 14)),
]
DEFAULT_BONES = ("RightArm->RightForeArm", "RightForeArm->RightHand", "LeftArm->LeftForeArm",
                 "RightUpLeg->RightLeg", "RightLeg->RightFoot")


def ramp(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """Minimum-jerk step from 0 (t <= t0) to 1 (t >= t1)."""
    u = np.clip((np.asarray(t, float) - t0) / (t1 - t0), 0, 1)
    return np.clip(u ** 3 * (10 - 15 * u + 6 * u ** 2), 0.0, 1.0)  # rounding may overshoot 1


def build(angles_deg: dict[str, np.ndarray], root_cm: np.ndarray) -> Motion:
    """A Motion on SKELETON. angles_deg: joint -> (n, 3) (Z, X, Y) degrees; root_cm: (n, 3)."""
    n = len(root_cm)
    names = [j[0] for j in SKELETON]
    joints, cols = [], []
    for name, parent, offset, end in SKELETON:
        root = parent is None
        joints.append(Joint(name, -1 if root else names.index(parent), np.array(offset, float),
                            POS + ROT if root else ROT, None if end is None else np.array(end, float)))
        if root:
            cols.append(root_cm)
        cols.append(angles_deg.get(name, np.zeros((n, 3))))
    return Motion(joints, 1 / FPS, np.concatenate(cols, axis=1))


def _zxy(z=0.0, x=0.0, y=0.0) -> np.ndarray:
    z, x, y = np.broadcast_arrays(z, x, y)
    return np.stack([z, x, y], axis=1).astype(float)


def arm_wave(duration_s: float = 8.0) -> Motion:
    """The right arm rises sideways above shoulder height, the forearm waves at 1.2 Hz, then it drops."""
    t = np.arange(int(duration_s * FPS) + 1) / FPS
    up = ramp(t, 0.5, 2.0) - ramp(t, duration_s - 2.0, duration_s - 0.5)
    wave = np.sin(2 * np.pi * 1.2 * (t - 2.0)) * ramp(t, 2.0, 2.6) * (1 - ramp(t, duration_s - 2.6, duration_s - 2.0))
    # Right side is -X: abduction is a negative Z rotation; the bent elbow then waves about Z.
    angles = {"RightArm": _zxy(z=-120 * up), "RightForeArm": _zxy(z=-40 * up + 30 * wave)}
    root = np.tile([0.0, HIP_HEIGHT_CM, 0.0], (len(t), 1))
    return build(angles, root)


def reach(duration_s: float = 7.0) -> Motion:
    """Both arms reach forward to shoulder height, then up overhead, then back down."""
    t = np.arange(int(duration_s * FPS) + 1) / FPS
    fwd = ramp(t, 0.5, 2.0)
    over = ramp(t, 2.8, 4.0)
    down = ramp(t, duration_s - 2.2, duration_s - 0.4)
    flex = (-90 * fwd - 70 * over) * (1 - down)  # negative X rotation swings -Y towards +Z (forward)
    elbow = -25 * np.sin(np.pi * fwd) * (1 - down)
    angles = {"RightArm": _zxy(x=flex), "LeftArm": _zxy(x=flex),
              "RightForeArm": _zxy(x=elbow), "LeftForeArm": _zxy(x=elbow),
              "Spine": _zxy(x=-8 * over * (1 - down))}
    root = np.tile([0.0, HIP_HEIGHT_CM, 0.0], (len(t), 1))
    return build(angles, root)


def walk(duration_s: float = 8.0, step_hz: float = 0.9, speed_cm_s: float = 110.0) -> Motion:
    """Start, walk forward (+Z) with alternating leg swing, knee bend and arm swing, stop."""
    t = np.arange(int(duration_s * FPS) + 1) / FPS
    env = ramp(t, 0.5, 1.5) * (1 - ramp(t, duration_s - 1.5, duration_s - 0.5))
    ph = 2 * np.pi * step_hz * t
    hip_r, hip_l = -25 * np.sin(ph) * env, 25 * np.sin(ph) * env  # negative X: thigh forward
    knee_r = 55 * np.clip(np.sin(ph - 1.2), 0, None) ** 2 * env  # positive X: shank backward
    knee_l = 55 * np.clip(np.sin(ph + np.pi - 1.2), 0, None) ** 2 * env
    angles = {"RightUpLeg": _zxy(x=hip_r), "LeftUpLeg": _zxy(x=hip_l),
              "RightLeg": _zxy(x=knee_r), "LeftLeg": _zxy(x=knee_l),
              "RightArm": _zxy(x=-0.6 * hip_r), "LeftArm": _zxy(x=-0.6 * hip_l),
              "RightForeArm": _zxy(x=-10 * env), "LeftForeArm": _zxy(x=-10 * env)}
    fwd = np.cumsum(speed_cm_s * env) / FPS
    bob = 1.5 * np.cos(2 * ph) * env
    root = np.stack([np.zeros_like(t), HIP_HEIGHT_CM + bob, fwd], axis=1)
    return build(angles, root)


MOTIONS = {"arm-wave": arm_wave, "reach": reach, "walk": walk}


def builtin(name: str) -> Motion:
    try:
        return MOTIONS[name]()
    except KeyError:
        raise MocapError(f"no built-in motion {name!r} (have: {', '.join(MOTIONS)})") from None
