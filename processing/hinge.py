"""Hinge joints (a knee): which way the bone below the hinge leans (docs/RIG.md, "Hinges").

Gravity shows a limb's tilt, not its heading, and the default tilt (pitch-roll, heading
zero: core/orientation.py) turns every bone's horizontal part towards the facing. A shin
behind its knee, where a walking shin is most of the time, is drawn in front of it and the
knee bends backwards.

The calibration poses are held with the joint straight, so the two limb frames agree there,
and bending the hinge turns the child's frame about one axis across both bones. So the
child leans the parent's way where its y axis, seen from above, points the way the parent's
does; where it points the other way the child is turned half round about the vertical, which
keeps its elevation and puts it behind the parent (whatever the frames' common roll about the
bones: the hinge's axis need not be y; tests/processing/test_hinge.py). A half turn moves the child's end by twice its
horizontal part, so the decision may change only where the child is near vertical, or
passes closest to it (a leg leaning sideways never is: its shin then crosses from in front
of the knee to behind it beside the vertical); between two such moments all frames vote,
each by how clearly its axes agree or disagree.
"""
from __future__ import annotations

import numpy as np
from scipy.signal import find_peaks
from scipy.spatial.transform import Rotation

EX, EY = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
# The child's horizontal part (unit bone) below which its half turn moves its end less
# than 2 x 0.1 of its length (about 6 degrees of its direction): a turn may start or end there...
FREE_HORIZONTAL = 0.1
# ... or where the horizontal part passes through a minimum (by at least PASS_PROMINENCE, not
# noise) below this: a leg leaning up to about 14 degrees sideways (a jump below 30 degrees).
PASS_HORIZONTAL = 0.25
PASS_PROMINENCE = 0.02


def behind_parent(parent: Rotation, child: Rotation) -> np.ndarray:
    """(n,) True where the hinge's child (limb -> world tilts, heading zero) leans the other
    way from its parent, i.e. needs a half turn about the vertical."""
    yp = parent.apply(EY)[:, :2]
    yc = child.apply(EY)[:, :2]
    agree = np.nan_to_num(np.einsum("ij,ij->i", yp, yc))
    d = child.apply(EX)
    h = np.hypot(d[:, 0], d[:, 1])
    free = h < FREE_HORIZONTAL
    free[find_peaks(-h, height=-PASS_HORIZONTAL, prominence=PASS_PROMINENCE)[0]] = True
    stretch = np.cumsum(free)  # a new stretch at every frame where the child may turn
    vote = np.bincount(stretch, weights=agree)
    return vote[stretch] < 0


def half_turns(behind: np.ndarray) -> Rotation:
    """Half turns about the world's vertical where `behind`, the identity elsewhere."""
    return Rotation.from_rotvec(np.outer(np.where(behind, np.pi, 0.0), [0.0, 0.0, 1.0]))
