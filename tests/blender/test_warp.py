"""Warp: a posed bone becomes a constraint in the take's edits.toml (through `mocap warp`);
Apply warp brings the re-processed take back as a new action, read back from Blender's own
evaluation (the depsgraph); removing every constraint gives the original back exactly."""
from __future__ import annotations

import shutil
import subprocess

import bpy
import numpy as np
import pytest
from mathutils import Quaternion

from conftest import addon_module, make_take, mocap_path

TOL_RAD = 1e-3
RADIUS_S = 0.4
# (bone, frame as a fraction of the acted part, turn about the bone's local x in radians)
EDITS = (("forearm_r", 0.3, 0.5), ("hand_r", 0.3, -0.4), ("upper_arm_r", 0.7, 0.35))


@pytest.fixture(scope="module")
def steady_take(tmp_path_factory):
    """Exported at 60 fps from a board clocked at exactly 60 Hz: the BVH's frames fall on
    captured frames, where `mocap warp --at` solves its constraints."""
    return make_take(tmp_path_factory.mktemp("steady"), "arm-wave", 60,
                     "--wobble", "0", "--drift", "0", "--jitter", "0")


def _frame_supported() -> bool:
    done = subprocess.run([mocap_path(), "warp", "--help"], capture_output=True, text=True)
    return "--frame" in done.stdout


def _angle(a, b) -> float:
    """In double precision (mathutils' own angle is float32 acos: blind below ~3e-4 rad)."""
    a, b = np.array(a, float), np.array(b, float)
    return float(np.arctan2(np.linalg.norm(np.cross(a, b)), a @ b))


def _evaluated(arm, frame):
    bpy.context.scene.frame_set(frame)
    ev = arm.evaluated_get(bpy.context.evaluated_depsgraph_get())
    return {b.name: (b.head.copy(), b.tail.copy()) for b in ev.pose.bones}


def _warp_and_check(scene, take_src, tmp_path):
    take = tmp_path / "take"
    shutil.copytree(take_src, take, symlinks=True)
    s = scene.linein
    s.take_dir, s.warp_radius, s.warp_mode = str(take), RADIUS_S, "offset"
    assert bpy.ops.linein.import_take() == {"FINISHED"}
    arm = bpy.context.active_object
    original = arm.animation_data.action
    fps = arm["linein_fps"]
    start = next(m.frame for m in scene.timeline_markers if m.name == "motion start")
    acted = scene.frame_end - start
    wanted = []
    for bone, where, turn in EDITS:
        frame = int(start + where * acted)
        scene.frame_set(frame)
        pb = arm.pose.bones[bone]
        pb.rotation_quaternion = pb.rotation_quaternion @ Quaternion((1, 0, 0), turn)
        bpy.context.view_layer.update()
        wanted.append((bone, frame, (pb.tail - pb.head).normalized()))
        s.bone = ""
        arm.data.bones.active = arm.data.bones[bone]
        with bpy.context.temp_override(active_pose_bone=pb, active_object=arm):
            assert bpy.ops.linein.warp_add() == {"FINISHED"}, s.last_error
    assert len(s.constraints.splitlines()) == len(EDITS)
    before = {f: _evaluated(arm, f) for f in range(1, scene.frame_end + 1, 5)}
    assert bpy.ops.linein.warp_apply() == {"FINISHED"}, s.last_error
    warped = arm.animation_data.action
    assert warped != original and original.name in bpy.data.actions
    for bone, frame, d in wanted:
        head, tail = _evaluated(arm, frame)[bone]
        miss = _angle(tail - head, d)
        print(f"warp: {bone} at frame {frame} missed by {miss:.2e} rad")
        assert miss < TOL_RAD, (bone, frame)
    reach = [(f - RADIUS_S * fps - 1, f + RADIUS_S * fps + 1) for _, f, _ in wanted]
    outside = [f for f in before if not any(a <= f <= b for a, b in reach)]
    assert len(outside) > len(before) / 2
    for f in outside:
        now = _evaluated(arm, f)
        for name, (h, t) in before[f].items():
            assert (now[name][0] - h).length < 1e-6 and (now[name][1] - t).length < 1e-6, (f, name)
    # every constraint removed: the original motion, exactly
    assert bpy.ops.linein.warp_remove(every=True) == {"FINISHED"}, s.last_error
    assert s.constraints == ""
    assert bpy.ops.linein.warp_apply() == {"FINISHED"}
    fcurves = addon_module("fcurves")

    def keys(action):
        return {(fc.data_path, fc.array_index): [tuple(k.co) for k in fc.keyframe_points]
                for fc in fcurves.action_fcurves(action, arm)}

    assert keys(arm.animation_data.action) == keys(original)


def test_constraints_met_in_blenders_evaluation(scene, steady_take, tmp_path):
    _warp_and_check(scene, steady_take, tmp_path)


@pytest.mark.skipif(not _frame_supported(), reason="mocap warp solves at captured frames; at a BVH frame "
                    "between them it misses by up to 5e-3 rad until `mocap warp --frame` (issue 14 item 4)")
def test_constraints_met_at_any_export_rate(scene, take, tmp_path):
    _warp_and_check(scene, take, tmp_path)


def test_warp_needs_an_imported_take(scene):
    obj = bpy.data.objects.new("cube", None)
    bpy.context.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    with pytest.raises(RuntimeError) as e:
        bpy.ops.linein.warp_apply()
    msg = str(e.value).strip()
    assert len(msg.splitlines()) == 1 and "not an imported take's armature" in msg
