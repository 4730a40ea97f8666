"""A rig's limb bones found in BVH skeletons of the usual naming conventions (bone_names.py)."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from processing.bone_names import guess_bone, words

SHARED = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
SENSED = ("upper_arm_r", "forearm_r", "upper_arm_l", "thigh_r", "shin_r")  # full_body's sensors


def _bvh(tmp_path, joints) -> Path:
    """A one-frame BVH from (name, parent name, offset) rows, parents first."""
    kids = {}
    for name, parent, _ in joints:
        kids.setdefault(parent, []).append(name)
    off = {name: o for name, _, o in joints}
    lines, channels = [], 0

    def emit(name, depth):
        nonlocal channels
        pad = "  " * depth
        lines.append(f"{pad}{'ROOT' if depth == 0 else 'JOINT'} {name}\n{pad}{{")
        lines.append(f"{pad}  OFFSET {' '.join(map(str, off[name]))}")
        if depth == 0:
            lines.append(f"{pad}  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation")
            channels += 6
        else:
            lines.append(f"{pad}  CHANNELS 3 Zrotation Xrotation Yrotation")
            channels += 3
        for k in kids.get(name, []):
            emit(k, depth + 1)
        if name not in kids:
            lines.append(f"{pad}  End Site\n{pad}  {{\n{pad}    OFFSET 0 -5 0\n{pad}  }}")
        lines.append(f"{pad}}}")

    emit(joints[0][0], 0)
    path = tmp_path / "skel.bvh"
    path.write_text("HIERARCHY\n" + "\n".join(lines) + f"\nMOTION\nFrames: 1\nFrame Time: 0.0333333\n"
                    + " ".join(["0"] * channels) + "\n")
    return path


def _mixamo_arm(side, sign):
    p = "mixamorig:" + ("Right" if side == "r" else "Left")
    return [(f"{p}Shoulder", "mixamorig:Spine", (sign * 5, 10, 0)),  # Mixamo's collar
            (f"{p}Arm", f"{p}Shoulder", (sign * 12, 0, 0)),
            (f"{p}ForeArm", f"{p}Arm", (sign * 28, 0, 0)),
            (f"{p}ForeArmRoll", f"{p}ForeArm", (sign * 10, 0, 0)),  # a twist leaf, not the chain
            (f"{p}Hand", f"{p}ForeArm", (sign * 26, 0, 0)),
            (f"{p}HandThumb1", f"{p}Hand", (sign * 3, 0, 3)),
            (f"{p}HandMiddle1", f"{p}Hand", (sign * 9, 0, 0))]


@pytest.mark.parametrize("name, expected", [
    ("CC_Base_R_Forearm", ("r", "forearm")), ("RightForeArm", ("r", "forearm")),
    ("mixamorig:LeftHand", ("l", "hand")), ("upper_arm_l", ("l", "upperarm")), ("UpperLeg_R", ("r", "upperleg")),
    ("rhand", ("r", "hand")), ("lowerback", (None, "lowerback")), ("hand.R", ("r", "hand")),
    ("Bip01 L Calf", ("l", "calf")), ("LHipJoint", ("l", "hip")), ("Spine", (None, "spine"))])
def test_a_name_splits_into_its_side_and_its_word(name, expected):
    assert words(name) == expected


@pytest.mark.parametrize("take", ["board7_take_raise_natural", "board7_take_walk_natural"])
def test_the_shared_skeletons_give_the_bones_their_takes_were_rendered_on(take):
    """The truth files name the BVH bones each sensor rode on (the walk's s3 on the right hand)."""
    from processing.bvh import read_bvh
    truth = json.loads((SHARED / "takes" / f"{take}.truth.json").read_text())
    motion = read_bvh(SHARED / "bvh" / truth["source"])
    rig_bones = ("upper_arm_r", "forearm_r", "hand_r" if "walk" in take else "upper_arm_l", "thigh_r", "shin_r")
    # the walk's hand: CMU's 'rhand' sits on the wrist, so the hand is 'rhand->RFingers'
    assert [guess_bone(motion, b) for b in rig_bones] == truth["bones"]


def test_character_creator_names_are_found_past_the_twist_bones():
    from processing.bvh import read_bvh
    motion = read_bvh(SHARED / "bvh" / "cmuiclone_007_01_walk.bvh")
    assert [guess_bone(motion, b) for b in SENSED] == [
        "CC_Base_R_Upperarm->CC_Base_R_Forearm", "CC_Base_R_Forearm->CC_Base_R_Hand",
        "CC_Base_L_Upperarm->CC_Base_L_Forearm", "CC_Base_R_Thigh->CC_Base_R_Calf", "CC_Base_R_Calf->CC_Base_R_Foot"]


def test_mixamo_shoulder_is_the_collar_not_the_upper_arm(tmp_path):
    """CMU's RightShoulder is the upper arm, Mixamo's the collar: read up from the hand, each
    gets its own right."""
    from processing.bvh import read_bvh
    joints = [("mixamorig:Hips", None, (0, 95, 0)), ("mixamorig:Spine", "mixamorig:Hips", (0, 10, 0))]
    joints += _mixamo_arm("r", -1) + _mixamo_arm("l", 1)
    for side, sign in (("Right", -1), ("Left", 1)):
        p = f"mixamorig:{side}"
        joints += [(f"{p}UpLeg", "mixamorig:Hips", (sign * 9, 0, 0)), (f"{p}Leg", f"{p}UpLeg", (0, -44, 0)),
                   (f"{p}Foot", f"{p}Leg", (0, -42, 0)), (f"{p}ToeBase", f"{p}Foot", (0, -5, 12))]
    motion = read_bvh(_bvh(tmp_path, joints))
    assert guess_bone(motion, "upper_arm_r") == "mixamorig:RightArm->mixamorig:RightForeArm"
    assert guess_bone(motion, "forearm_l") == "mixamorig:LeftForeArm->mixamorig:LeftHand"
    assert guess_bone(motion, "hand_r") == "mixamorig:RightHand->mixamorig:RightHandMiddle1"
    assert guess_bone(motion, "shin_r") == "mixamorig:RightLeg->mixamorig:RightFoot"
    assert guess_bone(motion, "foot_l") == "mixamorig:LeftFoot->mixamorig:LeftToeBase"


def test_a_joint_on_top_of_its_parent_is_passed_over(tmp_path):
    """An elbow helper at the elbow's own place adds no direction: the forearm starts above it."""
    from processing.bvh import read_bvh
    joints = [("Hips", None, (0, 95, 0)), ("RightArm", "Hips", (-20, 40, 0)), ("RightForeArm", "RightArm", (-28, 0, 0)),
              ("RightElbowHelper", "RightForeArm", (0, 0, 0)), ("RightHand", "RightElbowHelper", (-26, 0, 0))]
    motion = read_bvh(_bvh(tmp_path, joints))
    assert guess_bone(motion, "forearm_r") == "RightElbowHelper->RightHand"
    assert guess_bone(motion, "upper_arm_r") == "RightArm->RightElbowHelper"


def test_nothing_is_guessed_where_the_names_do_not_say(tmp_path):
    from processing.bvh import read_bvh
    joints = [("Root", None, (0, 95, 0)), ("J1", "Root", (-20, 40, 0)), ("J2", "J1", (-28, 0, 0)),
              ("hand_r", "J2", (-26, 0, 0)), ("DEF-hand.R", "J2", (-26, 0, 0))]  # two right hands
    motion = read_bvh(_bvh(tmp_path, joints))
    assert guess_bone(motion, "forearm_r") is None
    assert guess_bone(motion, "spine") is None and guess_bone(motion, "forearm") is None
