"""Import take: the take's BVH as an armature, sensor curves as animated custom properties,
markers; bad input as one line in Blender's report."""
from __future__ import annotations

import json
import subprocess
from pathlib import Path

import bpy
import numpy as np
import pytest
from mathutils import Vector

from conftest import REPO, mocap

HERE = Path(__file__).parent


@pytest.fixture
def imported(scene, take, tmp_path):
    scene.linein.take_dir = str(take)
    assert bpy.ops.linein.import_take() == {"FINISHED"}
    mocap("take-info", take, "-o", tmp_path / "info.json")
    return bpy.context.active_object, json.loads((tmp_path / "info.json").read_text())


def test_joints_agree_with_bvhio_within_1mm(imported, tmp_path):
    arm, info = imported
    frames = list(range(0, info["frames"], 7))
    subprocess.run([str(REPO / ".venv" / "bin" / "python"), str(HERE / "bvhio_joints.py"), info["bvh"],
                    ",".join(map(str, frames)), str(tmp_path / "ref.json")], check=True)
    ref = json.loads((tmp_path / "ref.json").read_text())
    to_world = np.array(info["world_to_export"]).T / info["units_per_m"]  # BVH -> take world, m
    worst = 0.0
    for i, f in enumerate(frames):
        bpy.context.scene.frame_set(1 + f)
        dg = bpy.context.evaluated_depsgraph_get()
        ev = arm.evaluated_get(dg)
        for name, track in ref.items():
            ours = np.array(ev.matrix_world @ ev.pose.bones[name].head)
            worst = max(worst, np.abs(ours - to_world @ np.array(track[i])).max())
    assert set(ref) == {b.name for b in arm.pose.bones}
    print(f"import: worst joint difference to bvhio {worst * 1000:.4f} mm")
    assert worst < 1e-3, f"{worst * 1000:.3f} mm"


def test_sensor_curves_and_markers(imported):
    arm, info = imported
    empty = next(o for o in arm.children if o.type == "EMPTY")
    sc = bpy.context.scene
    for k in (0, info["frames"] // 3, info["frames"] - 1):
        sc.frame_set(1 + k)
        ev = empty.evaluated_get(bpy.context.evaluated_depsgraph_get())
        for s in info["sensors"]:
            assert ev[f"{s['sensor']}_accel_minus_1g"] == pytest.approx(s["accel_minus_1g"][k], abs=1e-6)
            assert ev[f"{s['sensor']}_elevation_deg"] == pytest.approx(s["elevation_deg"][k], abs=1e-4)
    m = info["markers"]
    want = {"pose A": m["pose_a"][0], "pose B": m["pose_b"][0], "motion start": m["motion_start"]}
    got = {mk.name: mk.frame for mk in sc.timeline_markers}
    assert got == {n: round(1 + (t - info["bvh_t0_s"]) * info["fps"]) for n, t in want.items()}
    assert sc.render.fps == info["fps"] and (sc.frame_start, sc.frame_end) == (1, info["frames"])
    assert sc.linein.last_command.split()[1:3] == ["take-info", str(info["take"])] and not sc.linein.last_error


def _one_line_error(op) -> str:
    with pytest.raises(RuntimeError) as e:
        op()
    msg = str(e.value).strip()
    assert len(msg.splitlines()) == 1 and "Traceback" not in msg
    return msg


def test_not_a_take_folder(scene, tmp_path):
    scene.linein.take_dir = str(tmp_path)  # a folder, but no recording in it
    msg = _one_line_error(bpy.ops.linein.import_take)
    assert "mocap take-info: error:" in msg and str(tmp_path) in msg and msg.endswith(scene.linein.last_error)
    scene.linein.take_dir = str(tmp_path / "missing")
    assert "not a take folder" in _one_line_error(bpy.ops.linein.import_take)


def test_a_mocap_path_that_does_not_exist(scene, addon, take):
    scene.linein.take_dir = str(take)
    keep = addon.mocap_path
    addon.mocap_path = "/nowhere/bin/mocap"
    try:
        msg = _one_line_error(bpy.ops.linein.import_take)
    finally:
        addon.mocap_path = keep
    assert "mocap command not found: /nowhere/bin/mocap" in msg and "preferences" in msg
    assert not [o for o in bpy.data.objects if o.type == "ARMATURE"]


PAIR = """
import sys
from pathlib import Path
from processing.motions import builtin
from processing.simulate.pairs import PairSpec, write_pair
d = Path(sys.argv[1])
write_pair(d, builtin("arm-wave"), spec=PairSpec(slow_min=2.0, slow_max=4.0, pause_s=0.0, idle_before_s=1.5,
                                                   idle_after_s=1.0), seed=11, board_seed=9, source="arm-wave")
with open(d / "natural" / "take.toml", "a") as f:
    f.write('\\n[retime]\\nslow = "../slow"\\n')
"""


def test_a_natural_take_with_its_slow_pass_imports_the_retimed_animation(scene, tmp_path):
    """The two-pass workflow's result in Blender: Import take on a natural take that names its
    slow pass brings in out/retimed.bvh on its own clock (it brought in out/take.bvh, the direct
    capture at natural speed, and the retimed animation could not be imported at all)."""
    subprocess.run([str(REPO / ".venv" / "bin" / "python"), "-c", PAIR, str(tmp_path / "pair")], check=True)
    nat = tmp_path / "pair" / "natural"
    scene.linein.take_dir = str(nat)
    assert bpy.ops.linein.import_take() == {"FINISHED"}
    mocap("take-info", nat, "-o", tmp_path / "info.json")
    info = json.loads((tmp_path / "info.json").read_text())
    assert info["animation"] == "retimed" and Path(info["bvh"]) == (nat / "out" / "retimed.bvh").resolve()
    arm = bpy.context.active_object
    lo, hi = arm.animation_data.action.frame_range
    assert (round(lo), round(hi)) == (1, info["frames"])
    assert (scene.frame_start, scene.frame_end) == (1, info["frames"])
    with open(nat / "out" / "retimed.bvh") as f:
        assert f"Frames: {info['frames']}" in f.read()
