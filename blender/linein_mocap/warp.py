"""Warping an imported take: a posed bone becomes a constraint in the take's edits.toml (through
`mocap warp`), and "Apply" re-processes the take and brings its BVH back as a NEW action on
the same armature. The captured data never changes, so with every constraint removed the
applied action is the original one."""
from __future__ import annotations

import bpy

from . import runner
from .take_import import load_bvh_armature, take_info, time_of


class WarpError(runner.MocapFailed):
    pass


def take_of(obj) -> str:
    take = obj.get("linein_take") if obj is not None else None
    if not take:
        raise WarpError(f"{obj.name if obj else 'nothing'} is not an imported take's armature (Import take first)")
    return take


def bone_direction(obj, bone: str):
    """The posed bone's unit direction (head to tail) in armature space, which the import made
    the take's world frame (x facing, y left, z up)."""
    pb = obj.pose.bones[bone]
    v = pb.tail - pb.head
    return v / v.length


def add_constraint(context, mocap: str, obj, bone: str, settings, status) -> str:
    take = take_of(obj)
    if bone not in obj.pose.bones:
        raise WarpError(f"{obj.name} has no bone {bone!r}")
    context.view_layer.update()
    d = bone_direction(obj, bone)
    frame = context.scene.frame_current
    info = {"bvh_t0_s": obj["linein_t0_s"], "fps": obj["linein_fps"]}
    args = ["warp", take, "--bone", bone]
    if runner.supports(mocap, "warp", "--frame"):
        args += ["--frame", str(frame - 1)]  # the BVH's frame k is scene frame 1 + k
    else:
        args += ["--at", f"{time_of(info, frame):.7f}"]
    args += [f"--dir={d.x:.9f},{d.y:.9f},{d.z:.9f}", "--mode", settings.warp_mode]
    if settings.warp_radius > 0:
        args += ["--radius", f"{settings.warp_radius:g}"]
    return runner.run(mocap, args, status).strip()


def list_constraints(mocap: str, obj, status) -> list[dict]:
    info = take_info(mocap, take_of(obj), status)
    return info["warp"]


def remove_constraint(mocap: str, obj, number: int, status) -> str:
    return runner.run(mocap, ["warp", take_of(obj), "--remove", str(number)], status).strip()


def clear_constraints(mocap: str, obj, status) -> int:
    n = len(list_constraints(mocap, obj, status))
    for _ in range(n):
        remove_constraint(mocap, obj, 1, status)
    return n


def apply_warp(context, mocap: str, obj, status):
    """The take re-processed with its constraints (`mocap take-info` runs the export), its BVH
    imported as a new action assigned to `obj`; the previous action is kept."""
    info = take_info(mocap, take_of(obj), status)
    n = len(info["warp"])
    keep_active = context.view_layer.objects.active
    tmp = load_bvh_armature(context, info, f"{obj.name} warp import")
    action = tmp.animation_data.action
    action.name = f"{obj.name} warped ({n} constraint{'s' * (n != 1)})" if n else f"{obj.name} unwarped"
    tmp.animation_data.action = None
    data = tmp.data
    bpy.data.objects.remove(tmp)
    bpy.data.armatures.remove(data)
    old = obj.animation_data.action
    if old is not None:
        old.use_fake_user = True
    obj.animation_data.action = action
    if hasattr(obj.animation_data, "action_slot") and obj.animation_data.action_slot is None:
        obj.animation_data.action_slot = action.slots[0]
    context.view_layer.objects.active = keep_active
    return action, n
