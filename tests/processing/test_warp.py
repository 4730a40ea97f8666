"""Motion warping (processing/warp.py): constraints met exactly, identity without keys,
C2 curves, bone lengths kept, bad constraints refused."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from processing.errors import MocapError
from processing.rig import parse_rig
from processing.skeleton import bone_starts, chain_positions
from processing.warp import WarpConstraint, apply_warp, parse_constraints, warp_curves

NAMES = ["upper", "forearm", "hand"]
RIG = parse_rig({
    "root": {"position_m": [0.0, -0.2, 1.4]},
    "bone": [{"name": "upper", "length_m": 0.30, "rest": [1, 0, 0]},
             {"name": "forearm", "parent": "upper", "length_m": 0.27, "rest": [1, 0, 0]},
             {"name": "hand", "parent": "forearm", "length_m": 0.09, "rest": [1, 0, 0]}]})
N = 150


def angle(a, b) -> float:
    """Angle between two vectors, accurate near zero (atan2 of |a×b| and a·b)."""
    return float(np.arctan2(np.linalg.norm(np.cross(a, b)), np.dot(a, b)))


def motion(seed: int, n: int = N):
    """Uneven frame times (~100 Hz) and smooth directions: elevation and azimuth as sines."""
    rng = np.random.default_rng(seed)
    times = 0.3 + np.cumsum(0.01 * (1 + 0.1 * rng.uniform(-1, 1, n)))
    p = rng.uniform(-1, 1, (len(NAMES), 6))
    elev = p[:, 0] + 0.6 * p[:, 1] * np.sin(2 * np.pi * (0.3 + abs(p[:, 2])) * times[:, None] + 3 * p[:, 3])
    azim = 2 * p[:, 4] + 0.8 * np.sin(1.7 * times[:, None] + 3 * p[:, 5])
    dirs = np.stack([np.cos(elev) * np.cos(azim), np.cos(elev) * np.sin(azim), np.sin(elev)], axis=-1)
    return times, dirs


unit3 = st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda v: np.linalg.norm(v) > 0.2)
constraint_spec = st.tuples(
    st.integers(0, len(NAMES) - 1),             # bone
    st.integers(0, N - 1),                      # frame
    st.floats(-0.4, 0.4),                       # time jitter, in frames
    unit3,                                      # direction, or position offset from the bone's start
    st.booleans(),                              # position constraint?
    st.sampled_from(["offset", "scale"]),
    st.one_of(st.none(), st.floats(0.02, 1.2)),  # radius (s)
)
specs = st.lists(constraint_spec, min_size=1, max_size=6, unique_by=lambda s: (s[0], s[1]))


def build(times, dirs, spec):
    """WarpConstraints from hypothesis specs; positions are put near the bone's input start."""
    out = []
    joints = chain_positions(RIG, dirs, RIG.root_positions(times))
    starts = bone_starts(RIG, joints)
    for b, frame, jitter, v, is_pos, mode, radius in spec:
        t = float(np.clip(times[frame] + jitter * 0.01, times[0], times[-1]))
        if is_pos:
            p = starts[frame, b] + RIG.bones[b].length_m * np.asarray(v) / np.linalg.norm(v)
            out.append(WarpConstraint(NAMES[b], t, position=tuple(p), mode=mode, radius_s=radius))
        else:
            out.append(WarpConstraint(NAMES[b], t, direction=tuple(v), mode=mode, radius_s=radius))
    return out


def target_direction(c: WarpConstraint, times, warped) -> np.ndarray:
    frame = int(np.argmin(np.abs(times - c.at_s)))
    if c.direction is not None:
        return np.asarray(c.direction)
    b = NAMES.index(c.bone)
    start = bone_starts(RIG, chain_positions(RIG, warped[frame:frame + 1], RIG.root_positions(times[frame:frame + 1])))
    return np.asarray(c.position) - start[0, b]


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31), spec=specs)
def test_every_constraint_is_met_at_its_time_whatever_the_others(seed, spec):
    times, dirs = motion(seed)
    constraints = build(times, dirs, spec)
    warped, _ = apply_warp(times, dirs, NAMES, constraints, RIG)
    for c in constraints:
        frame = int(np.argmin(np.abs(times - c.at_s)))
        assert angle(warped[frame, NAMES.index(c.bone)], target_direction(c, times, warped)) <= 1e-6, c
    # The order the constraints are listed in does not matter.
    again, _ = apply_warp(times, dirs, NAMES, constraints[::-1], RIG)
    np.testing.assert_allclose(again, warped, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31), spec=specs)
def test_bone_lengths_unchanged_through_the_chain(seed, spec):
    times, dirs = motion(seed)
    warped, _ = apply_warp(times, dirs, NAMES, build(times, dirs, spec), RIG)
    joints = chain_positions(RIG, warped, RIG.root_positions(times))
    lengths = np.linalg.norm(joints[:, 1:] - bone_starts(RIG, joints), axis=2)
    np.testing.assert_allclose(lengths, np.broadcast_to([b.length_m for b in RIG.bones], lengths.shape), rtol=1e-9)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31), spec=specs)
def test_untouched_bones_and_frames_outside_every_region_are_the_input_exactly(seed, spec):
    times, dirs = motion(seed)
    constraints = [c for c in build(times, dirs, spec) if c.radius_s is not None]
    warped, _ = apply_warp(times, dirs, NAMES, constraints, RIG)
    for b, name in enumerate(NAMES):
        near = np.zeros(len(times), bool)
        for c in constraints:
            if c.bone == name:
                frame = int(np.argmin(np.abs(times - c.at_s)))
                near |= np.abs(times - times[frame]) <= c.radius_s
        assert np.array_equal(warped[~near, b], dirs[~near, b])


def test_no_keys_gives_the_input_exactly():
    times, dirs = motion(3)
    warped, warnings = apply_warp(times, dirs, NAMES, [])
    assert np.array_equal(warped, dirs) and warped is not dirs and warnings == []
    assert warp_curves(times, dirs, NAMES, []) == {}


def one_sided(curve, x, nu):
    return curve(np.nextafter(x, -np.inf), nu)[()], curve(np.nextafter(x, np.inf), nu)[()]


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31), spec=specs)
def test_curves_are_c2_including_where_they_meet_the_identity(seed, spec):
    times, dirs = motion(seed)
    curves = warp_curves(times, dirs, NAMES, build(times, dirs, spec), RIG)
    assert curves
    grid = np.linspace(times[0], times[-1], 2000)
    for bone_curves in curves.values():
        for curve in bone_curves.values():
            points = [x for lo, hi, spline in curve.pieces for x in (lo, hi, *spline.x)
                      if np.isfinite(x) and times[0] < x < times[-1]]
            for nu in (0, 1, 2):
                scale = 1.0 + np.abs(curve(grid, nu)).max()
                for x in points:
                    left, right = one_sided(curve, x, nu)
                    assert abs(left - right) <= 1e-7 * scale, (nu, x, left, right)


def test_a_region_returns_to_identity_and_a_lone_global_key_is_a_constant():
    times, dirs = motion(5)
    c = WarpConstraint("forearm", 1.0, direction=(0, 0, 1), radius_s=0.2)
    curves = warp_curves(times, dirs, NAMES, [c])["forearm"]
    off = curves["offset", 2]
    assert off(np.array([0.79, 1.21]))[()].tolist() == [0.0, 0.0] and off(np.array([1.0]))[0] != 0
    assert np.all(curves["scale", 0](times) == 1.0)  # no scale keys: the scale curve is the identity
    g = warp_curves(times, dirs, NAMES, [WarpConstraint("hand", 1.0, direction=(0, 0, 1))])["hand"]
    np.testing.assert_allclose(g["offset", 2](times), g["offset", 2](np.array([1.0]))[0], atol=1e-12)


def test_scale_near_a_zero_channel_falls_back_to_offset_and_says_so():
    times, dirs = motion(7)
    dirs[:, 1] = [1.0, 0.0, 0.0]  # forearm along x: its y and z channels are zero
    c = WarpConstraint("forearm", 1.0, direction=(0.6, 0.0, 0.8), mode="scale")
    warped, warnings = apply_warp(times, dirs, NAMES, [c])
    assert len(warnings) == 2 and all("too near zero to scale; offset used for that channel" in w for w in warnings)
    assert "channel y" in warnings[0] and "channel z" in warnings[1]
    frame = int(np.argmin(np.abs(times - 1.0)))
    assert angle(warped[frame, 1], np.array([0.6, 0.0, 0.8])) <= 1e-9


def test_a_reachable_position_puts_the_end_joint_there():
    times, dirs = motion(11)
    frame = 60
    joints = chain_positions(RIG, dirs, RIG.root_positions(times))
    target = bone_starts(RIG, joints)[frame, 2] + 0.09 * np.array([0.0, 0.6, -0.8])  # reachable by the hand
    c = WarpConstraint("hand", float(times[frame]), position=tuple(target), radius_s=0.3)
    warped, warnings = apply_warp(times, dirs, NAMES, [c], RIG)
    assert warnings == []
    np.testing.assert_allclose(chain_positions(RIG, warped, RIG.root_positions(times))[frame, 3], target, atol=1e-9)
    far = WarpConstraint("hand", float(times[frame]), position=tuple(target + [0.0, 0.0, 0.5]))
    _, warnings = apply_warp(times, dirs, NAMES, [far], RIG)
    assert len(warnings) == 1 and "the bone is 0.090 m long: it points at it, its end" in warnings[0] and warnings[0].endswith("mm short of it")


@pytest.mark.parametrize("at", [0.1, 5.0])
def test_constraints_outside_the_take_are_refused(at):
    times, dirs = motion(1)
    c = WarpConstraint("forearm", at, direction=(0, 0, 1))
    with pytest.raises(MocapError, match=rf"warp constraint 1 \(forearm at {at:.3f} s.*\): time {at:.3f} s is "
                                         rf"outside the take \({times[0]:.3f}–{times[-1]:.3f} s\)"):
        apply_warp(times, dirs, NAMES, [c])


@pytest.mark.parametrize("constraints, message", [
    ([WarpConstraint("elbow", 1.0, direction=(0, 0, 1))], r"no bone 'elbow' \(bones: upper, forearm, hand\)"),
    ([WarpConstraint("hand", 1.0, direction=(0, 0, 1)), WarpConstraint("hand", 1.001, direction=(1, 0, 0))],
     r"warp constraint 2 .*: constraint 1 already acts on bone hand at frame"),
    ([WarpConstraint("hand", 1.0, direction=(0, 0, 1), radius_s=0.001)], r"radius 0.001 s is shorter than a frame"),
    ([WarpConstraint("hand", 1.0, position=(0, 0, 1))], r"a position constraint needs the rig's chain"),
    ([WarpConstraint("upper", 1.0, direction=(0, 0, 1))], r"warp: bone upper has no direction at 0.3.. s \(1 frames\)"),
])
def test_bad_constraints_are_refused_with_one_clear_line(constraints, message):
    times, dirs = motion(1)
    dirs[0, 0] = 0.0  # a bone with no direction in one frame
    with pytest.raises(MocapError, match=message):
        apply_warp(times, dirs, NAMES, constraints)


def test_parse_constraints_round_trips_the_edits_tables():
    cs = [WarpConstraint("forearm", 3.2, direction=(0.2, 0.9, -0.4)),
          WarpConstraint("hand", 1.5, position=(0.1, -0.5, 1.2), mode="scale", radius_s=0.5)]
    assert parse_constraints([c.to_dict() for c in cs]) == cs
    assert parse_constraints(None) == []
    assert parse_constraints([{"bone": "hand", "at": 1, "dir": [0, 0, 1]}])[0].mode == "offset"


@pytest.mark.parametrize("entry, message", [
    ({"at": 1.0, "dir": [0, 0, 1]}, r"entry 1: missing 'bone'"),
    ({"bone": "hand", "at": 1.0}, r"entry 1 \(hand\): give exactly one of 'dir' or 'pos'"),
    ({"bone": "hand", "at": 1.0, "dir": [0, 0, 1], "pos": [0, 0, 1]}, r"entry 1 \(hand\): give exactly one of"),
    ({"bone": "hand", "at": 1.0, "dir": [0, 1]}, r"entry 1 \(hand\): 'dir' must be three numbers"),
    ({"bone": "hand", "at": 1.0, "dir": [0, 0, 0]}, r"entry 1 \(hand\): 'dir' must be a non-zero direction"),
    ({"bone": "hand", "at": "soon", "dir": [0, 0, 1]}, r"entry 1 \(hand\): 'at' must be a time in seconds, got 'soon'"),
    ({"bone": "hand", "at": 1.0, "dir": [0, 0, 1], "mode": "twist"}, r"entry 1 \(hand\): 'mode' must be 'offset' or 'scale'"),
    ({"bone": "hand", "at": 1.0, "dir": [0, 0, 1], "radius": -1}, r"entry 1 \(hand\): 'radius' must be a positive time"),
    ({"bone": "hand", "at": 1.0, "dir": [0, 0, 1], "weight": 2}, r"entry 1: unknown key 'weight'"),
])
def test_bad_edits_entries_are_refused_naming_the_entry(entry, message):
    with pytest.raises(MocapError, match=r"edits \[\[warp\]\] " + message):
        parse_constraints([entry])


# ---------------------------------------------------------------- mocap warp


def mocap(*argv) -> int:
    from processing.cli import main

    return main([str(a) for a in argv])


@pytest.fixture
def take(tmp_path):
    """A take folder as far as `mocap warp` looks: its rig (the `arm` preset) in take.toml."""
    (tmp_path / "take.toml").write_text('rig = "arm"\n')
    return tmp_path


def test_cli_adds_lists_and_removes_keeping_the_other_edits(take, capsys):
    import tomllib

    edits = take / "edits.toml"
    edits.write_text('[[heading]]\nbone = "forearm_r"\ninterp = "linear"\nkeys = [[1.0, 30.0], [2.0, 0.0]]\n\n'
                     '[retime]\npeaks = [1.5, 2.5]\n')
    assert mocap("warp", take, "--bone", "forearm_r", "--at", "3.20", "--dir", "0.2,0.9,-0.4") == 0
    assert mocap("warp", take, "--bone", "hand_r", "--at", "1.5", "--pos=-0.1,0.2,1.3",
                 "--mode", "scale", "--radius", "0.5") == 0
    doc = tomllib.loads(edits.read_text())
    assert doc["heading"] == [{"bone": "forearm_r", "interp": "linear", "keys": [[1.0, 30.0], [2.0, 0.0]]}]
    assert doc["retime"] == {"peaks": [1.5, 2.5]}
    assert parse_constraints(doc["warp"]) == [
        WarpConstraint("forearm_r", 3.2, direction=(0.2, 0.9, -0.4)),
        WarpConstraint("hand_r", 1.5, position=(-0.1, 0.2, 1.3), mode="scale", radius_s=0.5)]
    capsys.readouterr()
    assert mocap("warp", take, "--list") == 0
    assert capsys.readouterr().out.splitlines() == [
        "1: forearm_r at 3.200 s: dir (0.2, 0.9, -0.4), offset, whole take",
        "2: hand_r at 1.500 s: pos (-0.1, 0.2, 1.3) m, scale, radius 0.5 s"]
    assert mocap("warp", take, "--remove", "1") == 0
    doc = tomllib.loads(edits.read_text())
    assert [w["bone"] for w in doc["warp"]] == ["hand_r"] and "heading" in doc and "retime" in doc


def test_cli_refuses_a_time_outside_a_processed_take(take, capsys):
    from processing.directions import Directions, write_directions

    n = 5
    (take / "out").mkdir()
    write_directions(take / "out" / "directions.csv", Directions(
        seq=np.arange(n), time_s=np.linspace(0.5, 2.5, n), direction=np.tile([1.0, 0, 0], (n, 5, 1)),
        dyn=np.zeros((n, 5)), quat=np.tile([1.0, 0, 0, 0], (n, 5, 1))))
    assert mocap("warp", take, "--bone", "hand_r", "--at", "3", "--dir", "0,0,1") == 2
    assert "mocap warp: error: --at 3: outside the take (0.500–2.500 s)" in capsys.readouterr().err
    assert mocap("warp", take, "--bone", "hand_r", "--at", "2.5", "--dir", "0,0,1") == 0


@pytest.mark.parametrize("argv, message", [
    (["--bone", "hand_r", "--at", "1"], "give --bone, --at and --dir or --pos to add a constraint"),
    (["--bone", "hand_r", "--at", "1", "--dir", "0,0,0"], "'dir' must be a non-zero direction"),
    (["--bone", "hand_r", "--at", "1", "--dir", "0,1", ], "expected three comma-separated numbers"),
    (["--bone", "hand_r", "--at", "1", "--dir", "0,0,1", "--radius", "0"], "'radius' must be a positive time"),
    (["--bone", "elbow", "--at", "1", "--dir", "0,0,1"], "rig 'arm' has no bone 'elbow' (bones: upper_arm_r,"),
    (["--remove", "3"], "no constraint 3 (it has 0; see --list)"),
])
def test_cli_refuses_bad_requests_in_one_line(take, capsys, argv, message):
    code = None
    try:
        code = mocap("warp", take, *argv)
    except SystemExit as e:  # argparse's own usage errors
        code = e.code
    err = capsys.readouterr().err
    assert code == 2 and message in err and "Traceback" not in err
    assert not (take / "edits.toml").exists()


def test_cli_needs_a_take_folder(tmp_path, capsys):
    assert mocap("warp", tmp_path / "nope", "--list") == 2
    assert "nope: not a take folder" in capsys.readouterr().err


def test_the_take_pipeline_applies_the_constraints_after_heading_and_before_the_chain():
    """heading -> warp -> chain (eq. 25) through processing.take, as `mocap process` runs it."""
    from processing.directions import Directions
    from processing.edits import parse_edits
    from processing.rig import load_rig
    from processing.take import pose_from_directions

    rig = load_rig("arm")
    times, dirs = motion(13)
    n = len(times)
    d5 = np.concatenate([dirs, np.tile([1.0, 0, 0], (n, 2, 1))], axis=1)  # sensors s1..s3 drive the arm
    quat = np.tile([1.0, 0, 0, 0], (n, 5, 1))
    edits = parse_edits({"heading": [{"bone": "forearm_r", "interp": "linear", "keys": [[0.0, 90.0], [3.0, 90.0]]}],
                         "warp": [{"bone": "forearm_r", "at": 1.0, "dir": [0.0, 0.6, 0.8], "radius": 0.3},
                                  {"bone": "hand_r", "at": 1.2, "dir": [0.0, 0.0, -1.0], "mode": "scale"}]})
    pose, _ = pose_from_directions(Directions(seq=np.arange(n), time_s=times, direction=d5,
                                              dyn=np.zeros((n, 5)), quat=quat), rig, edits)
    out = pose.directions
    for c in edits.warp_constraints():
        f = int(np.argmin(np.abs(times - c.at_s)))
        assert angle(out[f, rig.names.index(c.bone)], np.asarray(c.direction)) <= 1e-6
    # Outside the forearm's region the heading alone acts: the capture turned 90° about z.
    f = int(np.argmin(np.abs(times - 0.5)))
    turned = np.array([-dirs[f, 1, 1], dirs[f, 1, 0], dirs[f, 1, 2]])
    assert angle(out[f, 1], turned) <= 1e-6


CMU_WALK = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "bvh" / "cmu_131_02_start_walk_stop.bvh"


@pytest.mark.skipif(not CMU_WALK.exists(), reason="../shared/data/bvh not present")
def test_real_captured_arm_motion_meets_its_constraints_and_keeps_the_rest():
    """CMU 131_02 (start, walk, stop): the right arm's upper arm, forearm and hand directions."""
    from processing.bvh import bvh_to_world, read_bvh

    m = read_bvh(CMU_WALK)
    pos, _ = m.world_transforms()
    chain = [m.index(n) for n in ("RightShoulder", "RightElbow", "RightWrist", "RFingers")]
    d = bvh_to_world(pos[:, chain[1:]] - pos[:, chain[:-1]])
    dirs = d / np.linalg.norm(d, axis=2, keepdims=True)
    times = m.times
    constraints = [WarpConstraint("forearm", 4.0, direction=(0.3, -0.2, 0.9), radius_s=0.8),
                   WarpConstraint("forearm", 5.0, direction=(0.9, 0.1, -0.3), mode="scale", radius_s=0.8),
                   WarpConstraint("hand", 8.0, direction=(0.0, -1.0, 0.0)),
                   WarpConstraint("upper", 2.0, direction=(0.5, -0.5, -0.7), mode="scale")]
    warped, _ = apply_warp(times, dirs, NAMES, constraints)
    for c in constraints:
        f = int(np.argmin(np.abs(times - c.at_s)))
        assert angle(warped[f, NAMES.index(c.bone)], np.asarray(c.direction)) <= 1e-6
    snapped = [times[np.argmin(np.abs(times - t))] for t in (4.0, 5.0)]  # the forearm's key frames
    outside = (times < snapped[0] - 0.8) | (times > snapped[1] + 0.8)
    assert np.array_equal(warped[outside, 1], dirs[outside, 1])
    np.testing.assert_allclose(np.linalg.norm(warped, axis=2), 1.0, atol=1e-12)
