"""Retime to take: keys stay keys. The operator's new action holds what `mocap retime` gives
on the key file the operator wrote; the original action is kept; the time map is an F-curve."""
from __future__ import annotations

import json
import shlex
import subprocess
from pathlib import Path

import bpy
import pytest

from conftest import addon_module, mocap, mocap_path


TOL_S = 1e-6


def _tolerance_s(frame: float, fps: float) -> float:
    """1e-6 s, or where Blender's float32 key frames cannot hold that (past frame 512 at 30 fps
    their spacing is 6.1e-5 frames, 2.0e-6 s), half that spacing."""
    import numpy as np

    return max(TOL_S, float(np.spacing(np.float32(frame))) / 2 / fps)


def _info(take, tmp_path) -> dict:
    mocap("take-info", take, "-o", tmp_path / "info.json")
    return json.loads((tmp_path / "info.json").read_text())


def _keyed_arm(n_keys: int, step: int):
    """Two bones hanging from the right shoulder; the forearm swings (Bézier keys), the upper
    arm sways (linear keys)."""
    data = bpy.data.armatures.new("arm")
    obj = bpy.data.objects.new("arm", data)
    bpy.context.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    up = data.edit_bones.new("upper_arm_r")
    up.head, up.tail = (0, -0.2, 1.4), (0, -0.2, 1.12)
    fo = data.edit_bones.new("forearm_r")
    fo.head, fo.tail, fo.parent, fo.use_connect = (0, -0.2, 1.12), (0, -0.2, 0.86), up, True
    bpy.ops.object.mode_set(mode="OBJECT")
    for b in obj.pose.bones:
        b.rotation_mode = "XYZ"
    for i in range(n_keys):
        f = 1 + i * step
        fo = obj.pose.bones["forearm_r"]
        fo.rotation_euler = (0.0, (-1) ** i * 0.9 + 0.1 * i, 0.0)
        fo.keyframe_insert("rotation_euler", frame=f)
        if i % 2 == 0:
            ua = obj.pose.bones["upper_arm_r"]
            ua.rotation_euler = (0.0, 0.3 * ((i // 2) % 2), 0.0)
            ua.keyframe_insert("rotation_euler", frame=f)
    for fc in _curves(obj.animation_data.action, obj):
        if "upper_arm_r" in fc.data_path:
            for k in fc.keyframe_points:
                k.interpolation = "LINEAR"
    return obj


def _keyed_empty(n_keys: int, step: int):
    obj = bpy.data.objects.new("hand", None)
    bpy.context.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    for i in range(n_keys):
        obj.location = (0.3 * (i % 2), -0.2, 1.0 + 0.25 * ((i // 2) % 2))
        obj.keyframe_insert("location", frame=1 + i * step)
    return obj


def _curves(action, obj):
    return addon_module("fcurves").action_fcurves(action, obj)


def _snapshot(action, obj) -> dict:
    return {(fc.data_path, fc.array_index): [(k.co.x, k.co.y, k.interpolation) for k in fc.keyframe_points]
            for fc in _curves(action, obj)}


@pytest.mark.parametrize("what", ["bone", "object"])
def test_keys_are_what_mocap_retime_gives_on_the_same_key_file(scene, take, tmp_path, what):
    info = _info(take, tmp_path)
    acted = info["bvh_t0_s"] + (info["frames"] - 1) / info["fps"] - info["markers"]["motion_start"]
    step = 12  # frames between keys
    n = int(acted * 0.9 * info["fps"] / step)
    scene.render.fps = info["fps"]
    obj = _keyed_arm(n, step) if what == "bone" else _keyed_empty(n, step)
    s = scene.linein
    s.take_dir, s.sensor = str(take), "forearm_r"
    s.bone = "forearm_r" if what == "bone" else ""
    original = obj.animation_data.action
    before = _snapshot(original, obj)
    assert bpy.ops.linein.retime() == {"FINISHED"}, s.last_error
    new = obj.animation_data.action
    assert new != original and original.name in bpy.data.actions and _snapshot(original, obj) == before

    # the same command on the same key file, by hand
    cmd = shlex.split(s.last_command)
    assert cmd[0] == mocap_path() and cmd[1] == "retime" and cmd[2] == s.last_files
    cmd[cmd.index("-o") + 1] = str(tmp_path / "ref.json")
    subprocess.run(cmd, check=True, capture_output=True)
    ref = json.loads((tmp_path / "ref.json").read_text())["objects"][obj.name]

    after = _snapshot(new, obj)
    moved = 0
    for (path, index), keys in before.items():
        got = after[(path, index)]
        assert len(got) == len(keys)
        assert [(v, i) for _, v, i in got] == [(v, i) for _, v, i in keys]  # values, interpolation
        name = f"{path}[{index}]"
        if name in ref:
            want = [t for t, _ in ref[name]["keys"]]
            times = [info["bvh_t0_s"] + (x - 1) / info["fps"] for x, _, _ in got]
            worst = max(abs(a - b) for a, b in zip(times, want))
            print(f"retime {what} {name}: {len(got)} keys, largest difference to mocap retime {worst:.2e} s")
            assert all(abs(a - b) <= _tolerance_s(x, info["fps"]) for a, b, (x, _, _) in zip(times, want, got))
            moved += 1
        else:  # another bone's channel: untouched
            assert what == "bone" and "forearm_r" not in path and got == keys
    assert moved == (3 if what == "object" else 3)
    # the time map as an F-curve of the new action: increasing, through the retimed keys' times
    tm = next(fc for fc in _curves(new, obj) if fc.data_path == '["linein_time_map"]')
    pts = [(k.co.x, k.co.y) for k in tm.keyframe_points]
    assert all(b[0] > a[0] and b[1] > a[1] for a, b in zip(pts, pts[1:]))
    assert "time map" in s.last_output and not s.last_error


def test_an_object_with_no_action(scene, take):
    obj = bpy.data.objects.new("still", None)
    bpy.context.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    scene.linein.take_dir, scene.linein.sensor = str(take), "s2"
    with pytest.raises(RuntimeError) as e:
        bpy.ops.linein.retime()
    msg = str(e.value).strip()
    assert len(msg.splitlines()) == 1 and "still has no action to retime" in msg


def _multi_sensor_cli() -> bool:
    """`mocap retime ANIM.bvh --take TAKE -o OUT.bvh` with no --object/--sensor (issue 12, item 4)."""
    done = subprocess.run([mocap_path(), "retime", "--help"], capture_output=True, text=True)
    usage = done.stdout.split("\n\n")[0]
    return "[--object" in usage and "[--sensor" in usage


@pytest.mark.skipif(not _multi_sensor_cli(), reason="mocap retime has no multi-sensor BVH path yet (issue 12 item 4)")
def test_whole_armature_to_every_sensor(scene, take, tmp_path):
    """The imported take's own armature, keyed every 6th frame, retimed to the same take."""
    info = _info(take, tmp_path)
    s = scene.linein
    s.take_dir = str(take)
    assert bpy.ops.linein.import_take() == {"FINISHED"}
    arm = bpy.context.active_object
    action = arm.animation_data.action
    for fc in _curves(action, arm):  # thin the per-frame keys to keyframes
        pts = fc.keyframe_points
        for k in reversed(range(len(pts))):
            if k % 6:
                pts.remove(pts[k], fast=True)
        fc.update()
    before = _snapshot(action, arm)
    s.whole_armature = True
    assert bpy.ops.linein.retime() == {"FINISHED"}, s.last_error
    new = arm.animation_data.action
    retime = addon_module("retime")
    map_times, read_time_map = retime.map_times, retime.read_time_map

    out = shlex.split(s.last_command)[-1]
    src, dst = read_time_map(str(Path(out).with_suffix(".timemap.csv")))
    after = _snapshot(new, arm)
    for key, keys in before.items():
        got = after[key]
        assert [(v, i) for _, v, i in got] == [(v, i) for _, v, i in keys]
        want = [map_times(src, dst, (x - 1) / info["fps"]) for x, _, _ in keys]
        times = [info["bvh_t0_s"] + (x - 1) / info["fps"] for x, _, _ in got]
        assert all(abs(a - b) <= _tolerance_s(x, info["fps"]) for a, b, (x, _, _) in zip(times, want, got))


def test_a_known_warp_of_the_takes_own_motion_is_undone(scene, take):
    """The take's own animation, keyed every 3rd frame and put on a wrong timing (a smooth
    warp moving keys up to 0.5 s), retimed to the forearm's sensor: the keys go back near the
    frames the actor performed them on. This checks what the add-on hands to `mocap retime`:
    the sensor's world path in metres, z up, on the right clocks."""
    import math

    s = scene.linein
    s.take_dir = str(take)
    assert bpy.ops.linein.import_take() == {"FINISHED"}
    arm = bpy.context.active_object
    start = next(m.frame for m in scene.timeline_markers if m.name == "motion start")
    first, last = start - 15, scene.frame_end
    length = last - first
    shift = 15.0  # frames, at most (0.5 s at 30 fps)

    def wrong(f):  # monotone: slope 1 + pi*shift/length*cos(...) > 0
        return f + shift * math.sin(math.pi * (f - first) / length)

    truth = {}
    for fc in _curves(arm.animation_data.action, arm):
        pts = fc.keyframe_points
        for k in reversed(range(len(pts))):
            f = pts[k].co.x
            if f < first or f > last or (f - first) % 3:
                pts.remove(pts[k], fast=True)
        for k in pts:
            truth.setdefault(wrong(k.co.x), k.co.x)
            k.co.x = wrong(k.co.x)
            k.handle_left.x = k.handle_right.x = k.co.x
        fc.update()
    s.bone, s.bone_only, s.sensor, s.sensor_along = "forearm_r", False, "forearm_r", 0.6
    s.span_start = arm["linein_t0_s"] + (first - 1 - shift) / arm["linein_fps"]
    assert bpy.ops.linein.retime() == {"FINISHED"}, s.last_error
    fc = next(fc for fc in _curves(arm.animation_data.action, arm) if "forearm_r" in fc.data_path)
    wrong_frames = sorted(truth)
    err = sorted(abs(k.co.x - truth[w]) for k, w in zip(fc.keyframe_points, wrong_frames))
    before = sorted(abs(w - truth[w]) for w in wrong_frames)
    median, p95 = err[len(err) // 2], err[int(0.95 * len(err))]
    print(f"retime known warp: {len(err)} keys, error median {median:.2f} / p95 {p95:.2f} frames "
          f"(put off by median {before[len(before) // 2]:.2f} frames)")
    assert median < 1.5 and p95 < 5, (median, p95, before[len(before) // 2])
