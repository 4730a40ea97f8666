"""BVH and CSV export (processing/export.py), checked with an independent reader (bvhio)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial.transform import Rotation

from processing.bvh import read_bvh
from processing.errors import InputError
from processing.export import continuous_euler, export_bvh, resample, write_bones_csv, write_positions_csv
from processing.rig import load_rig
from processing.skeleton import bone_starts, solve_pose

TAKES = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "takes"
TRUTHS = sorted(TAKES.glob("board7_take_*.truth.json")) if TAKES.is_dir() else []
needs_data = pytest.mark.skipif(not TRUTHS, reason="../shared/data/takes not present")


def _truth_pose(path):
    """The full-body rig posed by a take's true limb directions (rendered from real motion)."""
    d = json.loads(Path(path).read_text())
    t = np.array(d["time_s"])
    dirs = np.array(d["direction"], dtype=float)
    # The optical reference of a real-IMU take (board7_take_broad) loses the marker now and then.
    seen = np.isfinite(dirs).all(axis=(1, 2))
    t, dirs = t[seen], dirs[seen]
    rig = load_rig("full_body")
    return solve_pose(rig, t, {f"s{i + 1}": dirs[:, i] for i in range(dirs.shape[1])})


@needs_data
@pytest.mark.parametrize("path", TRUTHS, ids=[p.name.split(".")[0] for p in TRUTHS])
def test_bvh_read_by_bvhio_matches_our_chain_every_frame(path, tmp_path):
    bvhio = pytest.importorskip("bvhio")
    glm = pytest.importorskip("glm")
    pose = _truth_pose(path)
    rig = pose.rig
    out = tmp_path / "take.bvh"
    uniform = export_bvh(out, pose, fps=30)
    ours = uniform.joint_positions()  # metres, world frame
    starts = bone_starts(rig, ours)
    m, u = rig.export_axes, rig.units_per_m
    ref = bvhio.readAsHierarchy(str(out))
    joints = {j.Name: j for j, _, _ in ref.layout()}
    # End Sites are not joints in bvhio's hierarchy: a leaf bone's end is its start plus the
    # End Site offset turned by the product of bvhio's own per-joint keyframe rotations.
    raw = {j.Name: j for j, _, _ in bvhio.readAsBvh(str(out)).Root.layout()}
    chain = {}
    for j, _, _ in bvhio.readAsBvh(str(out)).Root.layout():
        for c in j.Children:
            chain[c.Name] = j.Name
    assert len(ref.Keyframes) == len(uniform.times_s)
    worst = 0.0
    lengths = []
    for f in range(len(uniform.times_s)):
        ref.loadPose(f)
        row = []
        for b, bone in enumerate(rig.bones):
            j = joints[bone.name]
            theirs = np.array(j.PositionWorld)
            worst = max(worst, np.abs(theirs - m @ starts[f, b] * u).max())
            if not rig.children(b):
                rot, name = glm.quat(), bone.name
                while name is not None:
                    rot = raw[name].Keyframes[f].Rotation * rot
                    name = chain.get(name)
                end = theirs + np.array(rot * raw[bone.name].EndSite)
                worst = max(worst, np.abs(end - m @ ours[f, 1 + b] * u).max())
                row.append(np.linalg.norm(end - theirs))
            if bone.parent >= 0:
                row.append(np.linalg.norm(theirs - np.array(joints[rig.bones[bone.parent].name].PositionWorld)))
        lengths.append(row)
    assert worst / u < 1e-3  # within 1 mm
    lengths = np.array(lengths)
    np.testing.assert_allclose(lengths, np.tile(lengths[0], (len(lengths), 1)), rtol=1e-5)  # bvhio: float32
    # In double precision (our reader's forward kinematics) the bones keep their length to 1e-6.
    motion = read_bvh(out)
    pos, _ = motion.world_transforms()
    for b, bone in enumerate(rig.bones):
        if bone.parent >= 0:
            seg = np.linalg.norm(pos[:, motion.index(bone.name)] - pos[:, motion.index(rig.bones[bone.parent].name)],
                                 axis=1)
            np.testing.assert_allclose(seg, rig.bones[bone.parent].length_m * u, rtol=1e-6)


@needs_data
@pytest.mark.parametrize("path", TRUTHS, ids=[p.name.split(".")[0] for p in TRUTHS])
def test_bvh_curves_have_no_euler_jumps(path, tmp_path):
    export_bvh(tmp_path / "take.bvh", _truth_pose(path), fps=60)
    motion = read_bvh(tmp_path / "take.bvh")
    cols = [k for k, c in enumerate(c for j in motion.joints for c in j.channels) if c.endswith("rotation")]
    assert np.abs(np.diff(motion.frames[:, cols], axis=0)).max() < 90.0


def _pose(n=100, seed=0, jitter=0.004):
    rng = np.random.default_rng(seed)
    t = np.cumsum(1 / 60 + rng.uniform(-jitter, jitter, n))  # uneven, as the RC clock makes them
    a = np.linspace(0, 2, n)
    d = np.stack([np.cos(a), np.zeros(n), np.sin(a)], axis=1)
    rig = load_rig("arm")
    return solve_pose(rig, t, {"s1": d, "s2": d, "s3": d})


@pytest.mark.parametrize("fps", [24, 25, 30, 60])
def test_resampling_gives_uniform_frames_over_the_capture(fps, tmp_path):
    pose = _pose()
    up = export_bvh(tmp_path / "a.bvh", pose, fps=fps)
    np.testing.assert_allclose(np.diff(up.times_s), 1 / fps, rtol=1e-9)
    assert up.times_s[0] == pose.times_s[0]
    assert -1e-3 / fps <= pose.times_s[-1] - up.times_s[-1] < 1 / fps
    motion = read_bvh(tmp_path / "a.bvh")
    assert motion.frame_time == pytest.approx(1 / fps)
    assert motion.n_frames == len(up.times_s)
    # Resampled directions stay on the captured path (here an arc in the x-z plane).
    np.testing.assert_allclose(up.directions[:, 0, 1], 0, atol=1e-3)


def test_bad_export_rate_is_refused():
    with pytest.raises(InputError, match="export rate must be one of 24, 25, 30, 60 fps, got 50"):
        resample(_pose(), 50)


def test_rest_pose_is_in_the_offsets_y_up(tmp_path):
    pose = _pose()
    export_bvh(tmp_path / "a.bvh", pose, fps=30)
    motion = read_bvh(tmp_path / "a.bvh")
    # arm preset: T-pose to the actor's right (world -y), which is BVH -X; 30 cm upper arm
    np.testing.assert_allclose(motion.joints[motion.index("forearm_r")].offset, [-30, 0, 0], atol=1e-9)
    root = motion.channel(0, "Yposition")
    np.testing.assert_allclose(root, 145.0)  # world z (up) 1.45 m -> BVH Y in cm


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from(["ZXY", "XYZ", "YXZ"]))
def test_continuous_euler_reproduces_rotations_without_jumps(seed, order):
    rng = np.random.default_rng(seed)
    # A random smooth path of rotations, passing wherever it likes (gimbal regions included).
    w = np.cumsum(rng.normal(scale=0.05, size=(300, 3)), axis=0)
    rot = Rotation.from_rotvec(w)
    ang = continuous_euler(rot, order)
    np.testing.assert_allclose((Rotation.from_euler(order, ang, degrees=True) * rot.inv()).magnitude(), 0,
                               atol=1e-6)
    assert np.all(np.abs(np.diff(ang, axis=0)) < 180)


def test_csv_outputs(tmp_path):
    pose = _pose(20)
    write_positions_csv(tmp_path / "p.csv", pose)
    a = np.loadtxt(tmp_path / "p.csv", delimiter=",", skiprows=1)
    header = (tmp_path / "p.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["time_s", "shoulder_r_x", "shoulder_r_y", "shoulder_r_z"]
    np.testing.assert_allclose(a[:, 1:].reshape(20, -1, 3), pose.joint_positions(), atol=2e-6)
    flags = np.zeros((20, 3), bool)
    flags[5, 1] = True
    write_bones_csv(tmp_path / "b.csv", pose, flags)
    header = (tmp_path / "b.csv").read_text().splitlines()[0].split(",")
    b = np.loadtxt(tmp_path / "b.csv", delimiter=",", skiprows=1)
    assert b[5, header.index("forearm_r_flag")] == 1 and b[:, header.index("forearm_r_flag")].sum() == 1
    np.testing.assert_allclose(b[:, header.index("hand_r_dz")], pose.directions[:, 2, 2], atol=1e-6)


def _directions_file(path, n=60, dead_sensor=None):
    from processing.directions import Directions, write_directions
    t = np.arange(n) / 60.0
    a = np.linspace(0, 1, n)
    d = np.zeros((n, 5, 3))
    d[:, :, 0], d[:, :, 2] = np.cos(a)[:, None], np.sin(a)[:, None]
    q = Rotation.from_euler("y", -a[:, None]).as_quat()[:, [3, 0, 1, 2]]  # limb x -> d, scalar first
    quat = np.repeat(q[:, None], 5, axis=1)
    if dead_sensor is not None:
        d[:, dead_sensor] = np.nan
        quat[:, dead_sensor] = np.nan
    write_directions(path, Directions(np.arange(n), t, d, np.zeros((n, 5)), quat, {"dyn_flag_g": 0.05}))


def test_export_command_writes_bvh_and_csvs(tmp_path, capsys):
    from processing.cli import main
    _directions_file(tmp_path / "d.csv")
    rc = main(["export", str(tmp_path / "d.csv"), "--rig", "arm", "-o", str(tmp_path / "a.bvh"), "--fps", "60",
               "--bones", str(tmp_path / "b.csv")])
    assert rc == 0
    m = read_bvh(tmp_path / "a.bvh")
    assert m.frame_time == pytest.approx(1 / 60) and m.n_frames == 60
    assert "a.bvh: 60 frames at 60 fps, 3 bones (rig arm)" in capsys.readouterr().out


@pytest.mark.parametrize("rig_text, message", [
    ('[[bone]]\nname = "a"\nparent = "b"\nlength_m = 0.3\nrest = [1, 0, 0]\n'
     '[[bone]]\nname = "b"\nparent = "a"\nlength_m = 0.3\nrest = [1, 0, 0]\n', "bones form a cycle: a -> b -> a"),
    ('[[bone]]\nname = "a"\nparent = "x"\nlength_m = 0.3\nrest = [1, 0, 0]\n', "bone 'a': unknown parent 'x'"),
    ('[[bone]]\nname = "a"\nlength_m = -1\nrest = [1, 0, 0]\n', "bone 'a': length_m must be a positive number"),
    ('[[bone]]\nname = "a"\nlength_m = 0.3\nrest = [1, 0, 0]\nsensor = "s2"\n',
     "bone 'a' is driven by sensor s2, which the directions does not have (it has s1, s3, s4, s5)"),
])
def test_export_command_bad_rigs_one_line(tmp_path, capsys, rig_text, message):
    from processing.cli import main
    _directions_file(tmp_path / "d.csv", dead_sensor=1)
    (tmp_path / "rig.toml").write_text(rig_text)
    rc = main(["export", str(tmp_path / "d.csv"), "--rig", str(tmp_path / "rig.toml"), "-o", str(tmp_path / "a.bvh")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and message in err and "\n" not in err
    assert not (tmp_path / "a.bvh").exists()


def test_export_command_refuses_a_bad_rate(tmp_path, capsys):
    from processing.cli import main
    _directions_file(tmp_path / "d.csv")
    assert main(["export", str(tmp_path / "d.csv"), "--rig", "arm", "-o", str(tmp_path / "a.bvh"), "--fps", "50"]) == 2
    assert "--fps must be one of 24, 25, 30, 60, got 50" in capsys.readouterr().err


@needs_data
def test_whole_workflow_on_a_shared_take_round_trips_through_bvhio(tmp_path):
    """The shared slow take (real motion, rendered by an independent simulator) through decode,
    calibration, orientation with tilts and export: bvhio agrees with our chain on every frame."""
    bvhio = pytest.importorskip("bvhio")
    from processing.cli import main
    from processing.take import process_take
    assert main(["calibrate-range", str(TAKES / "board7_range.wav"), "-o", str(tmp_path / "board.toml")]) == 0
    take = tmp_path / "take"
    take.mkdir()
    (take / "rec.wav").symlink_to(TAKES / "board7_take_raise_slow.wav")
    (take / "take.toml").write_text('range = "../board.toml"\nrig = "full_body"\n[export]\nfps = 30\n')
    res = process_take(take, progress=None)
    up = resample(res.pose, 30)
    rig = up.rig
    starts = bone_starts(rig, up.joint_positions())
    ref = bvhio.readAsHierarchy(str(take / "out" / "take.bvh"))
    joints = {j.Name: j for j, _, _ in ref.layout()}
    worst = 0.0
    for f in range(len(up.times_s)):
        ref.loadPose(f)
        for b, bone in enumerate(rig.bones):
            p = np.array(joints[bone.name].PositionWorld) / rig.units_per_m
            worst = max(worst, np.abs(p - rig.export_axes @ starts[f, b]).max())
    assert worst < 1e-3
    motion = read_bvh(take / "out" / "take.bvh")
    cols = [k for k, c in enumerate(c for j in motion.joints for c in j.channels) if c.endswith("rotation")]
    assert np.abs(np.diff(motion.frames[:, cols], axis=0)).max() < 90.0


def test_a_keyed_root_is_exported_as_root_translation(tmp_path):
    from processing.rig import parse_rig
    rig = parse_rig({"root": {"name": "hips", "keys": [[0.0, 0, 0, 1.0], [1.0, 2.0, 0, 1.0]]},
                     "bone": [{"name": "a", "length_m": 0.4, "rest": [0, 0, -1], "sensor": "s1"}]})
    t = np.arange(61) / 60
    pose = solve_pose(rig, t, {"s1": np.tile([0.0, 0.0, -1.0], (61, 1))})
    export_bvh(tmp_path / "r.bvh", pose, fps=30)
    m = read_bvh(tmp_path / "r.bvh")
    # world x (facing) is BVH Z; 2 m over 1 s, in centimetres
    np.testing.assert_allclose(m.channel(0, "Zposition"), 200 * np.arange(31) / 30, atol=1e-6)
    np.testing.assert_allclose(m.channel(0, "Yposition"), 100.0)


def _greedy_by_frame(a, b):
    """The branch choice of continuous_euler as a plain loop over frames (the reference)."""
    def d(x, y, i):
        return np.abs(np.angle(np.exp(1j * (y[i + 1] - x[i])))).sum()
    pick, state = [0], 0
    for i in range(len(a) - 1):
        src = (a, b)[state]
        state = 0 if d(src, a, i) <= d(src, b, i) else 1
        pick.append(state)
    return np.array(pick, bool)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("order", ["ZXY", "ZYX", "XZY"])
def test_vectorised_branch_choice_equals_the_frame_loop(seed, order):
    """The middle angle swept through ±90° again and again, with noisy outer angles and a few
    wild frames, so that both Tait-Bryan solutions get chosen and switched many times."""
    rng = np.random.default_rng(seed)
    u = np.linspace(0, 1, 400)
    euler = np.stack([0.4 * np.sin(7 * u + seed), 4 * np.pi * u * (1 + 0.2 * np.sin(13 * u)),
                      0.3 * np.cos(5 * u)], axis=1) + rng.normal(scale=0.05, size=(400, 3))
    euler[rng.integers(0, 400, 8)] = rng.uniform(-np.pi, np.pi, (8, 3))
    rot = Rotation.from_euler(order, euler)
    a = rot.as_euler(order)
    b = np.stack([a[:, 0] + np.pi, np.pi - a[:, 1], a[:, 2] + np.pi], axis=1)
    pick = _greedy_by_frame(a, b)
    assert 0 < pick.sum() < len(pick)
    want = np.degrees(np.unwrap(np.where(pick[:, None], b, a), axis=0))
    assert np.allclose(continuous_euler(rot, order), want, atol=1e-9)
