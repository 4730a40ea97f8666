"""linein-mocap in Blender: import a take, retime keys to it, warp it (docs/BLENDER.md).

Every computation runs in the project's own `mocap` command (its path in the preferences) on
files this add-on writes and reads; Blender's Python imports nothing of the project."""
from __future__ import annotations

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty, StringProperty

from . import retime, runner, take_import, warp

ADDON = __package__


class LineinPreferences(bpy.types.AddonPreferences):
    bl_idname = ADDON
    mocap_path: StringProperty(name="mocap command", subtype="FILE_PATH", default="mocap",
                               description="the project's mocap command (e.g. REPO/.venv/bin/mocap)")

    def draw(self, context):
        self.layout.prop(self, "mocap_path")


def mocap_path(context) -> str:
    addon = context.preferences.addons.get(ADDON)
    path = addon.preferences.mocap_path if addon is not None else context.scene.linein.mocap_override
    return bpy.path.abspath(path) if path.startswith("//") else path


class LineinSettings(bpy.types.PropertyGroup):
    take_dir: StringProperty(name="Take", subtype="DIR_PATH", description="the take folder (take.toml, WAVs)")
    sensor: StringProperty(name="Sensor", description="s1..s5 or the rig bone it drives (default: the bone)")
    bone: StringProperty(name="Bone", description="the bone the sensor rode (empty: the object itself)")
    bone_only: BoolProperty(name="Only this bone's keys", default=True,
                            description="move only the bone's own channels (off: every key of the action)")
    whole_armature: BoolProperty(name="All sensors", description="retime the whole armature to every sensor "
                                 "of the take (bones named as the take's rig)")
    sensor_along: FloatProperty(name="Sensor along bone", default=0.5, min=0.0, max=1.0,
                                description="where on the bone the sensor was strapped (0 head, 1 tail)")
    span_start: FloatProperty(name="From (s)", default=0.0, min=0.0,
                              description="start of the acted part on the take's clock (0: the motion start marker)")
    span_end: FloatProperty(name="To (s)", default=0.0, min=0.0, description="end of the acted part (0: the take's end)")
    warp_radius: FloatProperty(name="Radius (s)", default=0.5, min=0.0,
                               description="the constraint's reach either side (0: the whole take)")
    warp_mode: EnumProperty(name="Mode", items=[("offset", "Offset", "offset curve (default)"),
                                                ("scale", "Scale", "scale curve")], default="offset")
    warp_number: IntProperty(name="Constraint", default=1, min=1, description="as numbered in the list")
    mocap_override: StringProperty(name="mocap", default="mocap",
                                   description="mocap command when the add-on is not enabled in the preferences")
    last_command: StringProperty(name="Ran")
    last_output: StringProperty(name="Said")
    last_error: StringProperty(name="Error")
    last_files: StringProperty(name="Files")
    constraints: StringProperty(name="Constraints", description="the take's warp constraints, one a line")


def _fail(op, e: Exception):
    """A failed command says its own line; anything else (a file that cannot be written, a
    malformed answer) its type and first line, so the report is one line either way."""
    text = (str(e).strip().splitlines() or [""])[0]
    if not isinstance(e, runner.MocapFailed):
        text = f"{type(e).__name__}: {text}" if text else type(e).__name__
    op.report({"ERROR"}, text)
    if hasattr(bpy.context.scene, "linein"):
        bpy.context.scene.linein.last_error = text
    return {"CANCELLED"}


class _OneLineOperator:
    """An operator whose `run` returns its report line; any failure is one line (`_fail`)."""

    def execute(self, context):
        try:
            said = self.run(context)
        except Exception as e:  # noqa: BLE001  one line in the report, never a traceback
            return _fail(self, e)
        self.report({"INFO"}, said)
        return {"FINISHED"}


def _refresh_constraints(context, obj) -> None:
    context.scene.linein.constraints = "\n".join(
        _describe(c) for c in warp.list_constraints(mocap_path(context), obj, None))


class LINEIN_OT_import_take(_OneLineOperator, bpy.types.Operator):
    """A take folder as an armature with its animation, sensor curves and markers"""
    bl_idname = "linein.import_take"
    bl_label = "Import take"
    bl_options = {"REGISTER", "UNDO"}

    def run(self, context):
        s = context.scene.linein
        arm, _, info = take_import.import_take(context, mocap_path(context), bpy.path.abspath(s.take_dir), s)
        s.constraints = "\n".join(_describe(c) for c in info["warp"])
        return f"imported {arm.name}: {info['frames']} frames at {info['fps']} fps"


class LINEIN_OT_retime(_OneLineOperator, bpy.types.Operator):
    """The active object's action (or one bone's channels) retimed to the take's sensor, as a new action"""
    bl_idname = "linein.retime"
    bl_label = "Retime to take"
    bl_options = {"REGISTER", "UNDO"}

    def run(self, context):
        s = context.scene.linein
        obj = context.active_object
        if obj is None:
            raise runner.MocapFailed("no active object to retime")
        if s.whole_armature and obj.type == "ARMATURE":
            new = retime.retime_armature(context, mocap_path(context), obj, s, s)
        else:
            new = retime.retime_to_sensor(context, mocap_path(context), obj, s, s)
        return f"{obj.name}: new action {new.name!r}"


def _describe(c: dict) -> str:
    target = f"dir {c['dir']}" if "dir" in c else f"pos {c.get('pos')}"
    reach = f"±{c['radius']:g} s" if c.get("radius") else "whole take"
    return f"{c['bone']} at {c['at']:.3f} s, {target}, {c.get('mode', 'offset')}, {reach}"


def _active_bone(context, obj) -> str:
    pb = context.active_pose_bone
    return pb.name if pb is not None else context.scene.linein.bone


class LINEIN_OT_warp_add(_OneLineOperator, bpy.types.Operator):
    """The active bone's pose at this frame as a warp constraint in the take's edits.toml"""
    bl_idname = "linein.warp_add"
    bl_label = "Add warp constraint"
    bl_options = {"REGISTER"}

    def run(self, context):
        s, obj = context.scene.linein, context.active_object
        bone = _active_bone(context, obj)
        if not bone:
            raise warp.WarpError("choose the bone to constrain (pose mode: the active bone)")
        said = warp.add_constraint(context, mocap_path(context), obj, bone, s, s)
        _refresh_constraints(context, obj)
        return said


class LINEIN_OT_warp_remove(_OneLineOperator, bpy.types.Operator):
    """Remove one warp constraint (its number in the list), or every one"""
    bl_idname = "linein.warp_remove"
    bl_label = "Remove warp constraint"
    bl_options = {"REGISTER"}
    every: BoolProperty(name="Every constraint", default=False)

    def run(self, context):
        s, obj = context.scene.linein, context.active_object
        if self.every:
            said = f"removed {warp.clear_constraints(mocap_path(context), obj, s)} constraint(s)"
        else:
            said = warp.remove_constraint(mocap_path(context), obj, s.warp_number, s)
        _refresh_constraints(context, obj)
        return said


class LINEIN_OT_warp_apply(_OneLineOperator, bpy.types.Operator):
    """Re-process the take with its constraints and bring the result in as a new action"""
    bl_idname = "linein.warp_apply"
    bl_label = "Apply warp"
    bl_options = {"REGISTER", "UNDO"}

    def run(self, context):
        s, obj = context.scene.linein, context.active_object
        warp.take_of(obj)
        action, n = warp.apply_warp(context, mocap_path(context), obj, s)
        return f"{obj.name}: new action {action.name!r} ({n} constraint(s))"


class LINEIN_PT_panel(bpy.types.Panel):
    bl_label = "linein-mocap"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Mocap"

    def draw(self, context):
        s = context.scene.linein
        col = self.layout.column()
        col.prop(s, "take_dir")
        col.operator(LINEIN_OT_import_take.bl_idname)
        box = col.box()
        box.label(text="Retime")
        box.prop(s, "sensor")
        box.prop(s, "bone")
        box.prop(s, "bone_only")
        box.prop(s, "sensor_along")
        row = box.row()
        row.prop(s, "span_start")
        row.prop(s, "span_end")
        box.prop(s, "whole_armature")
        box.operator(LINEIN_OT_retime.bl_idname)
        box = col.box()
        box.label(text="Warp")
        row = box.row()
        row.prop(s, "warp_mode")
        row.prop(s, "warp_radius")
        box.operator(LINEIN_OT_warp_add.bl_idname)
        for i, line in enumerate(filter(None, s.constraints.splitlines()), 1):
            box.label(text=f"{i}: {line}")
        row = box.row()
        row.prop(s, "warp_number")
        row.operator(LINEIN_OT_warp_remove.bl_idname, text="Remove").every = False
        box.operator(LINEIN_OT_warp_remove.bl_idname, text="Remove every constraint").every = True
        box.operator(LINEIN_OT_warp_apply.bl_idname)
        box = col.box()
        box.label(text=f"Ran: {s.last_command or '-'}")
        if s.last_error:
            box.label(text=s.last_error, icon="ERROR")
        elif s.last_output:
            box.label(text=s.last_output, icon="INFO")


CLASSES = (LineinPreferences, LineinSettings, LINEIN_OT_import_take, LINEIN_OT_retime, LINEIN_OT_warp_add,
           LINEIN_OT_warp_remove, LINEIN_OT_warp_apply, LINEIN_PT_panel)


def register():
    for c in CLASSES:
        bpy.utils.register_class(c)
    bpy.types.Scene.linein = PointerProperty(type=LineinSettings)


def unregister():
    del bpy.types.Scene.linein
    for c in reversed(CLASSES):
        bpy.utils.unregister_class(c)
