"""Retime an action to a take: its keys exported to the key file format, `mocap retime`, and a
NEW action with the same keys at their new times (the original is kept). The time map is an
F-curve of the new action: the custom property `linein_time_map` holds, at each scene frame,
the original frame shown there.

Clocks: the action's keys are on its own clock, t = (frame - 1)/fps; the retimed keys land on
the take's, whose BVH frame k is scene frame 1 + k (take_import.frame_of), so the new action
lines up with the imported take."""
from __future__ import annotations

import csv
import json
import os

import bpy

from . import fcurves, runner
from .take_import import frame_of, take_info, work_dir

PATH_OBJECT = "sensor_path"  # the key file's object whose world position the sensor rode
TIME_MAP_PROP = "linein_time_map"


class RetimeError(runner.MocapFailed):
    pass


def bone_of(data_path: str) -> str | None:
    if data_path.startswith('pose.bones["'):
        return data_path[len('pose.bones["'):].split('"]', 1)[0]
    return None


def chosen_fcurves(action, obj, bone: str) -> list:
    curves = [fc for fc in fcurves.action_fcurves(action, obj) if len(fc.keyframe_points)]
    if bone:
        curves = [fc for fc in curves if bone_of(fc.data_path) == bone]
        if not curves:
            raise RetimeError(f"{obj.name}: action {action.name!r} has no keys on bone {bone!r}")
    if not curves:
        raise RetimeError(f"{obj.name}: action {action.name!r} has no keys")
    return curves


def sensor_path(context, obj, bone: str, along: float, first: int, last: int) -> list[list[float]]:
    """World position of where the sensor rode, on every frame first..last (Blender's own
    evaluation): the object's origin, or the point `along` (0 head, 1 tail) of the bone."""
    scene = context.scene
    keep = scene.frame_current
    out = []
    try:
        for f in range(first, last + 1):
            scene.frame_set(f)
            m = obj.matrix_world
            if bone:
                pb = obj.pose.bones[bone]
                p = m @ pb.head.lerp(pb.tail, along)
            else:
                p = m.translation
            out.append([p.x, p.y, p.z])
    finally:
        scene.frame_set(keep)
    return out


def frame_to_s(fps: float):
    return lambda frame: (frame - 1.0) / fps


def write_key_file(path: str, context, obj, curves, bone: str, along: float) -> dict:
    fps = context.scene.render.fps / context.scene.render.fps_base
    to_s = frame_to_s(fps)
    first = int(min(fc.keyframe_points[0].co.x for fc in curves))
    last = int(max(fc.keyframe_points[-1].co.x for fc in curves) + 0.999)
    pos = sensor_path(context, obj, bone, along, first, last)
    times = [to_s(f) for f in range(first, last + 1)]
    path_obj = {f"location_{a}": {"interpolation": "cubic", "keys": [[t, p[i]] for t, p in zip(times, pos)]}
                for i, a in enumerate("xyz")}
    doc = {"format": "linein-mocap-keys", "version": 1, "unit_m": context.scene.unit_settings.scale_length,
           "up": "z", "objects": {PATH_OBJECT: path_obj,
                                   obj.name: {fcurves.channel_name(fc): fcurves.key_channel(fc, to_s)
                                              for fc in curves}}}
    with open(path, "w") as f:
        json.dump(doc, f, indent=1)
    return doc


def read_time_map(path: str) -> tuple[list[float], list[float]]:
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        return [float(r["key_time_s"]) for r in rows], [float(r["performance_time_s"]) for r in rows]
    except (OSError, KeyError, ValueError) as e:
        raise RetimeError(f"{path}: no time map from mocap retime ({e})") from None


def map_times(src: list[float], dst: list[float], t: float) -> float:
    """The time map as processing/retime/timemap.py evaluates it: piecewise linear, slope 1
    beyond its ends."""
    import bisect

    if t <= src[0]:
        return dst[0] + (t - src[0])
    if t >= src[-1]:
        return dst[-1] + (t - src[-1])
    i = bisect.bisect_right(src, t)
    a = (t - src[i - 1]) / (src[i] - src[i - 1])
    return dst[i - 1] + a * (dst[i] - dst[i - 1])


def new_action(obj, action, suffix: str):
    new = action.copy()
    new.name = f"{action.name} {suffix}"
    action.use_fake_user = True  # the original stays in the file
    slot = obj.animation_data.action_slot if hasattr(obj.animation_data, "action_slot") else None
    obj.animation_data.action = new
    if slot is not None and obj.animation_data.action_slot is None:
        obj.animation_data.action_slot = new.slots[0]
    return new


def add_time_map_curve(obj, action, src_frames, dst_frames) -> None:
    obj[TIME_MAP_PROP] = float(src_frames[0])
    obj.id_properties_ui(TIME_MAP_PROP).update(description="retiming time map: the original frame shown here")
    fc = fcurves.new_fcurve(action, obj, f'["{TIME_MAP_PROP}"]', 0, "time map")
    fc.keyframe_points.add(len(src_frames))
    fc.keyframe_points.foreach_set("co", [v for a, b in zip(dst_frames, src_frames) for v in (a, b)])
    fc.keyframe_points.foreach_set("interpolation", [1] * len(src_frames))  # LINEAR
    fc.update()


def _span(info: dict, settings) -> str:
    t0 = settings.span_start if settings.span_start > 0 else info["markers"]["motion_start"]
    t1 = settings.span_end if settings.span_end > 0 else info["bvh_t0_s"] + (info["frames"] - 1) / info["fps"]
    return f"{t0:.4f}:{t1:.4f}"


def retime_to_sensor(context, mocap: str, obj, settings, status):
    """One object (or one bone's channels) to one sensor of the take. With a bone, the sensor
    rides that bone; `settings.bone_only` moves only its channels, otherwise the whole action."""
    action = obj.animation_data.action if obj.animation_data else None
    if action is None:
        raise RetimeError(f"{obj.name} has no action to retime (key it first)")
    bone = settings.bone if obj.type == "ARMATURE" else ""
    if bone and bone not in obj.pose.bones:
        raise RetimeError(f"{obj.name} has no bone {bone!r}")
    only = bone if settings.bone_only else ""
    curves = chosen_fcurves(action, obj, only)
    info = take_info(mocap, settings.take_dir, status)
    sensor = settings.sensor or bone
    if not sensor:
        raise RetimeError("choose the take's sensor (s1..s5, or the rig bone it drives)")
    d = work_dir()
    keys_in, keys_out = os.path.join(d, "retime-keys.json"), os.path.join(d, "retimed-keys.json")
    write_key_file(keys_in, context, obj, curves, bone, settings.sensor_along)
    runner.run(mocap, ["retime", keys_in, "--object", PATH_OBJECT, "--take", info["take"], "--sensor", sensor,
                       "--span", _span(info, settings), "-o", keys_out], status)
    with open(keys_out) as f:
        moved = json.load(f)["objects"][obj.name]
    src, dst = read_time_map(os.path.splitext(keys_out)[0] + ".timemap.csv")
    new = new_action(obj, action, f"retimed to {sensor}")
    for fc in chosen_fcurves(new, obj, only):
        fcurves.move_keys(fc, [frame_of(info, t) for t, _ in moved[fcurves.channel_name(fc)]["keys"]])
    fps = context.scene.render.fps / context.scene.render.fps_base  # the action's own clock
    add_time_map_curve(obj, new, [1.0 + s * fps for s in src], [frame_of(info, t) for t in dst])
    settings.last_files = keys_in
    return new


def export_in_take_axes(context, obj, info: dict, path: str, first: int, last: int) -> None:
    """The armature's animation as a BVH in the take's export axes and units (what the take's
    own BVH uses). Blender's exporter writes armature space, so a copy of the armature is
    turned into those axes first (its rest bones turn; poses, relative to them, follow)."""
    from mathutils import Matrix

    keep_active, keep_selected = context.view_layer.objects.active, list(context.selected_objects)
    dup = obj.copy()
    dup.data = obj.data.copy()
    context.collection.objects.link(dup)
    try:
        for o in keep_selected:
            o.select_set(False)
        dup.select_set(True)
        context.view_layer.objects.active = dup
        dup.matrix_world = Matrix(info["world_to_export"]).to_4x4()
        bpy.ops.object.transform_apply(location=False, rotation=True, scale=False)
        bpy.ops.export_anim.bvh(filepath=path, frame_start=first, frame_end=last,
                                global_scale=info["units_per_m"], rotate_mode="NATIVE", root_transform_only=False)
    finally:
        data = dup.data
        bpy.data.objects.remove(dup)
        bpy.data.armatures.remove(data)
        for o in keep_selected:
            o.select_set(True)
        context.view_layer.objects.active = keep_active


def retime_armature(context, mocap: str, obj, settings, status):
    """A whole armature to all of the take's sensors: the armature's animation as a BVH,
    `mocap retime ANIM.bvh --take TAKE -o OUT.bvh` (the rig's bone names pair sensors with
    bones), then its time map applied to every key of the action."""
    action = obj.animation_data.action if obj.animation_data else None
    if action is None:
        raise RetimeError(f"{obj.name} has no action to retime (key it first)")
    curves = chosen_fcurves(action, obj, "")
    info = take_info(mocap, settings.take_dir, status)
    d = work_dir()
    anim, out = os.path.join(d, "retime-anim.bvh"), os.path.join(d, "retimed-anim.bvh")
    first = int(min(fc.keyframe_points[0].co.x for fc in curves))
    last = int(max(fc.keyframe_points[-1].co.x for fc in curves) + 0.999)
    export_in_take_axes(context, obj, info, anim, first, last)
    up = "xyz"[[abs(round(r[2])) for r in info["world_to_export"]].index(1)]
    runner.run(mocap, ["retime", anim, "--take", info["take"], "--unit-m", f"{1 / info['units_per_m']:g}",
                       "--up", up, "-o", out], status)
    src, dst = read_time_map(os.path.splitext(out)[0] + ".timemap.csv")
    fps = context.scene.render.fps / context.scene.render.fps_base  # the action's own clock
    new = new_action(obj, action, "retimed to the take")
    for fc in chosen_fcurves(new, obj, ""):
        # the BVH's frame 0 is the scene's `first`
        fcurves.move_keys(fc, [frame_of(info, map_times(src, dst, (k.co.x - first) / fps))
                               for k in fc.keyframe_points])
    add_time_map_curve(obj, new, [first + s * fps for s in src], [frame_of(info, t) for t in dst])
    settings.last_files = anim
    return new
