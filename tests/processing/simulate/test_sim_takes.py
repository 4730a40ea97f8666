"""Motion -> specific force -> takes and range recordings, with their truth."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial.transform import Rotation

from processing.bvh import bvh_to_world, read_bvh
from processing.errors import MocapError
from processing.motions import DEFAULT_BONES, MOTIONS, builtin
from processing.simulate import LineInSettings, Trajectory, make_board, render_range, render_take
from processing.simulate.board import RANGE_G
from processing.simulate.scenes import guess_unit_m, resolve_bone

BVH = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "bvh"
FAST = LineInSettings(fs=44100, adc_oversample=2, hp_corner_hz=(10.0, 10.0))


def still(rot: Rotation, accel=np.zeros(3)) -> Trajectory:
    """Five sensors in one orientation, moving with a constant world acceleration (m/s^2)."""
    t = np.linspace(0, 2, 41)
    pos = 0.5 * np.asarray(accel) * t[:, None] ** 2
    return Trajectory(t, np.tile(rot.as_quat(), (41, 5, 1)), np.repeat(pos[:, None], 5, axis=1))


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10 ** 6))
def test_at_rest_the_up_axis_reads_plus_one_g(seed):
    rng = np.random.default_rng(seed)
    limb, mount = Rotation.random(random_state=rng), Rotation.random(5, random_state=rng)
    f = still(limb).specific_force_g(np.array([0.5, 1.0]), mount)
    for i in range(5):
        sensor = limb * mount[i]
        np.testing.assert_allclose(f[:, i], np.tile(sensor.inv().apply([0, 0, 1]), (2, 1)), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(f, axis=2), 1.0, atol=1e-12)
    up = still(Rotation.identity()).specific_force_g(np.array([1.0]), Rotation.identity(5))
    np.testing.assert_allclose(up[0], np.tile([0, 0, 1.0], (5, 1)), atol=1e-12)


def test_acceleration_adds_to_the_reaction_to_gravity():
    # Accelerating upwards at 1 g: the z axis reads 2 g; forwards at 0.5 g: x reads +0.5 g.
    f = still(Rotation.identity(), [4.903325, 0, 9.80665]).specific_force_g(np.array([1.0]), Rotation.identity(5))
    np.testing.assert_allclose(f[0, 0], [0.5, 0, 2.0], atol=1e-9)
    # Free fall reads nothing.
    f = still(Rotation.identity(), [0, 0, -9.80665]).specific_force_g(np.array([1.0]), Rotation.identity(5))
    np.testing.assert_allclose(f[0, 0], 0.0, atol=1e-9)


def test_board_spread_and_saturation():
    b = make_board(7)
    assert np.all(np.abs(b.zero_v / 1.65 - 1) <= 0.1) and np.all(np.abs(b.sens_v_per_g / 0.66 - 1) <= 0.1)
    assert b.zero_v.std() > 0.01  # really spread
    v = b.volts(np.full((1, 5, 3), 5.0))
    np.testing.assert_allclose(v[0], b.zero_v + RANGE_G * b.sens_v_per_g)
    np.testing.assert_array_equal(make_board(7).zero_v, b.zero_v)


@pytest.fixture(scope="module")
def reach_take():
    return render_take(builtin("reach"), speed=0.5, board_seed=3, settings=FAST)


def test_still_pose_truth_is_as_defined(reach_take):
    tk = reach_take
    t, d = tk.truth.time_s, tk.directions
    a0, a1 = tk.meta["pose_a_s"]
    b0, b1 = tk.meta["pose_b_s"]
    np.testing.assert_allclose(d[(t > a0) & (t < a1)], np.broadcast_to([1.0, 0, 0], d[(t > a0) & (t < a1)].shape), atol=1e-9)
    np.testing.assert_allclose(d[(t > b0) & (t < b1)], np.broadcast_to([0, 0, -1.0], d[(t > b0) & (t < b1)].shape), atol=1e-9)
    # And the values there are what the board outputs with each sensor's mount under gravity.
    b = tk.board
    f_a = np.stack([m.inv().apply([0, 0, 1.0]) for m in b.mount_rotations()])
    f_b = np.stack([(Rotation.from_euler("y", 90, degrees=True) * m).inv().apply([0, 0, 1.0]) for m in b.mount_rotations()])
    for (lo, hi), f in (((a0, a1), f_a), ((b0, b1), f_b)):
        expect = (b.zero_v + b.sens_v_per_g * f.ravel() - b.ref_v) * tk.settings.gain_fs_per_v
        sel = (t > lo) & (t < hi)
        np.testing.assert_allclose(tk.truth.values[sel], np.broadcast_to(expect, tk.truth.values[sel].shape), atol=1e-9)


def test_motion_truth_directions_are_the_bones(reach_take):
    m = builtin("reach")
    pos, _ = m.world_transforms()
    tk = reach_take
    motion_t = (tk.truth.board_time_s - tk.meta["motion_start_s"]) * tk.meta["speed"]
    k = np.flatnonzero((motion_t > 0) & (motion_t < m.duration_s))[::40]
    frame = motion_t[k] * m.fps
    on_frame = np.abs(frame - np.round(frame)) < 1e-9
    for s, spec in enumerate(DEFAULT_BONES):
        a, b = resolve_bone(m, spec)
        i = np.round(frame).astype(int)
        bone = bvh_to_world(pos[i, b] - pos[i, a])
        bone /= np.linalg.norm(bone, axis=1, keepdims=True)
        # Between frames the truth is interpolated: within a degree at quarter speed of a smooth motion.
        cos = np.einsum("ij,ij->i", bone, tk.directions[k, s])
        assert np.all(cos > np.cos(np.radians(2.0))), spec
        if on_frame.any():
            np.testing.assert_allclose(tk.directions[k[on_frame], s], bone[on_frame], atol=1e-6)


def test_take_files_have_the_shared_layout(reach_take, tmp_path):
    paths = reach_take.write(tmp_path, "tk")
    truth = json.loads(paths["truth_json"].read_text())
    for key in ("bones", "pose_a_s", "pose_b_s", "motion_start_s", "time_s", "direction", "speed", "board_seed"):
        assert key in truth
    assert np.array(truth["direction"]).shape == (len(truth["time_s"]), 5, 3)
    assert paths["wav"].stat().st_size > 0 and paths["truth_csv"].exists()


@pytest.mark.parametrize("name", list(MOTIONS))
def test_builtin_motions_stay_mostly_within_the_sensor_range(name):
    tk = render_take(builtin(name), speed=1.0, board_seed=1, settings=FAST)
    b = tk.board
    g = (tk.truth.values / tk.settings.gain_fs_per_v + b.ref_v - b.zero_v) / b.sens_v_per_g
    assert np.abs(g).max() <= RANGE_G + 1e-9
    assert np.mean(np.abs(g) >= RANGE_G - 1e-6) < 0.01  # saturation is rare
    assert np.ptp(g) > 1.5  # and the motion moves the readings


def test_range_recording_holds_each_axis_up_and_down():
    rr = render_range(board_seed=7, settings=FAST)
    b, t, tr = rr.board, rr.truth.time_s, rr.truth
    g = (tr.values / rr.settings.gain_fs_per_v + b.ref_v - b.zero_v) / b.sens_v_per_g
    holds = rr.meta["holds"]
    for s in range(5):
        names = [h[2] for h in holds[f"s{s + 1}"]]
        assert sorted(names) == sorted(["+x", "-x", "+y", "-y", "+z", "-z"])
        for t0, t1, axis in holds[f"s{s + 1}"]:
            sel = (t > t0) & (t < t1)
            expect = np.zeros(3)
            expect["xyz".index(axis[1])] = 1.0 if axis[0] == "+" else -1.0
            np.testing.assert_allclose(g[sel][:, 3 * s:3 * s + 3], np.broadcast_to(expect, (sel.sum(), 3)), atol=1e-6)
    assert np.abs(g).max() > 1.5  # the jerks between holds
    truth = rr.truth_dict()
    assert set(truth) >= {"board_seed", "zero_v", "sens_v_per_g", "ref_v", "gain_fs_per_v"}


@pytest.mark.skipif(not BVH.is_dir(), reason="../shared/data/bvh not present")
def test_a_bvh_file_drives_a_take():
    m = read_bvh(BVH / "cmu_131_02_start_walk_stop.bvh")
    assert guess_unit_m(m) == pytest.approx(0.056444)
    assert guess_unit_m(read_bvh(BVH / "bandai2_raise-up-both-hands_normal_001.bvh")) == 0.01
    bones = ["RightShoulder->RightElbow", "RightElbow->RightWrist", "rhand->RFingers", "RightHip->RightKnee",
             "RightKnee->RightAnkle"]
    short = type(m)(m.joints, m.frame_time, m.frames[:240])
    tk = render_take(short, bones, speed=1.0, settings=FAST, source="cmu")
    assert tk.truth.time_s[-1] > 6.0 + 240 / 120 - 0.1
    assert np.isfinite(tk.truth.values).all()


def test_bad_bones_name_the_problem():
    m = builtin("walk")
    with pytest.raises(MocapError, match=r"no joint named 'RightElbow'"):
        render_take(m, ["RightElbow->RightHand"] + list(DEFAULT_BONES[1:]))
    with pytest.raises(MocapError, match=r"bone 'RightHand->RightArm': 'RightArm' is not below 'RightHand'"):
        render_take(m, ["RightHand->RightArm"] + list(DEFAULT_BONES[1:]))
    with pytest.raises(MocapError, match=r"a take needs 5 bones \(one per sensor\), got 2"):
        render_take(m, list(DEFAULT_BONES[:2]))
    with pytest.raises(MocapError, match=r"bone 'Chest': joint has 3 children; name one as 'Chest->CHILD'"):
        resolve_bone(m, "Chest")
    assert resolve_bone(m, "RightHand") == (m.index("RightHand"), None)
    with pytest.raises(MocapError, match="no built-in motion 'jump'"):
        builtin("jump")


@pytest.mark.parametrize("name", list(MOTIONS))
def test_builtin_motions_are_bvh(name, tmp_path):
    from processing.bvh import write_bvh
    m = builtin(name)
    write_bvh(tmp_path / "m.bvh", m)
    back = read_bvh(tmp_path / "m.bvh")
    assert back.names == m.names and back.fps == 120.0
    np.testing.assert_allclose(back.world_transforms()[0], m.world_transforms()[0], atol=1e-6)
    pos, _ = m.world_transforms()
    feet = pos[:, [m.index("RightFoot"), m.index("LeftFoot")], 1]
    assert feet.min() > 0 and np.ptp(pos[0, :, 1]) > 150  # cm, standing on the floor
