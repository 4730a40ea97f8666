"""F-curves of an action across Blender versions (4.2's flat actions, 4.4+'s slotted ones),
and moving keys to new times while keeping their values, interpolation and handle shapes."""
from __future__ import annotations


def _slot(action, obj):
    if obj is not None and obj.animation_data is not None and getattr(obj.animation_data, "action_slot", None):
        return obj.animation_data.action_slot
    slots = getattr(action, "slots", None)
    return slots[0] if slots else None


def action_fcurves(action, obj=None):
    """The F-curves that animate `obj` (or the action's first slot)."""
    if hasattr(action, "layers") and not hasattr(action, "fcurves"):  # 5.0: slotted only
        from bpy_extras import anim_utils

        slot = _slot(action, obj)
        bag = anim_utils.action_get_channelbag_for_slot(action, slot) if slot else None
        return list(bag.fcurves) if bag else []
    return list(action.fcurves)


def new_fcurve(action, obj, data_path: str, index: int = 0, group: str = ""):
    try:
        from bpy_extras import anim_utils

        slot = _slot(action, obj)
        if slot is None:
            slot = action.slots.new(obj.id_type, obj.name)
            obj.animation_data.action_slot = slot
        bag = anim_utils.action_ensure_channelbag_for_slot(action, slot)
        return bag.fcurves.new(data_path, index=index, group_name=group)
    except (ImportError, AttributeError):  # 4.2/4.3: flat actions
        return action.fcurves.new(data_path, index=index, action_group=group)


def channel_name(fc) -> str:
    """The key file's channel name of an F-curve: its data path and array index."""
    return f"{fc.data_path}[{fc.array_index}]"


def key_channel(fc, frame_to_s) -> dict:
    """An F-curve as a key-file channel (processing/retime/keys.py): [time_s, value] keys;
    linear when every segment is, cubic otherwise."""
    pts = fc.keyframe_points
    linear = all(k.interpolation in ("LINEAR", "CONSTANT") for k in pts)
    return {"interpolation": "linear" if linear else "cubic",
            "keys": [[frame_to_s(k.co.x), k.co.y] for k in pts]}


def move_keys(fc, new_frames: list[float]) -> None:
    """Keys to new frames (same order). Values, interpolation and handle types stay; a handle's
    time offset scales with its interval, so each segment's Bézier keeps its shape in
    normalised time (automatic handles are then recomputed by Blender as usual)."""
    pts = fc.keyframe_points
    old = [k.co.x for k in pts]
    if len(old) != len(new_frames):
        raise ValueError(f"{channel_name(fc)}: {len(new_frames)} new times for {len(old)} keys")
    n = len(old)

    def ratio(i, j):  # stretch of the interval between keys i and j
        return (new_frames[j] - new_frames[i]) / (old[j] - old[i]) if 0 <= min(i, j) and max(i, j) < n else None

    for i, k in enumerate(pts):
        left = ratio(i - 1, i) or ratio(i, i + 1) or 1.0
        right = ratio(i, i + 1) or ratio(i - 1, i) or 1.0
        hl, hr = k.handle_left.x - old[i], k.handle_right.x - old[i]
        k.co.x = new_frames[i]
        k.handle_left.x = new_frames[i] + hl * left
        k.handle_right.x = new_frames[i] + hr * right
    fc.update()
