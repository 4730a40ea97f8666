"""The knee's side, for the prediction of the shin's dynamics (predict.py).

Each limb's rotation comes from its own tilt with the heading zero (take_signals.py): in
that frame every bone leans towards +x. A thigh and a shin hanging from it then both lean
forward, and a shin leaning further forward than its thigh is a knee bent the wrong way.
Its tilt and so its own readings are right (a turn about the vertical leaves gravity where
it is), but the knee's horizontal motion, which the shin carries, is seen from the wrong
side: on walks it is behind the thigh's line nearly all the time (a simulator walk's shin
points backward 97% of its samples, its estimate never). The shin's prediction then takes
the knee's horizontal motion turned half a turn about the vertical where the other side
would bend the knee backwards or less than KNEE_SURE_DEG forwards.

Measured on the true map (docs/RETIMING.md): the shin's predicted dynamics correlate
+0.34 with the measured ones on the shared walk (-0.13 before), and its residual after the
common vertical acceleration falls 0.90 -> 0.61 g rms (simulator walks 0.87-0.93 ->
0.62-0.72). Pinning the chain at a planted foot instead (the root's acceleration from the
leg, the issue's first idea) made every sensor worse, and even the simulator's TRUE root
acceleration changes nothing once the refinement takes out the common vertical one (the
root's is mostly vertical).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

KNEE_SURE_DEG = 20.0  # a thigh this much further forward than its shin: a bent knee either side, keep the estimate
KNEE_BLEND_DEG = 5.0  # ... blended over this (the flip is continuous in the prediction)
DOWN = -0.5  # a leg bone's rest direction points down at least this much (z of the unit rest vector)


@dataclass(frozen=True)
class SensedLeg:
    """A thigh and a shin, both sensed, hanging from a still hip (the root's, or unsensed)."""
    thigh: int  # sensor index (0-based)
    shin: int
    thigh_m: float  # the thigh's length: the knee is the hip plus it along the thigh


def sensed_leg(rig) -> SensedLeg | None:
    """The rig's first sensed leg: a sensed bone pointing down at rest under a sensed bone
    pointing down whose own parents carry no sensor; None when the rig has none."""
    bones = rig.bones
    for shin in bones:
        if not shin.sensor or shin.parent < 0 or shin.rest[2] > DOWN:
            continue
        thigh = bones[shin.parent]
        if not thigh.sensor or thigh.rest[2] > DOWN:
            continue
        b, still = thigh.parent, True
        while b >= 0:
            still &= not bones[b].sensor
            b = bones[b].parent
        if still:
            return SensedLeg(int(thigh.sensor[1:]) - 1, int(shin.sensor[1:]) - 1, float(thigh.length_m))
    return None


def knee_flip(rot: np.ndarray, leg: SensedLeg) -> np.ndarray:
    """(n,) in [0, 1]: how much the knee's horizontal motion is to be turned half a turn for
    the shin, from the limb-to-world rotations (n, 5, 3, 3) (bone = the limb's x)."""
    thigh, shin = rot[:, leg.thigh, :, 0], rot[:, leg.shin, :, 0]
    h = thigh[:, :2] / np.maximum(np.linalg.norm(thigh[:, :2], axis=1, keepdims=True), 1e-9)
    # forward angles from straight down, in the thigh's vertical plane
    a_thigh = np.degrees(np.arctan2(np.einsum("ni,ni->n", thigh[:, :2], h), -thigh[:, 2]))
    a_shin = np.degrees(np.arctan2(np.einsum("ni,ni->n", shin[:, :2], h), -shin[:, 2]))
    return np.clip((a_shin - a_thigh + KNEE_SURE_DEG) / KNEE_BLEND_DEG + 0.5, 0.0, 1.0)
