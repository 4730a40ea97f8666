"""Hinge joints (processing/hinge.py): the knee bends one way in the exported skeleton."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from processing.core.orientation import tilt
from processing.errors import InputError
from processing.heading import HeadingCurve
from processing.rig import parse_rig
from processing.skeleton import solve_pose

TAKES = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "takes"


def _leg(joint="hinge"):
    shin = {"name": "shin", "parent": "thigh", "length_m": 0.42, "rest": [0, 0, -1], "sensor": "s5"}
    if joint:
        shin["joint"] = joint
    return parse_rig({"bone": [{"name": "thigh", "length_m": 0.44, "rest": [0, 0, -1], "sensor": "s4"}, shin]})


def _leg_motion(forward_deg, knee_deg, heading_deg=0.0, lean_deg=0.0, roll_deg=0.0, n=600,
                seconds=4.0, cycle_s=2.0):
    """A thigh swinging between forward_deg (lo, hi) from hanging straight down towards the
    front and a knee bending between knee_deg (lo, hi) about the thigh's own y axis (the foot
    goes back), out of phase, once every cycle_s; the leg turned by heading_deg, leaning
    sideways by lean_deg, both limb frames rolled by roll_deg about their bones."""
    t = np.linspace(0, seconds, n)
    (f0, f1), (k0, k1) = forward_deg, knee_deg
    w = 2 * np.pi / cycle_s
    forward = np.radians(f0 + (f1 - f0) * (0.5 + 0.5 * np.sin(w * t)))
    knee = np.radians(k0 + (k1 - k0) * (0.5 - 0.5 * np.cos(w * t + 1.0)))
    thigh = Rotation.from_euler("z", np.radians(heading_deg)) * Rotation.from_euler("x", np.radians(lean_deg)) * \
        Rotation.from_euler("y", (np.pi / 2 - forward)[:, None])
    shin = thigh * Rotation.from_euler("y", knee[:, None])
    roll = Rotation.from_euler("x", np.radians(roll_deg))
    return t, thigh * roll, shin * roll


def _walking_leg(heading_deg, lean_deg, n=600, roll_deg=0.0):
    """A thigh swinging in front of the hip and a knee bending about the thigh's own y axis (the
    hinge) from straight to 70 degrees, so that the shin crosses the vertical both ways; the
    whole leg turned by `heading_deg` about the vertical and leaning sideways by `lean_deg`;
    both limb frames rolled by `roll_deg` about their bones (the sensors' frames from the
    calibration poses, held with the knee straight, agree with each other, not with the hinge)."""
    t = np.linspace(0, 4, n)
    forward = np.radians(20 + 15 * np.sin(2 * np.pi * t / 2))  # thigh ahead of the vertical
    knee = np.radians(35 - 35 * np.cos(2 * np.pi * t / 2 + 1.0))
    turn = Rotation.from_euler("z", np.radians(heading_deg))
    thigh = turn * Rotation.from_euler("x", np.radians(lean_deg)) * \
        Rotation.from_euler("y", (np.pi / 2 - forward)[:, None])  # limb x from forward to down-and-ahead
    shin = thigh * Rotation.from_euler("y", knee[:, None])  # about the shared hinge axis: the foot goes back
    roll = Rotation.from_euler("x", np.radians(roll_deg))
    return t, thigh * roll, shin * roll


def _captured(r: Rotation):
    """What the orient stage writes: the tilt from the limb-frame gravity, heading zero."""
    d, q = tilt(r.inv().apply([0.0, 0.0, 1.0]))
    return d, q[:, [1, 2, 3, 0]]


def _pose(rig, t, thigh, shin):
    (dt, qt), (ds, qs) = _captured(thigh), _captured(shin)
    return solve_pose(rig, t, {"s4": dt, "s5": ds}, {"s4": qt, "s5": qs})


@settings(max_examples=25, deadline=None)
@given(heading=st.floats(-180, 180), roll=st.floats(-180, 180))
def test_the_shin_stands_where_the_knee_put_it_whatever_the_leg_heading(heading, roll):
    t, thigh, shin = _walking_leg(heading, 0.0, roll_deg=roll)
    got = _pose(_leg(), t, thigh, shin).directions[:, 1]
    # The capture knows no heading: compare in the frame that turns the true thigh's horizontal
    # part onto the facing, as the heading-zero tilt does.
    d_thigh = thigh.apply([1.0, 0, 0])
    back = Rotation.from_euler("z", -np.arctan2(d_thigh[:, 1], d_thigh[:, 0])[:, None])
    np.testing.assert_allclose(got, back.apply(shin.apply([1.0, 0, 0])), atol=1e-9)


@settings(max_examples=15, deadline=None)
@given(heading=st.floats(-180, 180), lean=st.floats(-10, 10))
def test_a_leg_leaning_sideways_turns_its_shin_once_per_crossing_near_it(heading, lean):
    """Leaning sideways, the true shin passes beside the vertical, which a picture without
    heading cannot show: it turns half round once, where it passes closest to the vertical."""
    t, thigh, shin = _walking_leg(heading, lean, roll_deg=37.0)
    got = _pose(_leg(), t, thigh, shin).directions[:, 1]
    d_thigh, d_shin = thigh.apply([1.0, 0, 0]), shin.apply([1.0, 0, 0])
    ahead = np.sign(np.einsum("ij,ij->i", d_thigh[:, :2], d_shin[:, :2]))
    np.testing.assert_allclose(got[:, 2], d_shin[:, 2], atol=1e-9)  # the elevation, everywhere
    inner = slice(60, len(t) - 60)  # away from the ends, where a crossing has no stretch before it
    crossings = np.flatnonzero(np.diff(ahead[inner]))
    turns = np.flatnonzero(np.diff(np.sign(got[inner, 0])))
    assert len(turns) == len(crossings) > 0
    assert np.all(np.abs(turns - crossings) * (t[1] - t[0]) <= 0.2)
    far = np.ones(len(t), bool)
    far[:60], far[-60:] = False, False
    for c in crossings + 60:
        far[max(c - 40, 0):c + 40] = False  # 0.26 s either side
    assert np.all(np.sign(got[far, 0]) == ahead[far])


@settings(max_examples=10, deadline=None)
@given(heading=st.floats(-180, 180))
def test_in_the_plane_of_the_hinge_the_exported_knee_only_flexes(heading):
    pose = _pose(_leg(), *_walking_leg(heading, 0.0))
    rel = (pose.rotation(0).inv() * pose.rotation(1)).as_rotvec()
    assert np.all(np.abs(rel[:, [0, 2]]) < 1e-6)  # about the thigh's y axis only...
    assert np.all(rel[:, 1] > -1e-6)  # ... and one way: the foot goes back


@pytest.mark.parametrize("roll", [0.0, 45.0, 90.0, 150.0])
@pytest.mark.parametrize("pose, forward, knee", [
    ("walking", (5, 35), (0, 70)), ("curling the heel up", (0, 10), (100, 150)),
    ("sitting", (85, 95), (80, 100)), ("squatting", (100, 120), (130, 150)),
    ("kicking high", (95, 110), (0, 20)), ("a low seat, the foot ahead", (60, 70), (30, 50))])
def test_every_pose_of_the_leg_whatever_the_sensors_roll(pose, forward, knee, roll):
    t, thigh, shin = _leg_motion(forward, knee, heading_deg=30.0, roll_deg=roll)
    got = _pose(_leg(), t, thigh, shin).directions[:, 1]
    d_thigh = thigh.apply([1.0, 0, 0])
    back = Rotation.from_euler("z", -np.arctan2(d_thigh[:, 1], d_thigh[:, 0])[:, None])
    want = back.apply(shin.apply([1.0, 0, 0]))
    err = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", got, want), -1, 1)))
    assert np.all(err < 1e-4), f"{pose}: {np.count_nonzero(err >= 1e-4)} frames on the wrong side"


@pytest.mark.parametrize("lean", [7.0, 10.0])
def test_a_fast_stride_at_the_boards_rate_turns_the_shin_at_every_crossing(lean):
    """60 Hz, a stride every 1.1 s, the leg leaning sideways: the shin crosses from in front of
    its knee to behind it twice a stride, 25-45 frames apart, and turns at each crossing."""
    t, thigh, shin = _leg_motion((5, 35), (0, 70), lean_deg=lean, roll_deg=20.0, n=600, seconds=10.0, cycle_s=1.1)
    got = _pose(_leg(), t, thigh, shin).directions[:, 1]
    d_thigh, d_shin = thigh.apply([1.0, 0, 0]), shin.apply([1.0, 0, 0])
    ahead = np.sign(np.einsum("ij,ij->i", d_thigh[:, :2], d_shin[:, :2]))
    inner = slice(30, len(t) - 30)
    crossings = np.flatnonzero(np.diff(ahead[inner]))
    turns = np.flatnonzero(np.diff(np.sign(got[inner, 0])))
    assert len(crossings) >= 14 and len(turns) == len(crossings)
    assert np.all(np.abs(turns - crossings) <= 6)  # 0.1 s


def test_a_shin_standing_near_vertical_does_not_flicker_in_noise():
    """Two minutes standing, the thigh 2 degrees ahead of the hip and the shin 3 behind the
    knee, readings with 0.02 g of noise: near vertical each frame's own roll is noise, so the
    stretch decides once (behind), not frame by frame."""
    n = 7200
    t = np.arange(n) / 60.0
    thigh = Rotation.from_euler("y", np.full((n, 1), np.radians(88.0)))
    shin = Rotation.from_euler("y", np.full((n, 1), np.radians(93.0)))
    rng = np.random.default_rng(3)

    def noisy(r):
        d, q = tilt(r.inv().apply([0.0, 0.0, 1.0]) + rng.normal(0, 0.02, (n, 3)))
        return d, q[:, [1, 2, 3, 0]]

    (dt, qt), (ds, qs) = noisy(thigh), noisy(shin)
    got = solve_pose(_leg(), t, {"s4": dt, "s5": ds}, {"s4": qt, "s5": qs}).directions[:, 1]
    assert np.all(got[:, 0] < 0)  # behind the knee, every frame


def test_a_hinge_takes_its_parents_heading_down_the_chain():
    t, thigh, shin = _walking_leg(0.0, 0.0)
    foot = shin * Rotation.from_euler("y", np.full((len(t), 1), -np.pi / 2))  # the ankle: toes forward
    rig = parse_rig({"bone": [
        {"name": "thigh", "length_m": 0.44, "rest": [0, 0, -1], "sensor": "s4"},
        {"name": "shin", "parent": "thigh", "length_m": 0.42, "rest": [0, 0, -1], "sensor": "s5", "joint": "hinge"},
        {"name": "foot", "parent": "shin", "length_m": 0.15, "rest": [0, 0, -1], "sensor": "s3", "joint": "hinge"}]})
    (dt, qt), (ds, qs), (df, qf) = _captured(thigh), _captured(shin), _captured(foot)
    args = (rig, t, {"s4": dt, "s5": ds, "s3": df}, {"s4": qt, "s5": qs, "s3": qf})
    plain = solve_pose(*args)
    turned = solve_pose(*args, headings={"thigh": HeadingCurve("thigh", [[0.0, 90.0]], "linear")})
    quarter = Rotation.from_euler("z", np.pi / 2)
    np.testing.assert_allclose(turned.directions, quarter.apply(plain.directions.reshape(-1, 3)).reshape(
        plain.directions.shape), atol=1e-9)


def test_without_the_hinge_a_shin_behind_the_knee_is_drawn_in_front_of_it():
    t, thigh, shin = _walking_leg(0.0, 0.0)
    behind = shin.apply([1.0, 0, 0])[:, 0] < -0.05
    assert behind.mean() > 0.3  # the premise: the shin spends a good part of the stride behind
    ball, hinge = _pose(_leg(None), t, thigh, shin), _pose(_leg(), t, thigh, shin)
    assert np.all(ball.directions[behind, 1, 0] > 0.05)
    assert np.all(hinge.directions[behind, 1, 0] < -0.05)
    np.testing.assert_allclose(hinge.directions[:, 1, 2], ball.directions[:, 1, 2], atol=1e-12)  # elevation
    off = solve_pose(_leg(), t, *[{k: v for k, v in zip(("s4", "s5"), pair)}
                                  for pair in zip(_captured(thigh), _captured(shin))], hinges=False)
    np.testing.assert_allclose(off.rotations, ball.rotations, atol=1e-12)


@pytest.mark.parametrize("bones, message", [
    ([{"name": "a", "length_m": 0.3, "rest": [0, 0, -1], "sensor": "s4", "joint": "hinge"}],
     "bone 'a': a hinge joint needs a sensor on the bone and on its parent"),
    ([{"name": "a", "length_m": 0.3, "rest": [0, 0, -1]},
      {"name": "b", "parent": "a", "length_m": 0.3, "rest": [0, 0, -1], "sensor": "s5", "joint": "hinge"}],
     "bone 'b': a hinge joint needs a sensor on the bone and on its parent"),
    ([{"name": "a", "length_m": 0.3, "rest": [0, 0, -1], "joint": "knee"}],
     "bone 'a': joint must be one of ball, hinge, got 'knee'"),
])
def test_a_hinge_the_sensors_cannot_show_is_refused_in_one_line(bones, message):
    with pytest.raises(InputError) as e:
        parse_rig({"bone": bones})
    assert message in str(e.value) and "\n" not in str(e.value)


@pytest.mark.skipif(not (TAKES / "board7_take_walk_natural.wav").exists(), reason="../shared/data not present")
def test_the_shared_walks_shin_leans_behind_the_knee_as_it_truly_does(tmp_path):
    """The walk's true shin is behind its knee in 98 % of the walk; the heading-zero tilt alone
    draws it in front every time (the knee bent backwards)."""
    from processing.cli import main
    from processing.take import process_take

    assert main(["calibrate-range", str(TAKES / "board7_range.wav"), "-o", str(tmp_path / "b.toml")]) == 0
    take = tmp_path / "walk"
    take.mkdir()
    (take / "take.toml").write_text(f'segments = ["{TAKES / "board7_take_walk_natural.wav"}"]\n'
                                    'range = "../b.toml"\nrig = "arm_leg"\n')
    pose = process_take(take).pose
    truth = json.loads((TAKES / "board7_take_walk_natural.truth.json").read_text())
    acted = pose.times_s > truth["motion_start_s"]
    shin = pose.directions[acted, pose.rig.index("shin_r")]
    true_x = np.interp(pose.times_s[acted], truth["time_s"], np.asarray(truth["direction"])[:, 4, 0])
    clear = np.abs(true_x) > 0.1
    assert np.mean(np.sign(shin[clear, 0]) == np.sign(true_x[clear])) >= 0.95
