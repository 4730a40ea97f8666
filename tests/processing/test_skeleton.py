"""The kinematic chain and bone rotations (processing/skeleton.py, heading.py)."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial.transform import Rotation

from processing.errors import InputError
from processing.heading import HeadingCurve
from processing.rig import load_rig, parse_rig
from processing.skeleton import solve_pose, swing, transported_frames, twisted_frames


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _path(n=200, seed=0):
    """A smooth direction curve that passes through straight up and straight down."""
    t = np.linspace(0, 4, n)
    el = np.pi / 2 * np.sin(np.pi * t / 2) * 1.02  # overshoots the poles slightly
    az = 0.3 * t  # stays away from -x, where the test tilts (smallest rotation from x) are singular
    return t, _unit(np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=1))


def _step_angles(rot: Rotation):
    return (rot[1:] * rot[:-1].inv()).magnitude()


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=6, max_size=6))
def test_swing_takes_a_to_b_by_the_smallest_angle(xs):
    a, b = np.array(xs[:3]), np.array(xs[3:])
    if min(np.linalg.norm(a), np.linalg.norm(b)) < 1e-3:
        return
    a, b = _unit(a), _unit(b)
    r = swing(a, b)
    np.testing.assert_allclose(r.apply(a)[0], b, atol=1e-9)
    assert r.magnitude()[0] == pytest.approx(np.arccos(np.clip(a @ b, -1, 1)), abs=1e-6)


def test_transported_frames_aim_the_rest_direction_and_never_jump():
    t, d = _path()
    rest = np.array([0.0, -1.0, 0.0])
    r = transported_frames(d, rest)
    np.testing.assert_allclose(r.apply(rest), d, atol=1e-9)
    # Each frame turns no more than the direction itself does: no twist jumps at the poles.
    dir_step = np.arccos(np.clip(np.einsum("ij,ij->i", d[1:], d[:-1]), -1, 1))
    assert np.all(_step_angles(r) <= dir_step + 1e-9)


def test_twist_follows_the_tilt_where_gravity_shows_it_and_stays_continuous():
    t, d = _path()
    rest = np.array([1.0, 0.0, 0.0])
    # Tilts: the smallest rotation from x to d, then a slow roll about the bone.
    roll = 0.8 * np.sin(t)
    tilts = Rotation.from_rotvec(roll[:, None] * d) * swing(rest, d)
    r = twisted_frames(d, rest, tilts)
    np.testing.assert_allclose(r.apply(rest), d, atol=1e-9)
    seen = np.abs(d[:, 2]) < np.sin(np.radians(75))
    # Where observable, the rotation is the tilt's (limb y axis agrees).
    np.testing.assert_allclose(r[seen].apply([0, 1, 0]), tilts[seen].apply([0, 1, 0]), atol=1e-6)
    assert _step_angles(r).max() < np.radians(10)


def test_twist_ignores_a_tilt_that_flips_near_the_vertical():
    t, d = _path()
    rest = np.array([1.0, 0.0, 0.0])
    base = swing(rest, d)
    # A tilt whose roll is garbage (flips by 180 degrees) wherever the bone is near vertical.
    garbage = np.where(np.abs(d[:, 2]) > np.sin(np.radians(80)), np.pi * (np.arange(len(t)) % 2), 0.0)
    tilts = Rotation.from_rotvec(garbage[:, None] * d) * base
    r = twisted_frames(d, rest, tilts)
    assert _step_angles(r).max() < np.radians(10)


def _arm_pose(directions, **kw):
    rig = load_rig("arm")
    n = directions.shape[0]
    return rig, solve_pose(rig, np.arange(n) / 60.0, {f"s{i + 1}": directions[:, i] for i in range(3)}, **kw)


def test_chain_is_eq16_and_keeps_bone_lengths():
    rng = np.random.default_rng(1)
    d = _unit(rng.normal(size=(50, 3, 3)))
    rig, pose = _arm_pose(d)
    j = pose.joint_positions()
    np.testing.assert_allclose(j[:, 0], np.tile(rig.root_position_m, (50, 1)))
    expected = rig.root_position_m + np.cumsum([b.length_m * d[:, i] for i, b in enumerate(rig.bones)], axis=0)
    np.testing.assert_allclose(j[:, 1:], np.moveaxis(expected, 0, 1), atol=1e-12)
    np.testing.assert_allclose(pose.directions, d, atol=1e-9)


def test_heading_turns_directions_about_world_z():
    rng = np.random.default_rng(2)
    d = _unit(rng.normal(size=(40, 3, 3)))
    curve = HeadingCurve("forearm_r", np.array([[0.0, 90.0]]))
    _, pose = _arm_pose(d, headings={"forearm_r": curve})
    turned = Rotation.from_euler("z", 90, degrees=True).apply(d[:, 1])
    np.testing.assert_allclose(pose.directions[:, 1], turned, atol=1e-9)
    np.testing.assert_allclose(pose.directions[:, 0], d[:, 0], atol=1e-9)  # other bones untouched
    np.testing.assert_allclose(pose.directions[:, 1, 2], d[:, 1, 2], atol=1e-12)  # elevation kept


@pytest.mark.parametrize("interp", ["linear", "cubic"])
def test_heading_curve_passes_its_keys_and_holds_outside(interp):
    keys = np.array([[1.0, 0.0], [2.0, 30.0], [3.0, -10.0], [4.0, 5.0]])
    c = HeadingCurve("b", keys, interp)
    np.testing.assert_allclose(c.degrees(keys[:, 0]), keys[:, 1], atol=1e-9)
    np.testing.assert_allclose(c.degrees(np.array([0.0, 9.0])), [0.0, 5.0])
    if interp == "linear":
        assert c.degrees(np.array([1.5]))[0] == pytest.approx(15.0)


def test_heading_curve_refuses_bad_keys():
    with pytest.raises(InputError, match="key times must be strictly increasing"):
        HeadingCurve("b", np.array([[1.0, 0.0], [1.0, 3.0]]))
    with pytest.raises(InputError, match="interp must be one of linear, cubic"):
        HeadingCurve("b", np.array([[1.0, 0.0]]), "spline")


def test_unsensed_bones_follow_their_parent_or_stay_at_rest():
    rig = parse_rig({"bone": [
        {"name": "a", "length_m": 0.3, "rest": [1, 0, 0], "sensor": "s1"},
        {"name": "b", "parent": "a", "length_m": 0.2, "rest": [0, 1, 0]},
        {"name": "c", "parent": "a", "length_m": 0.2, "rest": [0, 0, 1], "unsensed": "rest"}]})
    rng = np.random.default_rng(3)
    d = _unit(rng.normal(size=(30, 3)))
    pose = solve_pose(rig, np.arange(30) / 60, {"s1": d})
    local = pose.local_rotations()
    np.testing.assert_allclose(Rotation.from_quat(local[:, 1]).magnitude(), 0, atol=1e-9)
    np.testing.assert_allclose(pose.directions[:, 2], np.tile([0, 0, 1], (30, 1)), atol=1e-12)


def test_a_warp_reaims_its_bone_and_the_bones_that_follow_it():
    rig = parse_rig({"bone": [
        {"name": "a", "length_m": 0.3, "rest": [1, 0, 0], "sensor": "s1"},
        {"name": "b", "parent": "a", "length_m": 0.2, "rest": [1, 0, 0]}]})
    d = np.tile([1.0, 0.0, 0.0], (10, 1))
    target = _unit(np.array([0.0, 1.0, 1.0]))

    def warp(t, dirs):
        dirs[:, 0] = target
        return dirs

    pose = solve_pose(rig, np.arange(10) / 60, {"s1": d}, warp=warp)
    np.testing.assert_allclose(pose.directions[:, 0], np.tile(target, (10, 1)), atol=1e-9)
    np.testing.assert_allclose(pose.directions[:, 1], np.tile(target, (10, 1)), atol=1e-9)


def test_missing_sensor_and_unknown_heading_bone_are_named():
    rig = load_rig("arm")
    d = np.tile([1.0, 0.0, 0.0], (5, 1))
    with pytest.raises(InputError, match="bone 'hand_r' is driven by sensor s3, which the directions"):
        solve_pose(rig, np.arange(5) / 60, {"s1": d, "s2": d})
    with pytest.raises(InputError, match="has no bone 'elbow'"):
        solve_pose(rig, np.arange(5) / 60, {"s1": d, "s2": d, "s3": d},
                   headings={"elbow": HeadingCurve("elbow", np.array([[0.0, 1.0]]))})


def test_rotations_aim_exactly_even_from_nearly_opposite_the_rest():
    rest = np.array([0.0, -1.0, 0.0])
    t = np.linspace(0, 1, 300)
    d = _unit(np.stack([1e-6 + 0.5 * t, np.ones_like(t), 0.3 * t], axis=1))  # starts ~ -rest
    for r in (transported_frames(d, rest),
              twisted_frames(d, rest, swing(np.array([1.0, 0, 0]), d))):
        assert np.abs(r.apply(rest) - d).max() < 1e-12
