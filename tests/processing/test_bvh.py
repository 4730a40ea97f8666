"""BVH reading, writing and forward kinematics (processing/bvh.py)."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from processing.bvh import Joint, Motion, bvh_to_world, format_bvh, parse_bvh, read_bvh, write_bvh
from processing.errors import MocapError

BVH_DIR = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "bvh"
FILES = sorted(BVH_DIR.glob("*.bvh")) if BVH_DIR.is_dir() else []
needs_data = pytest.mark.skipif(not FILES, reason="../shared/data/bvh not present")


def _ids(paths):
    return [p.stem[:24] for p in paths]


@needs_data
@pytest.mark.parametrize("path", FILES, ids=_ids(FILES))
def test_frame_count_and_rate_are_the_files(path):
    text = path.read_text(errors="replace")
    m = read_bvh(path)
    assert m.n_frames == int(re.search(r"Frames:\s*(\d+)", text).group(1))
    assert m.frame_time == pytest.approx(float(re.search(r"Frame Time:\s*([0-9.eE+-]+)", text).group(1)))
    assert m.frames.shape[1] == sum(len(j.channels) for j in m.joints)
    assert len(m.joints) == text.count("JOINT") + 1


# One file per layout: mixed orders + CRLF (cmu), 6 channels everywhere (bandai),
# Z-up child under a floor root (007_01), root OFFSET + displacement (006_05).
@needs_data
@pytest.mark.parametrize("path", FILES, ids=_ids(FILES))
def test_forward_kinematics_matches_bvhio(path):
    bvhio = pytest.importorskip("bvhio")
    m = read_bvh(path)
    pos, _ = m.world_transforms()
    scale = np.abs(pos).max()
    ref = bvhio.readAsHierarchy(str(path))
    layout = ref.layout()
    for frame in (0, m.n_frames // 2, m.n_frames - 1):
        ref.loadPose(frame)
        theirs = np.array([np.array(j.PositionWorld) for j, _, _ in layout])
        ours = pos[frame, [m.index(j.Name) for j, _, _ in layout]]
        assert np.abs(ours - theirs).max() <= 1e-6 * scale


@needs_data
def test_cmu_file_mixes_rotation_orders():
    m = read_bvh(BVH_DIR / "cmu_131_02_start_walk_stop.bvh")
    orders = {j.rotation_order for j in m.joints}
    assert {"ZXY", "ZYX"} <= orders
    assert m.joints[m.index("RightElbow")].rotation_order == "ZXY"
    assert m.joints[m.index("RightHip")].rotation_order == "ZYX"


@needs_data
def test_position_channels_replace_the_offset_of_non_root_joints():
    m = read_bvh(BVH_DIR / "bandai2_raise-up-both-hands_normal_001.bvh")
    pos, _ = m.world_transforms()
    i = m.index("LowerArm_L")
    j = m.joints[i]
    bone = np.linalg.norm(pos[:, i] - pos[:, j.parent], axis=1)
    local = np.stack([m.channel(i, c) for c in ("Xposition", "Yposition", "Zposition")], axis=1)
    np.testing.assert_allclose(bone, np.linalg.norm(local, axis=1), rtol=1e-9)


@needs_data
def test_root_position_add_keeps_the_rest_height():
    path = BVH_DIR / "cmuiclone_006_05_basketball_forward_dribble.bvh"
    replace, add = read_bvh(path), read_bvh(path, root_position="add")
    p_rep, _ = replace.world_transforms()
    p_add, _ = add.world_transforms()
    np.testing.assert_allclose(p_add - p_rep, np.broadcast_to(replace.joints[0].offset, p_add.shape), atol=1e-9)
    head = replace.index("CC_Base_Head")
    assert p_add[0, head, 1] > 140 > p_rep[0, head, 1]  # cm: a standing head vs one ~1 m low


@needs_data
@pytest.mark.parametrize("path", FILES, ids=_ids(FILES))
def test_write_then_read_gives_the_same_motion(path, tmp_path):
    m = read_bvh(path)
    write_bvh(tmp_path / "x.bvh", m)
    back = read_bvh(tmp_path / "x.bvh")
    assert back.names == m.names
    assert [j.channels for j in back.joints] == [j.channels for j in m.joints]
    assert [j.parent for j in back.joints] == [j.parent for j in m.joints]
    np.testing.assert_allclose(back.frames, m.frames, rtol=1e-6, atol=1e-6)
    assert back.frame_time == m.frame_time
    np.testing.assert_allclose(back.world_transforms()[0], m.world_transforms()[0], atol=1e-6)


@needs_data
@pytest.mark.parametrize("newline", ["\r\n", "\r", "mixed"])
@pytest.mark.parametrize("blank", [" ", "\t", " \t "])
def test_line_endings_and_tabs_do_not_matter(newline, blank):
    text = (BVH_DIR / "bandai2_raise-up-both-hands_normal_001.bvh").read_text()
    lines = [re.sub(r"[ \t]+", blank, line) for line in text.splitlines()]
    if newline == "mixed":
        variant = "".join(line + ("\r\n" if k % 3 else "\n") for k, line in enumerate(lines))
    else:
        variant = newline.join(lines) + newline
    a, b = parse_bvh(text), parse_bvh(variant)
    assert b.names == a.names
    np.testing.assert_array_equal(b.frames, a.frames)


def _elementary(axis: str, deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return {"X": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
            "Y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "Z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


@settings(max_examples=40, deadline=None)
@given(order=st.permutations("XYZ"), angles=st.lists(st.floats(-180, 180), min_size=6, max_size=6))
def test_rotation_is_the_product_in_channel_order(order, angles):
    """Two chained joints, each R = R_first·R_second·R_third in its CHANNELS order."""
    chans = tuple(f"{a}rotation" for a in order)
    joints = [Joint("a", -1, np.zeros(3), chans), Joint("b", 0, np.array([1.0, 2.0, 3.0]), chans,
                                                       end_site=np.array([0.0, 4.0, 0.0]))]
    m = Motion(joints, 0.01, np.array([angles]))
    ra = _elementary(order[0], angles[0]) @ _elementary(order[1], angles[1]) @ _elementary(order[2], angles[2])
    rb = _elementary(order[0], angles[3]) @ _elementary(order[1], angles[4]) @ _elementary(order[2], angles[5])
    pos, _ = m.world_transforms()
    np.testing.assert_allclose(pos[0, 1], ra @ [1.0, 2.0, 3.0], atol=1e-9)
    np.testing.assert_allclose(m.end_positions()[0, 1], ra @ ([1.0, 2.0, 3.0] + rb @ [0.0, 4.0, 0.0]), atol=1e-9)
    assert np.isnan(m.end_positions()[0, 0]).all()


def test_bvh_world_mapping_is_a_proper_rotation():
    up, facing, left = bvh_to_world(np.eye(3)[[1, 2, 0]])
    np.testing.assert_array_equal(up, [0, 0, 1])
    np.testing.assert_array_equal(facing, [1, 0, 0])
    np.testing.assert_array_equal(left, [0, 1, 0])
    np.testing.assert_allclose(bvh_to_world([1.0, 0, 0], facing_deg=90), [1, 0, 0], atol=1e-12)


GOOD = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Knee
  {
    OFFSET 0 -40 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 -40 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
0 90 0 0 0 0 10 0 0
0 90 0 0 0 0 20 0 0
"""


@pytest.mark.parametrize("edit, message", [
    (lambda s: s.replace("HIERARCHY", "HIERARCH"), "not a BVH file"),
    (lambda s: s.replace("MOTION", "MOTON"), "no MOTION section"),
    (lambda s: s.replace("0 90 0 0 0 0 20 0 0\n", ""), "truncated BVH, 'Frames: 2' but 1 data rows"),
    (lambda s: s.replace("10 0 0", "10 0"), "line 19: malformed BVH, 8 values, expected 9"),
    (lambda s: s.replace("10 0 0", "10 x 0"), "line 19: malformed BVH, a channel value is not a number"),
    (lambda s: s.replace("3 Zrotation", "3 Wrotation"), "unknown channel 'Wrotation' on joint 'Knee'"),
    (lambda s: s.replace("OFFSET 0 -40 0\n    CH", "OFFSET 0 -4o 0\n    CH"), "expected a number for OFFSET"),
    (lambda s: s.replace("Frame Time: 0.5", "Frame Time 0.5"), "expected 'Frames: N' and 'Frame Time: SECONDS'"),
    (lambda s: s.replace("Frame Time: 0.5", "Frame Time: 0"), "Frame Time: 0.0"),
    (lambda s: s.replace("  }\n}", "  }\n"), "file ends early"),
])
def test_malformed_files_are_one_line_errors(edit, message):
    parse_bvh(GOOD)
    with pytest.raises(MocapError) as e:
        parse_bvh(edit(GOOD), "x.bvh")
    assert message in str(e.value)
    assert "\n" not in str(e.value) and str(e.value).startswith("x.bvh")


def test_missing_file_and_missing_joint_name_the_thing(tmp_path):
    with pytest.raises(MocapError, match="nope.bvh: no such file"):
        read_bvh(tmp_path / "nope.bvh")
    m = parse_bvh(GOOD)
    with pytest.raises(MocapError, match=r"no joint named 'Elbow' in the BVH skeleton \(joints: Hips, Knee\)"):
        m.index("Elbow")


def test_small_file_kinematics_by_hand():
    m = parse_bvh(GOOD)
    pos, _ = m.world_transforms()
    # Root at y=90, knee 40 below; the knee's 10/20 deg about Z swings the end site.
    np.testing.assert_allclose(pos[:, 1], [[0, 50, 0], [0, 50, 0]])
    a = np.radians([10, 20])
    np.testing.assert_allclose(m.end_positions()[:, 1], np.c_[40 * np.sin(a), 50 - 40 * np.cos(a), 0 * a], atol=1e-12)
    assert m.fps == 2.0 and list(m.times) == [0.0, 0.5]
    assert parse_bvh(format_bvh(m)).frames.tolist() == m.frames.tolist()
