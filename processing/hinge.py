"""Hinge joints (a knee): which way the bone below the hinge leans (docs/RIG.md, "Hinges").

Gravity shows a limb's tilt, not its heading, and the default tilt (pitch-roll, heading
zero: core/orientation.py) turns every bone's horizontal part towards the facing. A shin
behind its knee, where a walking shin is most of the time, is drawn in front of it and the
knee bends backwards.

The child's tilt leaves two candidates that matter: as it is, or turned half round about the
vertical (same elevation, the other side). The calibration poses are held with the joint
straight, so the two limb frames agree there, and a hinge turns the child's frame about one
axis across the bones: relative to its parent the child never twists about the parent's bone.
So each frame prefers the candidate whose rotation relative to the parent twists less about
the parent's bone (whatever the frames' common roll about the bones, and in any pose).

A half turn moves the child's end by twice its horizontal part, and near the vertical the
tilt's own roll is noise, so the decision changes only where the child is near vertical or
passes closest to it (a leg leaning sideways never is: its shin then crosses beside the
vertical). Between two such moments all frames vote, each by how clearly it prefers; through
a near-vertical run between stretches that disagree the decision changes once, where the
frames' preferences put the change best.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from .core.runs import true_runs

EX = np.array([1.0, 0.0, 0.0])
# The child's horizontal part (unit bone) below which its half turn moves its end less
# than 2 x 0.1 of its length (about 6 degrees of its direction): a turn may start or end there...
FREE_HORIZONTAL = 0.1
# ... or where the horizontal part passes through a minimum at or below this (a leg leaning up
# to about 11 degrees sideways: a jump below 23 degrees) from which it rises by PASS_PROMINENCE
# on both sides before it comes lower (a minimum's prominence, as scipy.signal.find_peaks has it):
# not noise. 0.2, not 0.25: the shared natural walk has noise minima at 0.21 and 0.25.
PASS_HORIZONTAL = 0.2
PASS_PROMINENCE = 0.02
# A stretch away from the vertical shorter than this many frames (0.1 s of the board's ~60 Hz)
# is noise lifting a near-vertical bone over FREE_HORIZONTAL, not a stretch of its own.
MIN_STRETCH_FRAMES = 6


def half_turns(behind: np.ndarray) -> Rotation:
    """Half turns about the world's vertical where `behind`, the identity elsewhere."""
    return Rotation.from_rotvec(np.outer(np.where(behind, np.pi, 0.0), [0.0, 0.0, 1.0]))


def _twist(parent: Rotation, child: Rotation) -> np.ndarray:
    """|angle| of the child's rotation relative to its parent about the parent's bone (x)."""
    q = (parent.inv() * child).as_quat()  # scalar-last
    return 2.0 * np.arctan2(np.abs(q[:, 0]), np.abs(q[:, 3]))


def _split(pref: np.ndarray, before: bool, after: bool) -> tuple[int, float]:
    """Where in a run of frame preferences (> 0: as it is) the decision best changes from
    `before` to `after` (True: turned): the index of the first frame on the `after` side, and
    the preferences that overrules."""
    cost_before = np.concatenate([[0.0], np.cumsum(np.maximum(0.0, pref if before else -pref))])
    cost_after = np.concatenate([np.cumsum(np.maximum(0.0, pref if after else -pref)[::-1])[::-1], [0.0]])
    k = int(np.argmin(cost_before + cost_after))
    return k, float(cost_before[k] + cost_after[k])


def _rises(h: np.ndarray, i: int, step: int) -> bool:
    """Whether h, from frame i going `step` (+1 or -1), rises PASS_PROMINENCE above h[i] before
    it comes below h[i] (looked at in growing chunks: it is usually decided within a few frames)."""
    low, high = h[i], h[i] + PASS_PROMINENCE
    j, chunk = i, 16
    while 0 <= j + step < len(h):
        idx = np.arange(j + step, j + step * (chunk + 1), step)
        idx = idx[(idx >= 0) & (idx < len(h))]
        up, down = h[idx] >= high, h[idx] < low
        if up.any() or down.any():
            return not down.any() or (up.any() and np.argmax(up) < np.argmax(down))
        j, chunk = int(idx[-1]), 2 * chunk
    return False


def _passes(h: np.ndarray) -> np.ndarray:
    """Frames where the horizontal part h passes through a minimum, as the constants above say
    (numpy: scipy.signal's import alone would double the export command's start-up)."""
    if len(h) < 3:
        return np.zeros(0, int)
    i = np.flatnonzero((h[1:-1] < h[:-2]) & (h[1:-1] <= h[2:]) & (h[1:-1] <= PASS_HORIZONTAL)) + 1
    return np.array([k for k in i if _rises(h, k, -1) and _rises(h, k, 1)], int)


def behind_parent(parent: Rotation, child: Rotation) -> np.ndarray:
    """(n,) True where the hinge's child (limb -> world tilts, heading zero) leans the other
    way from its parent, i.e. needs a half turn about the vertical."""
    pref = np.nan_to_num(_twist(parent, half_turns(np.ones(len(child), bool)) * child) - _twist(parent, child))
    d = child.apply(EX)
    h = np.hypot(d[:, 0], d[:, 1])
    free = h < FREE_HORIZONTAL
    free[_passes(h)] = True
    n = len(free)
    for a, b in zip(*true_runs(~free)):
        if b - a < MIN_STRETCH_FRAMES and 0 < a and b < n:
            free[a:b] = True
    if free.all():  # near vertical throughout: one vote
        return np.full(n, pref.sum() < 0)
    stretch = np.cumsum(free) * 2 + ~free  # an id per stretch away from the vertical (free frames: even ids)
    vote = np.bincount(stretch, weights=pref)
    out = vote[stretch] < 0  # each stretch by its frames' vote
    for a, b in zip(*true_runs(free)):  # the near-vertical runs: one change at most
        befores = [out[a - 1]] if a > 0 else [False, True]  # a run at an end of the take may start
        afters = [out[b]] if b < n else [False, True]  # or end either way
        before, after, k, _ = min(((x, y, *_split(pref[a:b], x, y)) for x in befores for y in afters),
                                  key=lambda c: c[3])
        out[a:a + k], out[a + k:b] = before, after
    return out
