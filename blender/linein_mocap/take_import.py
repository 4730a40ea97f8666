"""A take in the scene: its BVH as an armature, its sensor curves as animated custom properties
on an empty, markers at pose A, pose B and the motion's start. The take's clock: BVH frame k
(scene frame 1 + k) is at bvh_t0_s + k/fps seconds (`mocap take-info`)."""
from __future__ import annotations

import json
import os
import tempfile

import bpy

from . import fcurves, runner

AXES = {(1, 0, 0): "X", (0, 1, 0): "Y", (0, 0, 1): "Z", (-1, 0, 0): "-X", (0, -1, 0): "-Y", (0, 0, -1): "-Z"}
INFO_FORMAT = "linein-mocap-take-info"
CURVES = (("accel_minus_1g", "|a| - 1 g (g): the retiming's sensor curve"),
          ("elevation_deg", "limb elevation above the horizontal (degrees)"))


def work_dir() -> str:
    """Where the add-on's exchange files go (key files, BVHs, take info), one per session."""
    d = os.path.join(tempfile.gettempdir(), f"linein-mocap-{os.getpid()}")
    os.makedirs(d, exist_ok=True)
    return d


def take_info(mocap: str, take: str, status) -> dict:
    """`mocap take-info TAKE` (processes the take when needed), read back."""
    if not take or not os.path.isdir(take):
        raise runner.MocapFailed(f"{take or '(no take folder)'}: not a take folder (choose the folder "
                                 "holding take.toml and the recording)")
    out = os.path.join(work_dir(), "take-info.json")
    runner.run(mocap, ["take-info", take, "-o", out], status)
    with open(out) as f:
        info = json.load(f)
    if info.get("format") != INFO_FORMAT:
        raise runner.MocapFailed(f"{out}: not a take-info file (is {mocap} the project's mocap?)")
    return info


def import_axes(info: dict) -> tuple[str, str]:
    """The BVH importer's forward/up pair that turns the BVH's axes back into the take's world
    (x facing, y left, z up): Blender's Y is the take's y, Blender's Z its z."""
    w2e = info["world_to_export"]
    col = lambda j: tuple(int(round(w2e[i][j])) for i in range(3))  # noqa: E731
    return AXES[col(1)], AXES[col(2)]


def frame_of(info: dict, t_s: float) -> float:
    return 1.0 + (t_s - info["bvh_t0_s"]) * info["fps"]


def time_of(info: dict, frame: float) -> float:
    return info["bvh_t0_s"] + (frame - 1.0) / info["fps"]


def load_bvh_armature(context, info: dict, name: str):
    """The take's BVH as a new armature (quaternion rotations: the BVH's per-joint Euler orders
    may change between exports, a quaternion never depends on them)."""
    fwd, up = import_axes(info)
    before = set(bpy.data.objects)
    bpy.ops.import_anim.bvh(filepath=info["bvh"], global_scale=1.0 / info["units_per_m"], frame_start=1,
                            rotate_mode="QUATERNION", axis_forward=fwd, axis_up=up,
                            update_scene_fps=False, update_scene_duration=False, use_fps_scale=False)
    arm = next(o for o in bpy.data.objects if o not in before and o.type == "ARMATURE")
    arm.name = name
    action = arm.animation_data.action
    action.name = name
    _continuous_quaternions(action, arm)
    return arm


def _continuous_quaternions(action, obj) -> None:
    """Per bone, flip each quaternion key to the sign nearer the previous one, so Blender's
    per-component interpolation between frames turns the short way."""
    bones: dict[str, list] = {}
    for fc in fcurves.action_fcurves(action, obj):
        if fc.data_path.endswith(".rotation_quaternion"):
            bones.setdefault(fc.data_path, [None] * 4)[fc.array_index] = fc
    for curves in bones.values():
        if None in curves:
            continue
        vals = [[k.co.y for k in fc.keyframe_points] for fc in curves]
        prev = [v[0] for v in vals]
        for i in range(1, len(vals[0])):
            cur = [v[i] for v in vals]
            if sum(a * b for a, b in zip(cur, prev)) < 0:
                cur = [-a for a in cur]
                for c in range(4):
                    curves[c].keyframe_points[i].co.y = cur[c]
            prev = cur
        for fc in curves:
            fc.update()


def add_sensor_curves(context, info: dict, arm):
    """An empty under the armature holding, per sensor, |a| - 1 g and elevation as custom
    properties keyed on every frame (linear): the Graph Editor shows them beside the bones."""
    name = f"{arm.name} sensors"
    empty = bpy.data.objects.new(name, None)
    context.collection.objects.link(empty)
    empty.parent = arm
    empty.empty_display_size = 0.05
    action = bpy.data.actions.new(name)
    empty.animation_data_create().action = action
    n = info["frames"]
    frames = [1.0 + k for k in range(n)]
    for s in info["sensors"]:
        label = f"{s['sensor']} {s['bone']}" if s.get("bone") else s["sensor"]
        for key, what in CURVES:
            prop = f"{s['sensor']}_{key}"
            empty[prop] = 0.0
            empty.id_properties_ui(prop).update(description=f"{label}: {what}")
            fc = fcurves.new_fcurve(action, empty, f'["{prop}"]', 0, label)
            fc.keyframe_points.add(n)
            flat = [v for f, y in zip(frames, s[key]) for v in (f, y)]
            fc.keyframe_points.foreach_set("co", flat)
            fc.keyframe_points.foreach_set("interpolation", [1] * n)  # LINEAR
            fc.update()
    return empty


def add_markers(scene, info: dict, prefix: str = "") -> list:
    m = info["markers"]
    marks = []
    for label, t in (("pose A", (m.get("pose_a") or [None])[0]), ("pose B", (m.get("pose_b") or [None])[0]),
                     ("motion start", m.get("motion_start"))):
        if t is None:
            continue
        name = f"{prefix}{label}"
        old = scene.timeline_markers.get(name)
        if old is not None:
            scene.timeline_markers.remove(old)
        marks.append(scene.timeline_markers.new(name, frame=int(round(frame_of(info, t)))))
    return marks


def remember(obj, info: dict) -> None:
    """What the warp and retime operators need to find the take again."""
    obj["linein_take"] = info["take"]
    obj["linein_fps"] = info["fps"]
    obj["linein_t0_s"] = info["bvh_t0_s"]


def import_take(context, mocap: str, take: str, status):
    info = take_info(mocap, take, status)
    scene = context.scene
    scene.render.fps, scene.render.fps_base = int(info["fps"]), 1.0
    name = os.path.basename(os.path.normpath(info["take"]))
    arm = load_bvh_armature(context, info, name)
    remember(arm, info)
    empty = add_sensor_curves(context, info, arm)
    add_markers(scene, info)
    scene.frame_start, scene.frame_end = 1, info["frames"]
    context.view_layer.objects.active = arm
    return arm, empty, info
