"""Which joints of a BVH skeleton are a rig's limb bones, from the usual naming conventions.

Skeletons name the same joints differently: CMU (`RightShoulder` -> `RightElbow` ->
`RightWrist`, the collar above), Mixamo and MotionBuilder (`RightArm` -> `RightForeArm` ->
`RightHand`, `RightShoulder` being the collar), Unity-style (`UpperArm_R` -> `LowerArm_R` ->
`Hand_R`), Character Creator (`CC_Base_R_Upperarm` -> ...), Blender (`forearm.R`). What
they share is the chain: the hand (or wrist) joint's parent is the elbow, the elbow's parent
the shoulder joint; the foot (or ankle) joint's parent is the knee, the knee's the hip. So
the one joint per limb end is found by name and side, and the bones are read up the
skeleton from there; a name alone ("Shoulder") would mean different joints in different
conventions.

A rig bone is recognised by its own name (`upper_arm_r`, `forearm_l`, `thigh_r`, `shin_r`,
`hand_r`, `foot_r`, or the same words as other conventions spell them).
"""
from __future__ import annotations

import re

import numpy as np

# Words that are never the joint's own name: namespaces and rig prefixes.
_NOISE = {"cc", "base", "mixamorig", "bip", "bip01", "def", "org", "mch", "jnt", "joint", "bn"}
_LEFT, _RIGHT = {"l", "left"}, {"r", "right"}
# A limb's end joint, best name first: the wrist before the hand (CMU has both, its `rhand`
# sits inside the hand), the ankle before the foot.
_ENDS = {"arm": ("wrist", "hand"), "leg": ("ankle", "foot")}
# Rig bone names -> (limb, place): place 0 the bone from the limb's root joint (upper arm,
# thigh), 1 the middle one (forearm, shin), 2 the end's (hand, foot).
_BONES = {
    "upperarm": ("arm", 0), "arm": ("arm", 0), "humerus": ("arm", 0),
    "forearm": ("arm", 1), "lowerarm": ("arm", 1),
    "hand": ("arm", 2),
    "thigh": ("leg", 0), "upperleg": ("leg", 0), "upleg": ("leg", 0), "femur": ("leg", 0),
    "shin": ("leg", 1), "lowerleg": ("leg", 1), "calf": ("leg", 1), "leg": ("leg", 1), "shank": ("leg", 1),
    "foot": ("leg", 2),
}
_MIN_OFFSET = 1e-6  # a joint this close to its parent (file units) adds no direction


def words(name: str) -> tuple[str | None, str]:
    """A joint or bone name -> (side 'l' / 'r' / None, the rest as one lower-case word).

    'CC_Base_R_Forearm' -> ('r', 'forearm'); 'RightForeArm' -> ('r', 'forearm');
    'upper_arm_l' -> ('l', 'upperarm'); 'rhand' -> ('r', 'hand'); 'Spine' -> (None, 'spine').
    """
    spaced = re.sub(r"(?<=[a-z0-9])(?=[A-Z])|(?<=[A-Z])(?=[A-Z][a-z])", " ", name.split(":")[-1])
    tokens = [t for t in re.split(r"[\s_.\-|]+", spaced.lower()) if t and t not in _NOISE]
    side = None
    rest = []
    for t in tokens:
        if t in _LEFT | _RIGHT and side is None:
            side = "l" if t in _LEFT else "r"
        else:
            rest.append(t)
    word = "".join(rest)
    if side is None and len(word) > 1 and word[0] in "lr" and word[1:] in _ENDS["arm"] + _ENDS["leg"]:
        side, word = word[0], word[1:]  # CMU's 'lhand', 'rhand'
    return side, word


def _ancestor_with_offset(motion, i: int) -> int:
    """The parent of joint i, passing over joints that sit on their own child (no direction)."""
    p = motion.joints[i].parent
    while p >= 0 and np.linalg.norm(motion.joints[i].offset) < _MIN_OFFSET:
        i, p = p, motion.joints[p].parent
    return p


def _end_child(motion, i: int) -> int | None:
    """The child a hand or foot joint points to: its only child, else the middle finger or
    the toe (or CMU's hand inside the wrist); None where an End Site or nothing says."""
    kids = motion.children(i)
    if len(kids) == 1:
        return kids[0]
    own = words(motion.joints[i].name)[1]
    # the child's word less the end's own ('RightHandMiddle1' under 'RightHand': 'middle1')
    rest = {k: words(motion.joints[k].name)[1].removeprefix(own) for k in kids}
    for fits in (lambda w: w in ("hand", "toe", "toes", "toebase"), lambda w: w.startswith("mid")):
        hits = [k for k in kids if fits(rest[k])]
        if len(hits) == 1:
            return hits[0]
    return None


def limb_chain(motion, limb: str, side: str) -> list[int] | None:
    """[root joint, middle joint, end joint] of one limb ('arm' / 'leg', side 'l' / 'r'), or None."""
    names = [words(j.name) for j in motion.joints]
    for want in _ENDS[limb]:
        ends = [i for i, (s, w) in enumerate(names) if s == side and w == want]
        if len(ends) == 1:
            mid = _ancestor_with_offset(motion, ends[0])
            root = _ancestor_with_offset(motion, mid) if mid >= 0 else -1
            if root >= 0:
                return [root, mid, ends[0]]
    return None


def guess_bone(motion, rig_bone: str) -> str | None:
    """A BVH bone spec ('A->B', or 'A' for a bone to its End Site) for a rig bone name, or None."""
    side, word = words(rig_bone)
    if side is None or word not in _BONES:
        return None
    limb, place = _BONES[word]
    chain = limb_chain(motion, limb, side)
    if chain is None:
        return None
    name = lambda i: motion.joints[i].name  # noqa: E731
    if place < 2:
        return f"{name(chain[place])}->{name(chain[place + 1])}"
    end = chain[2]
    child = _end_child(motion, end)
    # CMU's 'rhand' sits on the wrist: the hand is the bone from it to the fingers
    while child is not None and np.linalg.norm(motion.joints[child].offset) < _MIN_OFFSET:
        end, child = child, _end_child(motion, child)
    if child is not None:
        return f"{name(end)}->{name(child)}"
    return name(end) if motion.joints[end].end_site is not None else None
