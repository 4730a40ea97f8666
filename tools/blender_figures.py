"""The pictures of docs/BLENDER.md, rendered headless by Blender itself (Workbench) with the
add-on's operators. Run with the Blender venv:

    .venv-blender/bin/python tools/blender_figures.py TAKE/ docs/img

Armatures do not show in a render, so each bone gets a thin cylinder parented to it (a stick
figure that moves with the pose). Writes blender_import.png (the imported take at pose A,
pose B and two moments of the motion) and blender_warp.png (a warped forearm and hand over
the original, grey). A plot of the sensor curves is tools/blender_curves.py (main venv).

The warp pitches the forearm and then the hand up about the world's y axis at one frame."""
import os
import sys
from pathlib import Path

import bpy
from mathutils import Matrix, Quaternion, Vector

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "blender"))
import linein_mocap  # noqa: E402

W, H = 480, 360


def sticks(arm, colour):
    mat = bpy.data.materials.new(f"{arm.name} sticks")
    mat.diffuse_color = colour
    for pb in arm.pose.bones:
        bone = arm.data.bones[pb.name]
        mesh = bpy.data.meshes.new(pb.name)
        import bmesh

        bm = bmesh.new()
        bmesh.ops.create_cone(bm, cap_ends=True, segments=8, radius1=0.015, radius2=0.01, depth=bone.length)
        bmesh.ops.translate(bm, verts=bm.verts, vec=(0, 0, bone.length / 2))
        bmesh.ops.rotate(bm, verts=bm.verts, matrix=Quaternion((1, 0, 0), -1.5708).to_matrix())  # z -> y
        bm.to_mesh(mesh)
        mesh.materials.append(mat)
        ob = bpy.data.objects.new(f"{arm.name}.{pb.name}", mesh)
        bpy.context.collection.objects.link(ob)
        ob.parent, ob.parent_type, ob.parent_bone = arm, "BONE", pb.name
        ob.matrix_parent_inverse.identity()
        ob.location = (0, -bone.length, 0)  # bone parenting starts at the tail


def camera(target, offset):
    sc = bpy.context.scene
    cam = sc.camera
    if cam is None:
        cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
        sc.collection.objects.link(cam)
        sc.camera = cam
    cam.location = Vector(target) + Vector(offset)
    cam.rotation_euler = (Vector(target) - cam.location).to_track_quat("-Z", "Y").to_euler()


def render(path, frame):
    sc = bpy.context.scene
    sc.frame_set(frame)
    sc.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)


def main(take: str, out: str):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    linein_mocap.register()
    sc = bpy.context.scene
    sc.render.engine = "BLENDER_WORKBENCH"
    sc.display.shading.light = "STUDIO"
    sc.display.shading.color_type = "MATERIAL"
    sc.render.resolution_x, sc.render.resolution_y = W, H
    s = sc.linein
    s.mocap_override = str(REPO / ".venv" / "bin" / "mocap")
    s.take_dir = take
    assert bpy.ops.linein.import_take() == {"FINISHED"}, s.last_error
    arm = bpy.context.active_object
    sticks(arm, (0.15, 0.35, 0.8, 1))
    camera((0, 0, 1.0), (2.9, -2.2, 0.5))
    marks = {m.name: m.frame for m in sc.timeline_markers}
    start, end = marks["motion start"], sc.frame_end
    shots = [marks["pose A"] + 5, marks["pose B"] + 5, int(start + 0.3 * (end - start)), int(start + 0.6 * (end - start))]
    for i, f in enumerate(shots):
        render(Path(out) / f"_import_{i}.png", f)
    # warp: the forearm and hand bent at one frame, the original kept beside it in grey
    frame = shots[2]
    sc.frame_set(frame)
    ghost = arm.copy()
    ghost.data = arm.data.copy()
    ghost.animation_data.action = arm.animation_data.action
    ghost.name = "original"
    sc.collection.objects.link(ghost)
    sticks(ghost, (0.6, 0.6, 0.6, 1))
    s.warp_radius = 0.6
    for bone, turn in (("forearm_r", -0.6), ("hand_r", -0.5)):  # pitched up about the world's y
        pb = arm.pose.bones[bone]
        pivot = Matrix.Translation(pb.head)
        pb.matrix = pivot @ Matrix.Rotation(turn, 4, "Y") @ pivot.inverted() @ pb.matrix
        bpy.context.view_layer.update()
        with bpy.context.temp_override(active_pose_bone=pb, active_object=arm):
            assert bpy.ops.linein.warp_add() == {"FINISHED"}, s.last_error
    bpy.context.view_layer.objects.active = arm
    assert bpy.ops.linein.warp_apply() == {"FINISHED"}, s.last_error
    camera((0.25, 0, 1.25), (0.0, -2.2, 0.1))  # the right side: the arm's swing in the picture
    render(Path(out) / "blender_warp.png", frame)
    assert bpy.ops.linein.warp_remove(every=True) == {"FINISHED"}
    print(s.constraints or "no constraints left", "|", s.last_command)


if __name__ == "__main__":
    take, out = sys.argv[1], sys.argv[2]
    os.makedirs(out, exist_ok=True)
    main(os.path.abspath(take), out)
