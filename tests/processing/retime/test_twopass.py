"""Two-pass retiming: a slow take onto a natural one on every sensor (processing/retime/twopass.py
and friends, `mocap retime SLOW --take NATURAL`, `[retime] slow` in take.toml)."""
from __future__ import annotations

import json
import shutil
from pathlib import Path
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from processing.cli import main
from processing.motions import builtin

SLOW_RANGE = (2.0, 4.0)  # small renders: the suite stays fast


def _true_perf(slow_truth, nat_truth, key_s):
    src = np.interp(np.asarray(key_s) - slow_truth["motion_start_s"], slow_truth["tmap_out_s"], slow_truth["tmap_src_s"])
    return nat_truth["motion_start_s"] + src


def _map_errors(pair, map_csv):
    """Frames at 60 fps over the rows inside the slow take's motion (as score_timemap.py counts)."""
    from processing.retime.timemap import read_csv
    st_, nt = (json.loads((pair[k] / f"{k}.truth.json").read_text()) for k in ("slow", "natural"))
    tm = read_csv(map_csv)
    inside = (tm.src_s >= st_["motion_start_s"]) & (tm.src_s <= st_["motion_start_s"] + st_["tmap_out_s"][-1])
    return np.abs(tm.dst_s[inside] - _true_perf(st_, nt, tm.src_s[inside])) * 60.0, tm.src_s[inside]


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """arm_wave acted slowly (2x-4x, a pause) and naturally (idle before and after), the natural
    take from an inverting 44.1 kHz recorder."""
    from processing.simulate.pairs import PairSpec, write_pair
    d = tmp_path_factory.mktemp("pair")
    spec = PairSpec(slow_min=SLOW_RANGE[0], slow_max=SLOW_RANGE[1], pause_s=0.8, idle_before_s=1.5,
                    idle_after_s=1.0, natural_invert=True, natural_fs=44100)
    return write_pair(d, builtin("arm-wave"), spec=spec, seed=5, board_seed=9, source="arm-wave")


def _copy_take(src, dst):
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns(".cache", "out"))
    return dst


def test_two_takes_retime_to_a_fraction_of_a_frame(pair, tmp_path, capsys):
    out = tmp_path / "retimed.bvh"
    rc = main(["retime", str(pair["slow"]), "--take", str(pair["natural"]), "-o", str(out),
               "--plot", str(tmp_path / "retime.png")])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "first frame at" in printed and "LOW CONFIDENCE" not in printed
    assert out.exists() and (tmp_path / "retime.png").stat().st_size > 10_000
    err, _ = _map_errors(pair, tmp_path / "retimed.timemap.csv")
    assert err.size > 100
    # measured 0.54 / 3.7 frames (docs/BENCHMARKS.md); the one-sensor path is several frames off
    assert np.median(err) <= 1.0 and np.percentile(err, 95) <= 5.0, (np.median(err), np.percentile(err, 95))
    from processing.bvh import read_bvh
    m = read_bvh(out)
    assert m.fps == pytest.approx(30.0)  # the natural take's [export] fps (default 30)


def test_retimed_elevations_beat_the_natural_capture_on_every_bone(pair):
    from scipy.spatial.transform import Rotation, Slerp

    from processing.retime.takes import retime_takes
    res = retime_takes(pair["slow"], pair["natural"])
    nt = json.loads((pair["natural"] / "natural.truth.json").read_text())
    tt, td = np.array(nt["time_s"]), np.array(nt["direction"], float)
    t = res.pose.times_s
    t = t[(t > nt["motion_start_s"]) & (t < nt["motion_end_s"])]

    def elev(pose):
        out = []
        for b, bone in enumerate(pose.rig.bones):
            if bone.sensor in ("s1", "s2", "s3"):  # the legs stand still in arm_wave
                r = Slerp(pose.times_s, Rotation.from_quat(pose.rotations[:, b]))(np.clip(t, *pose.times_s[[0, -1]]))
                v = r.apply(bone.rest)
                k = int(bone.sensor[1:]) - 1
                truth = np.interp(t, tt, td[:, k, 2])
                out.append(np.sqrt(np.mean((np.degrees(np.arcsin(np.clip(v[:, 2], -1, 1)))
                                            - np.degrees(np.arcsin(np.clip(truth, -1, 1)))) ** 2)))
        return np.array(out)

    retimed, direct = elev(res.pose), elev(res.natural.result.pose)
    assert np.all(retimed < direct), (retimed, direct)


def test_take_toml_names_its_slow_pass_and_process_writes_retimed_bvh(pair, tmp_path):
    slow = _copy_take(pair["slow"], tmp_path / "walk_slow")
    nat = _copy_take(pair["natural"], tmp_path / "walk")
    shutil.copy(pair["range"], tmp_path / pair["range"].name)
    with open(nat / "take.toml", "a") as f:
        f.write('\n[retime]\nslow = "../walk_slow"\n')
    from processing.take import process_take
    first = process_take(nat, progress=None)
    assert "retime" in first.ran and (nat / "out" / "retimed.bvh").exists()
    again = process_take(nat, progress=None)
    assert "retime" in again.cached and "retime" not in again.ran
    err, _ = _map_errors(pair, nat / "out" / "retimed.timemap.csv")
    assert np.median(err) <= 1.0
    assert slow.exists()


def test_the_prediction_does_not_depend_on_the_slow_takes_orient_choice(pair, tmp_path):
    """The joint fit (the take workflow's default) leans each tilt on the dynamics it models; the
    prediction adds the dynamics at the mapped pace itself, so it takes the per-sensor tilts
    without the flick test whether the take was oriented jointly or per sensor."""
    from processing.retime import take_signals
    slow = _copy_take(pair["slow"], tmp_path / "slow")
    shutil.copy(pair["range"], tmp_path / pair["range"].name)
    joint = take_signals.load(slow)
    assert joint.result.directions.meta.get("dynamic") == "joint"  # the default
    with open(slow / "take.toml", "a") as f:
        f.write('\n[orient]\ndynamic = "compensate"\n')
    per_sensor = take_signals.load(slow)
    assert not np.allclose(joint.result.directions.quat, per_sensor.result.directions.quat, equal_nan=True)
    for a, b in zip(take_signals.limb_frames(joint), take_signals.limb_frames(per_sensor)):
        np.testing.assert_allclose(a, b, atol=1e-12)


def test_takes_with_different_rigs_are_refused_in_one_line(pair, tmp_path, capsys):
    nat = _copy_take(pair["natural"], tmp_path / "nat")
    shutil.copy(pair["range"], tmp_path / pair["range"].name)
    (nat / "take.toml").write_text((nat / "take.toml").read_text().replace('rig = "full_body"', 'rig = "arm"'))
    rc = main(["retime", str(pair["slow"]), "--take", str(nat), "-o", str(tmp_path / "x.bvh")])
    err = capsys.readouterr().err
    assert rc != 0 and "different" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.bvh").exists()


def test_a_folder_that_is_not_a_take_is_refused_in_one_line(pair, tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    rc = main(["retime", str(tmp_path / "empty"), "--take", str(pair["natural"]), "-o", str(tmp_path / "x.bvh")])
    err = capsys.readouterr().err
    assert rc != 0 and "take" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_a_slow_take_of_another_motion_is_written_and_marked_low_confidence(pair, tmp_path, capsys):
    from processing.simulate.pairs import played
    from processing.simulate.render import render_take
    from processing.simulate.settings import LineInSettings
    other = builtin("reach")
    d = tmp_path / "other"
    d.mkdir()
    render_take(played(other, other.times * 3.0, other.times), board_seed=9,
                settings=LineInSettings(seed=8)).write(d, "other")
    shutil.copy(pair["range"], tmp_path / "board.toml")
    (d / "take.toml").write_text('segments = ["other.wav"]\nrange = "../board.toml"\nrig = "full_body"\n')
    out = tmp_path / "r.bvh"
    rc = main(["retime", str(d), "--take", str(pair["natural"]), "-o", str(out)])
    printed = capsys.readouterr().out
    assert rc == 0 and out.exists()
    assert "LOW CONFIDENCE" in printed
    assert (tmp_path / "r.timemap.csv").read_text().startswith("# LOW CONFIDENCE")


def test_a_sensor_without_gravity_is_left_out_and_the_rest_still_match(pair, tmp_path):
    from processing.retime import take_signals
    from processing.retime.takes import retime_signals
    slow, nat = take_signals.load(pair["slow"]), take_signals.load(pair["natural"])
    f = nat.readings.f_g.copy()
    f[:, 2] = 0.0  # s3 (the still left arm) unplugged: reads nothing at all
    nat = replace(nat, readings=replace(nat.readings, f_g=f))
    res = retime_signals(slow, nat)
    assert res.left_out == ("s3",)
    from processing.commands._retime_twopass import write_map
    write_map(tmp_path / "m.csv", res.match)
    err, _ = _map_errors(pair, tmp_path / "m.csv")
    assert np.median(err) <= 1.0


def test_a_keyed_bvh_is_retimed_on_every_mapped_sensor(pair, tmp_path, capsys):
    from processing.bvh import write_bvh
    from processing.motions import DEFAULT_BONES
    keys = tmp_path / "anim.bvh"
    motion = builtin("arm-wave")
    write_bvh(keys, motion)
    table = tmp_path / "bones.toml"
    table.write_text("".join(f'{b} = "{spec}"\n' for b, spec in zip(
        ("upper_arm_r", "forearm_r", "upper_arm_l", "thigh_r", "shin_r"), DEFAULT_BONES)))
    out = tmp_path / "out.bvh"
    rc = main(["retime", str(keys), "--take", str(pair["natural"]), "--bones", str(table), "-o", str(out)])
    assert rc == 0 and out.exists()
    from processing.retime.timemap import read_csv
    tm = read_csv(tmp_path / "out.timemap.csv")
    nt = json.loads((pair["natural"] / "natural.truth.json").read_text())
    err = np.abs(tm.dst_s - (nt["motion_start_s"] + tm.src_s)) * 60
    moving = (tm.src_s > 0.3) & (tm.src_s < motion.duration_s - 0.3)
    assert np.median(err[moving]) <= 1.0, np.median(err[moving])


def test_a_keyed_bvh_far_shorter_than_the_performance_is_refused_in_one_line(pair, tmp_path, capsys):
    """16 frames against the natural take's motion (an OverflowError in the DTW's int8 step codes before)."""
    from dataclasses import replace

    from processing.bvh import write_bvh
    m = builtin("arm-wave")
    write_bvh(tmp_path / "short.bvh", replace(m, frames=m.frames[:16]))
    rc = main(["retime", str(tmp_path / "short.bvh"), "--take", str(pair["natural"]), "-o", str(tmp_path / "x.bvh")])
    err = capsys.readouterr().err
    assert rc != 0 and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert "differ too much in length" in err and not (tmp_path / "x.bvh").exists()


def test_a_keyed_bvh_without_the_rigs_bones_asks_for_a_table(pair, tmp_path, capsys):
    """Joints named neither as the rig's bones nor by any usual convention."""
    from dataclasses import replace

    from processing.bvh import write_bvh
    keys = tmp_path / "anim.bvh"
    motion = builtin("arm-wave")
    write_bvh(keys, replace(motion, joints=[replace(j, name=f"joint{i}") for i, j in enumerate(motion.joints)]))
    rc = main(["retime", str(keys), "--take", str(pair["natural"]), "-o", str(tmp_path / "o.bvh")])
    err = capsys.readouterr().err
    assert rc != 0 and "--bones" in err and "Traceback" not in err


# ------------------------------------------------------------------ the refinement's spline
def test_spline_derivative_matrices_match_scipy():
    from scipy.interpolate import BSpline

    from processing.retime.refine import _Spline
    t = np.linspace(0, 3, 181)
    sp = _Spline(t, 0.3)
    c = np.random.default_rng(1).normal(size=sp.n)
    b = BSpline(sp.knots, c, 3)
    for d in range(3):
        assert np.allclose(sp.B[d] @ c, b.derivative(d)(t) if d else b(t), atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(st.floats(0.5, 2.5), st.floats(0.5, 8.0))
def test_a_corner_lets_the_spline_turn_from_a_hold_to_a_pace_with_its_penalty_rows_left_out(corner, pace):
    """A map held still up to a corner and running at a pace after it (a motion leaving an
    idle) is a spline with a triple knot there, its derivative matrices still scipy's; the
    smoothness penalty leaves out the two second differences of increments across the corner
    (where the pace jumps from 0), and only those. Without the knot the spline rounds it off."""
    from scipy.interpolate import BSpline

    from processing.retime.refine import _smoothed_rows, _Spline
    t = np.linspace(0, 3, 181)
    u = pace * np.maximum(t - corner, 0.0)
    for corners, exact in (([corner], True), ([], False)):
        sp = _Spline(t, 0.3, corners)
        c = np.linalg.lstsq(sp.B[0].toarray(), u, rcond=None)[0]
        err = np.abs(sp.B[0] @ c - u).max()
        assert (err < 1e-9 * pace) if exact else (err > 1e-3 * pace)
        if exact:
            (j,) = sp.corner
            assert c[j] == pytest.approx(0.0, abs=1e-9) and c[j + 1] > 1e-3 * pace  # the map's value there
            assert np.flatnonzero(~_smoothed_rows(sp)).tolist() == [j - 2, j - 1]
            b = BSpline(sp.knots, c, 3)
            assert np.allclose(sp.B[1] @ c, b.derivative(1)(t), atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(0, 5), min_size=12, max_size=12), st.floats(-10, 10))
def test_non_negative_increments_give_a_non_decreasing_map(increments, start):
    from processing.retime.refine import _Spline
    t = np.linspace(0, 2, 121)
    sp = _Spline(t, 0.2)
    theta = np.r_[start, (increments * 3)[:sp.n - 1]]
    u = sp.B[0] @ sp.coefs(theta)
    assert np.all(np.diff(u) >= -1e-9)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-0.5, 2.5), max_size=4), st.lists(st.floats(0, 5), min_size=30, max_size=30))
def test_corners_anywhere_keep_the_map_spline_valid_and_non_decreasing(corners, increments):
    """Corners anywhere (outside the take, at its ends, on a knot, twice, close together) give a
    spline whose derivative matrices are still scipy's and whose non-negative increments still
    make a non-decreasing map."""
    from scipy.interpolate import BSpline

    from processing.retime.refine import _smoothed_rows, _Spline
    t = np.linspace(0, 2, 121)
    sp = _Spline(t, 0.2, corners + corners[:1])
    assert np.all(np.diff(sp.knots) >= 0) and len(_smoothed_rows(sp)) == sp.n - 3
    theta = np.r_[0.0, increments[:sp.n - 1]]
    c = sp.coefs(theta)
    assert np.all(np.diff(sp.B[0] @ c) >= -1e-9)
    b = BSpline(sp.knots, c, 3)
    assert np.allclose(sp.B[1] @ c, b.derivative(1)(t), atol=1e-6 * (1 + np.abs(c).max()))


# ------------------------------------------------------------------ doubt: motion mapped onto idle
def test_slow_motion_mapped_where_the_natural_take_idles_makes_the_match_doubtful():
    from processing.retime.predict import SlowModel
    from processing.retime.refine import Fit
    from processing.retime.twopass import MISPLACED_SHARE, _doubt, _misplaced_motion
    rate, n = 60.0, 240  # slow: still 1 s, moving 2 s, still 1 s
    f = np.zeros((n, 5, 3))
    f[..., 2] = 1.0
    s = np.arange(n) / rate
    f[60:180, 0, 0] = 0.6 * np.sin(np.pi * (s[60:180] - 1.0))
    model = SlowModel(rate, 0.0, f, np.gradient(f, 1 / rate, axis=0), np.broadcast_to(np.eye(3), (n, 5, 3, 3)),
                      np.zeros((n, 5, 3)), np.zeros((n, 5, 3)))
    t = np.arange(300) / rate  # natural: idle 2 s, then the motion (its readings do not matter here)
    y = np.zeros((300, 5, 3))
    y[..., 2] = 1.0
    y[120:, 0, 0] = 0.6 * np.sin(np.linspace(0, np.pi, 180))

    def fit(u):
        return Fit(t, u, np.gradient(u, t), y, 0.0, 0.9)

    right = np.interp(t, [0, 2, 5], [0.9, 1.0, 3.0])  # the slow take waits while the natural one idles
    slipped = np.interp(t, [0, 2, 5], [0.9, 2.0, 3.0])  # half the slow motion spent in the idle
    sensors = list(range(5))
    assert _misplaced_motion(model, fit(right), y, sensors, rate) < 0.01
    share = _misplaced_motion(model, fit(slipped), y, sensors, rate)
    assert share > 0.3 and share > MISPLACED_SHARE
    assert "slipped" in _doubt(0.9, share) and _doubt(0.9, 0.0) == ""
    assert "same motion" in _doubt(0.1, 0.0)


# ------------------------------------------------------------------ time map: two still ends
def _ending_still(rate, n, moving_s, seconds):
    """Readings (n, 5, 3): gravity, sensor 1 swinging for `moving_s` then holding still."""
    f = np.zeros((n, 5, 3))
    f[..., 2] = 1.0
    k = int(moving_s * rate)
    f[:k, 0, 0] = 0.5 * np.sin(np.linspace(0, 3 * np.pi, k)) * np.linspace(1, 0, k)
    return f


def test_a_slow_take_ending_still_ends_where_the_natural_motion_ends():
    from processing.retime.predict import SlowModel
    from processing.retime.refine import Fit
    from processing.retime.twopass import _still_end, _time_map
    rate = 60.0
    f = _ending_still(rate, 240, 2.0, 4.0)  # slow: moving 2 s, still 2 s
    model = SlowModel(rate, 0.0, f, np.gradient(f, 1 / rate, axis=0), np.broadcast_to(np.eye(3), (240, 5, 3, 3)),
                      np.zeros((240, 5, 3)), np.zeros((240, 5, 3)))
    t = np.arange(120) / rate
    y = _ending_still(rate, 120, 0.5, 2.0)  # natural: the same motion in 0.5 s, then still 1.5 s
    valid = np.ones(y.shape, bool)
    u = np.interp(t, [0, 0.5, t[-1]], [0, 2.0, 4.0])  # a map spreading the still slow end over the natural rest
    fit = Fit(t, u, np.gradient(u, t), y, 0.0, 0.9)
    slow_end, nat_end = _still_end(f, 0.0, rate), _still_end(y, 0.0, rate)
    assert 2.0 <= slow_end <= 2.5 and 0.5 <= nat_end <= 0.85
    tm = _time_map(fit, model, valid, y, rate, slow_end, nat_end)
    from processing.retime.twopass import SETTLE_LAG_S
    after = tm.src_s > slow_end
    t_end = np.interp(slow_end, u, t)
    assert after.sum() > 60 and tm.dst_s[after][0] == pytest.approx(t_end, abs=0.02)
    # the slow take's still end at the map's pace into it (4x), not spread over the natural
    # take's rest: held from where the natural take has settled
    expected = np.minimum(t_end + (tm.src_s[after] - slow_end) / 4.0, nat_end + SETTLE_LAG_S)
    assert np.allclose(tm.dst_s[after], expected, atol=0.02)
    assert tm.dst_s[after][-1] == pytest.approx(nat_end + SETTLE_LAG_S, abs=1e-3)
    assert np.all(np.diff(tm.dst_s) > 0)  # still a strictly increasing map
    # a natural take that moves on after the map has reached the slow take's still end keeps its map
    y_moving = _ending_still(rate, 120, 1.5, 2.0)
    tm2 = _time_map(fit, model, valid, y_moving, rate, slow_end, _still_end(y_moving, 0.0, rate))
    assert np.ptp(tm2.dst_s[tm2.src_s > slow_end]) > 0.5
    # ... but not past where the natural take settles
    y_short = _ending_still(rate, 120, 1.0, 2.0)
    nat_short = _still_end(y_short, 0.0, rate)
    tm3 = _time_map(fit, model, valid, y_short, rate, slow_end, nat_short)
    assert tm3.dst_s.max() <= nat_short + SETTLE_LAG_S + 1e-3 < t[-1]


def _stopping(rate, n, stop_s, omega, jolt_g=0.0):
    """Readings (n, 5, 3): sensor 1 turning at `omega` rad/s about y, stopping dead at stop_s;
    `jolt_g`: the deceleration read by sensor 2, ringing down by 4x a sample (the simulator's stops)."""
    t = np.arange(n) / rate
    a = omega * np.minimum(t, stop_s)
    f = np.zeros((n, 5, 3))
    f[..., 2] = 1.0
    f[:, 0, 0], f[:, 0, 2] = np.sin(a), np.cos(a)
    after = np.maximum(t - stop_s, 0) * rate
    f[:, 1, 0] += np.where(t < stop_s - 1 / rate, 0.0, jolt_g * 0.25 ** after * np.cos(np.pi * np.round(after)))
    return f


@given(stop=st.floats(1.0, 1.4))
@settings(max_examples=20, deadline=None)
def test_the_settle_is_found_between_samples(stop):
    from processing.retime.acted import SETTLE_G, settle_time
    f = _stopping(60.0, 150, stop, 2.0)
    # the readings leave SETTLE_G of their rest where the limb is SETTLE_G (rad) short of it
    # (the 3-sample mean moves it by at most a sample)
    assert settle_time(f, 0.0, 60.0) == pytest.approx(stop - SETTLE_G / 2.0, abs=1.2 / 60)
    assert settle_time(f[:int(stop * 60) + 10], 0.0, 60.0) is None  # not at rest long enough


def test_a_stop_is_its_jolt_not_the_ringing_after_it():
    from processing.retime.acted import settle_time, stop_time
    rate, stop = 60.0, 1.3
    f = _stopping(rate, 150, stop, 4.0, jolt_g=0.8)
    settled = settle_time(f, 0.0, rate)
    assert settled > stop + 2 / rate  # the ringing settles frames late ...
    assert stop_time(f, 0.0, rate, settled) == pytest.approx(stop, abs=1.5 / rate)  # ... the jolt marks the stop
    plain = _stopping(rate, 150, stop, 4.0)  # no jolt: readings only nearing their rest do not time it
    assert stop_time(plain, 0.0, rate, settle_time(plain, 0.0, rate)) is None


def test_a_stop_from_speed_pins_the_maps_end_at_the_natural_stop():
    from processing.retime.predict import SlowModel
    from processing.retime.refine import Fit
    from processing.retime.twopass import _stop, _time_map
    rate = 60.0
    f = _stopping(rate, 300, 4.0, 1.0)  # slow: 4x, stops at 4 s, rests 1 s
    model = SlowModel(rate, 0.0, f, np.gradient(f, 1 / rate, axis=0), np.broadcast_to(np.eye(3), (300, 5, 3, 3)),
                      np.zeros((300, 5, 3)), np.zeros((300, 5, 3)))
    t = np.arange(120) / rate
    y = _stopping(rate, 120, 1.0, 4.0, jolt_g=0.8)  # natural: stops at 1 s, rests 1 s
    valid = np.ones(y.shape, bool)
    # a map that rounds the stop's corner: reaches the slow stop 0.15 s late, then crawls
    u = np.interp(t, [0, 0.85, 1.15, t[-1]], [0, 3.4, 4.0, 5.0])
    fit = Fit(t, u, np.gradient(u, t), y, 0.0, 0.9)
    stop = _stop(f, 0.0, y, 0.0, rate)
    assert stop is not None and stop[0] == pytest.approx(4.0, abs=0.1) and stop[1] == pytest.approx(1.0, abs=0.03)
    tm = _time_map(fit, model, valid, y, rate, stop=stop)
    after = tm.src_s > stop[0]
    assert after.sum() > 50 and np.all(np.abs(tm.dst_s[after] - stop[1]) < 1e-3)  # the rest: one pose, at the settle
    assert np.all(tm.dst_s[~after] <= stop[1] + 1e-3) and np.all(np.diff(tm.dst_s) > 0)
    into = (tm.src_s > 3.6) & (tm.src_s < stop[0] - 0.05)  # the rounded corner: at the pace into the stop
    assert np.allclose(tm.dst_s[into], stop[1] - (stop[0] - tm.src_s[into]) / 4.0, atol=2e-3)
    # a gentle settle (no jolt) does not pin
    assert _stop(f, 0.0, _stopping(rate, 120, 1.0, 4.0), 0.0, rate) is None


def test_what_the_map_reaches_while_the_natural_take_idles_comes_at_its_onset():
    from processing.retime.acted import idle_spans
    from processing.retime.predict import SlowModel
    from processing.retime.refine import Fit
    from processing.retime.twopass import _time_map
    rate = 60.0
    t = np.arange(300) / rate
    # natural: turning until 1 s, idle until 3 s, turning again (an idle inside, one at the end)
    a = 2.0 * (np.minimum(t, 1.0) + np.clip(t - 3.0, 0.0, 1.0))
    y = np.zeros((300, 5, 3))
    y[..., 2] = 1.0
    y[:, 0, 0], y[:, 0, 2] = np.sin(a), np.cos(a)
    (arrival, onset, entry), = idle_spans(y, 0.0, rate)
    assert entry < 1 / rate  # stopped from speed: from 2 SETTLE_G to SETTLE_G within a sample
    assert arrival == pytest.approx(1.0, abs=1.5 / rate) and onset == pytest.approx(3.0, abs=1.5 / rate)
    f = np.zeros((400, 5, 3))
    f[..., 2] = 1.0
    model = SlowModel(rate, 0.0, f, f, np.broadcast_to(np.eye(3), (400, 5, 3, 3)), f, f)
    u = np.interp(t, [0, 1.0, 3.0, 4.0, 5.0], [0, 2.0, 2.5, 4.5, 6.6])  # creeping 0.5 s through the idle
    fit = Fit(t, u, np.gradient(u, t), y, 0.0, 0.9)
    tm = _time_map(fit, model, np.ones(y.shape, bool), y, rate, idles=[(arrival, onset, 0.0)])
    moved = tm.src_s > 2.0 + 2 / rate
    assert np.all(tm.dst_s[moved] >= onset - 1e-9) and np.all(tm.dst_s[tm.src_s < 1.95] < 1.0)
    assert np.all(np.diff(tm.dst_s) > 0)


def test_out_of_an_idle_the_rows_follow_the_maps_pace_not_the_splines_rounded_corner():
    """The natural take idles until its onset, then moves at a slowdown of 2 (the true map); the
    fit's spline rounds the corner from the hold to that pace, running ahead over the first
    0.2 s. The rows there follow the pace 0.25-0.5 s after the onset back to it, as a stop's do."""
    from processing.retime.predict import SlowModel
    from processing.retime.refine import Fit
    from processing.retime.twopass import _time_map
    rate = 60.0
    t = np.arange(300) / rate
    onset = 2.0
    true_u = 1.0 + 2.0 * np.clip(t - onset, 0.0, None)
    rounded = true_u + 0.1 * np.exp(-np.clip(t - onset, 0.0, None) / 0.08) * (t > onset - 0.3)
    u = np.maximum.accumulate(np.maximum(rounded, 1.0))
    f = np.zeros((600, 5, 3))
    f[..., 2] = 1.0
    model = SlowModel(rate, 0.0, f, f, np.broadcast_to(np.eye(3), (600, 5, 3, 3)), f, f)
    y = np.zeros((300, 5, 3))
    y[..., 2] = 1.0
    fit = Fit(t, u, np.gradient(u, t), y, 0.0, 0.9)
    tm = _time_map(fit, model, np.ones(y.shape, bool), y, rate, idles=[(0.5, onset, 0.0)])
    first = (tm.src_s > 1.05) & (tm.src_s < 1.8)  # the motion's first 0.4 natural seconds
    true_dst = onset + (tm.src_s[first] - 1.0) / 2.0
    assert np.max(np.abs(tm.dst_s[first] - true_dst)) * rate < 0.3
    # without the rule the rows there came up to 3 frames early
    bare = _time_map(fit, model, np.ones(y.shape, bool), y, rate)
    assert np.array_equal(bare.src_s, tm.src_s)
    assert np.max(true_dst - bare.dst_s[first]) * rate > 2.0


def test_a_pause_of_the_slow_take_alone_is_one_natural_instant():
    from processing.retime.predict import SlowModel
    from processing.retime.refine import Fit
    from processing.retime.twopass import _time_map
    rate = 60.0
    t = np.arange(240) / rate
    # slow: 4x, pausing 1 s at slow 4-5 s (natural 1 s); the fit rounds the jump over 0.2 s
    u = np.interp(t, [0, 0.9, 1.1, t[-1]], [0, 3.6, 5.4, 5.0 + 4 * (t[-1] - 1.0)])
    f = np.zeros((int(u[-1] * rate) + 2, 5, 3))
    f[..., 2] = 1.0
    model = SlowModel(rate, 0.0, f, f, np.broadcast_to(np.eye(3), f.shape + (3,)), f, f)
    fit = Fit(t, u, np.gradient(u, t), np.zeros((240, 5, 3)), 0.0, 0.9)
    y = np.broadcast_to(0.3 * np.sin(2 * np.pi * 1.3 * t)[:, None, None], (240, 5, 3)).copy()  # moving
    fast, slow_entry = (4.0, 5.0, 0.2 / rate), (4.0, 5.0, 1.0)  # entered from speed / gently
    tm = _time_map(fit, model, np.ones(y.shape, bool), y, rate, pauses=[fast])
    true = np.where(tm.src_s < 4.0, tm.src_s / 4, np.where(tm.src_s <= 5.0, 1.0, 1.0 + (tm.src_s - 5.0) / 4))
    assert np.max(np.abs(tm.dst_s - true)) < 1.5 / rate and np.all(np.diff(tm.dst_s) > 0)
    # entered gently: not a pause (a slow stretch that only looks still), its rows at one pace
    # between the fit's times at its ends, not at one instant
    rounded = _time_map(fit, model, np.ones(y.shape, bool), y, rate, pauses=[slow_entry])
    assert np.max(np.abs(rounded.dst_s - true)) > 3 / rate
    inside = (rounded.src_s > 4.0) & (rounded.src_s < 5.0)
    # a fit that wanders through the stretch (4.0-4.9 within 0.01 s, then 4.9-5.1 in 0.39 s)
    uw = np.interp(t, [0, 0.9, 0.91, 1.3, t[-1]], [0, 3.6, 4.9, 5.1, 5.0 + 4 * (t[-1] - 1.0)])
    wander = Fit(t, uw, np.gradient(uw, t), np.zeros((240, 5, 3)), 0.0, 0.9)
    even = _time_map(wander, model, np.ones(y.shape, bool), y, rate, pauses=[slow_entry])
    ends = np.interp([4.0, 5.0], uw, t)
    assert np.allclose(even.dst_s[inside], np.interp(even.src_s[inside], [4.0, 5.0], ends), atol=1e-9)
    bare = _time_map(wander, model, np.ones(y.shape, bool), y, rate)
    assert np.max(np.abs(bare.dst_s[inside] - even.dst_s[inside])) > 3 / rate  # the fit's own rows wander
    # the natural take holding where the fit puts the pause (a keyed hold onto a slow take's
    # longer one): not the slow take's pause alone; a hold in both, at one pace
    held = y.copy()
    held[(t > 0.6) & (t < 1.4)] = 0.0
    kept = _time_map(fit, model, np.ones(y.shape, bool), held, rate, pauses=[fast])
    assert np.max(np.abs(kept.dst_s - true)) > 3 / rate
    held_even = _time_map(wander, model, np.ones(y.shape, bool), held, rate, pauses=[fast])
    assert np.allclose(held_even.dst_s[inside], even.dst_s[inside], atol=1e-9)



def test_a_frozen_stretch_is_told_from_a_limb_moving_slowly():
    """As still as the take's own pose hold (its readings' range over 0.1 s) is frozen; a limb
    turning slowly (a few times that range), or a stretch too short, is not."""
    from processing.retime.acted import frozen_spans
    rate = 60.0
    n = 600
    rng = np.random.default_rng(3)
    f = np.zeros((n, 5, 3))
    f[..., 2] = 1.0
    drift = np.r_[np.linspace(0, 0.2, 200), np.full(120, 0.2), np.linspace(0.2, 0.3, 160), np.full(12, 0.3),
                  np.linspace(0.3, 0.4, 108)]  # slow, frozen 2 s, slow (0.004 g per 0.1 s), frozen 0.2 s, slow
    f[:, 0, 0] = drift + 1e-4 * rng.standard_normal(n)
    hold = 4e-4  # the pose hold's range over 0.1 s (the noise above)
    spans = frozen_spans(f, 10.0, rate, hold, 0.3)
    assert len(spans) == 1 and spans[0][0] == pytest.approx(10.0 + 200 / rate, abs=0.1)
    assert spans[0][1] == pytest.approx(10.0 + 320 / rate, abs=0.1)
    assert frozen_spans(f, 10.0, rate, 0.0, 0.3) == []  # no hold known: none looked for


def test_a_frozen_part_of_a_still_stretch_is_one_instant_of_its_rows():
    """A still stretch of the slow take (a slow stretch that only looks still) whose last part is
    frozen: its rows run at one pace through the time that is not frozen, and the frozen part
    is one instant; mostly frozen, the stretch is a pause of the slow take alone."""
    from processing.retime.twopass import _through_pause
    keys = np.arange(0.0, 20.0, 1 / 60)
    dst = keys / 4.0  # a fit at 4x
    t = np.arange(0.0, 5.0, 1 / 60)
    udot = np.full(len(t), 4.0)
    nat_still = np.zeros(len(t), bool)
    p0, p1, frozen = 8.0, 12.0, [(10.0, 11.0)]
    out = _through_pause(keys, dst, t, udot, p0, p1, 1.0, nat_still, holds=True, frozen=frozen)
    tb, ta = p0 / 4, p1 / 4
    core = (keys >= 10.0) & (keys <= 11.0)
    assert np.ptp(out[core]) < 1e-9  # frozen: one instant
    before = (keys > p0) & (keys < 10.0)
    assert np.allclose(out[before], tb + (keys[before] - p0) / 3.0 * (ta - tb))  # one pace, 3 s moving
    after = (keys > 11.0) & (keys < p1)
    assert np.allclose(out[after], tb + (keys[after] - 1.0 - p0) / 3.0 * (ta - tb))
    assert np.array_equal(out[keys <= p0], dst[keys <= p0]) and np.array_equal(out[keys >= p1], dst[keys >= p1])
    # without the frozen part: the whole stretch at one pace, as before
    plain = _through_pause(keys, dst, t, udot, p0, p1, 1.0, nat_still, holds=True)
    inside = (keys > p0) & (keys < p1)
    assert np.allclose(plain[inside], tb + (keys[inside] - p0) / 4.0 * (ta - tb))
    # the natural take holding somewhere over the stretch: the frozen part is the motion's own
    # hold, in both takes, and the rows keep one pace
    somewhat_still = (t > 2.3) & (t < 2.5)
    both = _through_pause(keys, dst, t, udot, p0, p1, 1.0, somewhat_still, holds=True, frozen=frozen)
    assert np.allclose(both[inside], plain[inside])
    # mostly frozen (3 of 4 s): a pause, at one natural instant, however gently entered
    mostly = [(8.5, 11.5)]
    held = _through_pause(keys, dst, t, udot, p0, p1, 1.0, nat_still, holds=True, frozen=mostly)
    pause = _through_pause(keys, held, t, udot, p0, p1, 1.0, nat_still, holds=False, frozen=mostly)
    assert np.ptp(pause[(keys >= p0) & (keys <= p1)]) < 1e-9
    gentle = _through_pause(keys, held, t, udot, p0, p1, 1.0, nat_still, holds=False, frozen=frozen)
    assert np.ptp(gentle[inside]) > 0.5  # not mostly frozen, gently entered: a hold, not a pause

# ------------------------------------------------------------------ doubt: aligned again low-passed
_T10 = np.arange(10) / 60.0  # a natural grid for the mocked alignments


def _model_40s():
    from processing.retime.predict import SlowModel
    return SlowModel(60.0, 0.0, np.zeros((2401, 5, 3)), None, None, None, None)  # span 0-40 s


def test_too_short_a_natural_part_says_how_much_is_needed():
    from processing.errors import MocapError
    from processing.retime.twopass import align_twopass
    y = np.zeros((10, 5, 3))
    with pytest.raises(MocapError, match=r"10 samples of the natural take's acted part and 2401 .* at least 16 \(0\.27 s at 60 Hz\)"):
        align_twopass(_model_40s(), _T10, y, np.ones(y.shape, bool))


def _result(r2, doubt="", worst=4, lag_s=0.0):
    """A match whose fit explains sensor `worst` least (readings of unit variance, residual
    0.1 g on every sensor but 0.9 g on that one); its map u(t) = 4 (t - lag_s) on a 10 s take."""
    from processing.retime.refine import Fit
    from processing.retime.twopass import TwoPassResult
    rng = np.random.default_rng(0)
    y = rng.normal(size=(200, 5, 3))
    err = np.full((1, 5, 1), 0.1)
    err[0, worst] = 0.9
    t = np.linspace(0.0, 10.0, 200)
    u = np.clip(4.0 * (t - lag_s), 0.0, 40.0)
    fit = Fit(t, u, None, y + err * rng.normal(size=y.shape), 0.0, r2)
    return TwoPassResult(None, fit, None, y, np.ones(y.shape, bool), None, r2, bool(doubt), None, 0.0, doubt)


@pytest.mark.parametrize("gain, retried_wins", [(0.05, True), (0.0, False)])
def test_a_doubtful_match_is_aligned_again_low_passed_and_stays_marked(monkeypatch, gain, retried_wins):
    from processing.retime import twopass
    seen = []

    def once(model, t, y, valid, settings, sensors, u_start):
        seen.append(settings.dtw_lowpass)
        # no gain: the retry marked too, else it would win by its sign alone (by_sign; the
        # next tests) and this would no longer show that a first is kept when none explains more
        return _result(0.40, "slipped") if settings.dtw_lowpass == 0 else _result(0.40 + gain, "" if gain else "slipped too")

    monkeypatch.setattr(twopass, "_align_once", once)
    res = twopass.align_twopass(_model_40s(), _T10, np.zeros((10, 5, 3)), None, twopass.TwoPassSettings(retry_without_worst=False))
    assert seen == [0.0, twopass.RETRY_LOWPASS]
    assert res.confidence == pytest.approx(0.40 + gain if retried_wins else 0.40)
    # a retried match is still shown as doubtful: its own r² and idle share do not prove it right
    assert res.low_confidence and "slipped" in res.doubt
    assert ("matched again" in res.doubt) == retried_wins and ("slipped too" not in res.doubt)


def test_a_confident_match_is_not_aligned_again(monkeypatch):
    from processing.retime import twopass
    seen = []
    r2 = twopass.DOUBT_R2 + 0.01
    monkeypatch.setattr(twopass, "_align_once", lambda *a: seen.append(a[4]) or _result(r2))
    res = twopass.align_twopass(_model_40s(), _T10, np.zeros((10, 5, 3)), None)
    assert not res.low_confidence and len(seen) == 1


@pytest.mark.parametrize("gains, kept", [((0.03, 0.0, 0.0), 1), ((0.0, 0.03, 0.031), 3), ((0.0, 0.02, 0.02), 2),
                                         ((0.0, 0.0, 0.0), 0), ((0.001, 0.0015, 0.0), 0), ((0.003, 0.004, 0.0), 2),
                                         ((0.004, 0.03, 0.0), 2)])
def test_a_doubtful_match_is_aligned_again_without_its_worst_sensor_and_low_passed(monkeypatch, gains, kept):
    """A walk's shin, which the fixed-root skeleton predicts worst, and its sharp steps made the
    DTW slip a stride: a match below DOUBT_R2 is aligned again with the sensor its fit explains
    least left out of the DTW, with the DTW low-passed, and both. The first is kept unless others
    explain more of the readings (by KEEP_MARGIN_R2), then the best of those (the earliest
    of equals)."""
    from processing.retime import twopass
    seen = []

    def once(model, t, y, valid, settings, sensors, u_start):
        key = (settings.dtw_left_out, settings.dtw_lowpass)
        seen.append(key)
        return _result(0.80 + ([0.0] + list(gains))[seen.index(key)], worst=2)

    monkeypatch.setattr(twopass, "_align_once", once)
    res = twopass.align_twopass(_model_40s(), _T10, np.zeros((10, 5, 3)), None)
    lp = twopass.RETRY_LOWPASS
    assert seen == [((), 0.0), ((2,), 0.0), ((), lp), ((2,), lp)]
    assert res.confidence == pytest.approx(0.80 + ([0.0] + list(gains))[kept])
    assert not res.low_confidence  # none of them doubtful, and all place the motion alike
    # only sensors matched at all are candidates; a given map is not aligned again
    seen.clear()
    twopass.align_twopass(_model_40s(), _T10, np.zeros((10, 5, 3)), None, sensors=[0, 1, 3, 4])
    assert seen[1][0][0] != 2 and seen[1][0][0] in (0, 1, 3, 4)
    seen.clear()
    twopass.align_twopass(_model_40s(), _T10, np.zeros((10, 5, 3)), None, u_start=np.zeros(10))
    assert seen == [((), 0.0)]
    # a long take is aligned once (unless marked doubtful): more alignments would multiply its time
    seen.clear()
    long_t = np.array([0.0, twopass.SECOND_LOOK_MAX_S + 1.0])
    twopass.align_twopass(_model_40s(), long_t, np.zeros((2, 5, 3)), None)
    assert seen == [((), 0.0)]


def test_a_marked_first_given_way_to_one_explaining_less_does_not_say_it_explains_more(monkeypatch):
    """The first match is marked (slow motion in the idle) and kept on r² (no retry explains
    KEEP_MARGIN_R2 more); an unmarked retry a little below it, placing the motion alike, is
    kept for its sign. Still marked, but the reason must not claim the kept match explains
    more of the readings than the first: it explains less."""
    from processing.retime import twopass

    def once(model, t, y, valid, settings, sensors, u_start):
        if settings.dtw_lowpass and not settings.dtw_left_out:
            return _result(0.798, worst=2)
        return _result(0.80 if not settings.dtw_lowpass else 0.79, "slow motion in the idle", worst=2)

    monkeypatch.setattr(twopass, "_align_once", once)
    res = twopass.align_twopass(_model_40s(), _T10, np.zeros((10, 5, 3)), None)
    assert res.confidence == pytest.approx(0.798)  # the unmarked one, given way to
    assert res.low_confidence and "slow motion in the idle" in res.doubt
    assert "explains more" not in res.doubt


@pytest.mark.parametrize("clean_r2, kept_clean", [(0.8265, True), (0.8245, False)])
def test_a_marked_best_gives_way_to_an_unmarked_one_about_as_good(monkeypatch, clean_r2, kept_clean):
    """The candidate that explains most of the readings is marked (it runs slow motion through
    the natural take's idle: a slipped stride); one within RETRY_MARGIN_R2 of it that is not
    marked is kept instead (a held-out cmuiclone walk: 197 frames p95 against 9.6), still in
    doubt if the two place the motion far apart; one further below is not."""
    from processing.retime import twopass

    def once(model, t, y, valid, settings, sensors, u_start):
        if settings.dtw_lowpass and settings.dtw_left_out:
            return _result(0.83, "slow motion in the idle", worst=2, lag_s=0.5)
        if settings.dtw_lowpass:
            return _result(clean_r2, worst=2)
        return _result(0.80, "slow motion in the idle", worst=2)

    monkeypatch.setattr(twopass, "_align_once", once)
    res = twopass.align_twopass(_model_40s(), _T10, np.zeros((10, 5, 3)), None)
    assert res.confidence == pytest.approx(clean_r2 if kept_clean else 0.83)
    assert res.low_confidence  # either way: the first was marked, and the two lie far apart
    if kept_clean:
        assert "two matches" in res.doubt


@pytest.mark.parametrize("gain", [0.0, 0.004])
@pytest.mark.parametrize("lag_s, doubtful", [(0.5, True), (0.05, False)])
def test_two_equally_good_matches_far_apart_leave_the_match_in_doubt(monkeypatch, lag_s, doubtful, gain):
    """A second alignment explains the readings as well as the first (within the margin) but
    puts the motion half a second elsewhere: the readings cannot tell the strides apart, and the
    result says so, whichever of the two is kept (gain 0.004: the second, as KEEP_MARGIN_R2 has it)."""
    from processing.retime import twopass

    def once(model, t, y, valid, settings, sensors, u_start):
        return _result(0.80 + gain, lag_s=lag_s) if settings.dtw_left_out else _result(0.80)

    monkeypatch.setattr(twopass, "_align_once", once)
    res = twopass.align_twopass(_model_40s(), _T10, np.zeros((10, 5, 3)), None)
    assert res.confidence == pytest.approx(0.80 + gain)
    assert res.low_confidence == doubtful
    assert ("two matches" in res.doubt) == doubtful


def test_a_walk_that_slips_a_stride_at_its_start_is_aligned_again_onto_the_right_one(tmp_path):
    """Real motion the simulator renders as a two-pass pair (a cmu walk, slowed 3x-5.5x,
    wandering): the first alignment slips a stride at the walk's start (the shin's predicted
    dynamics mislead the DTW there); aligned again without the worst-explained sensor, the map
    lands within a few frames."""

    from processing.bvh import Motion, read_bvh
    from processing.retime import take_signals
    from processing.retime.takes import retime_signals
    from processing.retime.twopass import TwoPassSettings
    from processing.simulate.pairs import PairSpec, write_pair
    bvh = Path(__file__).resolve().parents[3] / ".." / "shared" / "data" / "bvh" / "cmu_131_02_start_walk_stop.bvh"
    m = read_bvh(bvh)
    a, b = int(round(5.0 * m.fps)), int(round(11.0 * m.fps)) + 1  # 5-11 s: walking
    motion = Motion(m.joints, m.frame_time, m.frames[a:b], m.root_position)
    bones = ["RightShoulder->RightElbow", "RightElbow->RightWrist", "LeftShoulder->LeftElbow",
             "RightHip->RightKnee", "RightKnee->RightAnkle"]
    spec = PairSpec(slow_min=3.0, slow_max=5.5, wander_s=2.0, pauses=0, idle_before_s=0.0, idle_after_s=0.5)
    write_pair(tmp_path, motion, bones, spec, seed=72, board_seed=72, source="cmu_131_02")
    slow, nat = take_signals.load(tmp_path / "slow"), take_signals.load(tmp_path / "natural")
    st_, nt = (json.loads((tmp_path / k / f"{k}.truth.json").read_text()) for k in ("slow", "natural"))

    def p95_frames(settings):
        fit = retime_signals(slow, nat, settings=settings).match.fit
        inside = (fit.t_s > nt["motion_start_s"]) & (fit.t_s < nt["motion_end_s"])
        true_u = st_["motion_start_s"] + np.interp(fit.t_s - nt["motion_start_s"], st_["tmap_src_s"], st_["tmap_out_s"])
        rate = np.gradient(true_u, fit.t_s)
        return float(np.percentile(np.abs(fit.u_s - true_u)[inside] / rate[inside] * 60.0, 95))

    # the premise: aligned once, this pair slips (if it no longer does, it tests nothing here)
    assert p95_frames(TwoPassSettings(retry_without_worst=False, retry_lowpass=0.0)) > 20.0
    assert p95_frames(TwoPassSettings()) < 6.0


def test_a_doubtful_match_is_aligned_again_pinned_where_the_natural_take_idles(monkeypatch):
    """A doubtful first match is aligned again each way (worst sensor out, low-passed, both, as
    is) from the natural take's first idle pinned when the natural take idles, whether or not
    the first match put slow motion into that idle (a slip into the move out of pose B need not,
    BENCHMARKS.md); a natural take without idle is not pinned."""
    from processing.retime import twopass
    seen = []

    def once(model, t, y, valid, settings, sensors, u_start):
        seen.append((settings.pin_idle, settings.dtw_left_out, settings.dtw_lowpass))
        return _result(0.80 + (0.02 if settings.pin_idle and settings.dtw_lowpass else 0.0), worst=2)

    monkeypatch.setattr(twopass, "_align_once", once)
    lp = twopass.RETRY_LOWPASS
    t = np.arange(600) / 60.0
    moving = np.sin(2 * np.pi * 1.3 * t)[:, None, None] * np.ones((1, 5, 3))
    idle = np.where((t > 2.0) & (t < 5.0), 0.0, 1.0)[:, None, None] * moving  # still for 3 s, then moving
    unpinned = [(False, (), 0.0), (False, (2,), 0.0), (False, (), lp), (False, (2,), lp)]
    for y, pinned in ((idle, True), (moving, False)):
        seen.clear()
        res = twopass.align_twopass(_model_40s(), t, y, None)
        assert seen == unpinned + ([(True, *k[1:]) for k in unpinned] if pinned else [])
        assert res.confidence == pytest.approx(0.82 if pinned else 0.80)
    # not asked for: never pinned
    seen.clear()
    twopass.align_twopass(_model_40s(), t, idle, None, twopass.TwoPassSettings(retry_pinned=False))
    assert not any(p for p, *_ in seen)


def test_a_pinned_alignment_with_nothing_to_pin_is_not_run_again(monkeypatch):
    """Asked to pin where _idle_pin finds nothing (an idle too near the end, none of it kept),
    the alignment would only repeat the unpinned one: it is skipped (None), before any DTW."""
    from processing.retime import twopass
    monkeypatch.setattr(twopass, "_idle_pin", lambda *a: None)
    monkeypatch.setattr(twopass, "align", lambda *a: pytest.fail("a DTW ran"))
    t = np.arange(600) / 60.0
    y = np.random.default_rng(3).normal(size=(600, 5, 3))
    assert twopass._align_once(_model_40s(), t, y, None, twopass.TwoPassSettings(pin_idle=True), None, None) is None


@pytest.mark.parametrize("seed, p95_max", [(25, 8.0), (325, 20.0)])
def test_a_walk_matched_a_stride_late_after_the_natural_idle_is_pinned_onto_the_right_one(tmp_path, seed, p95_max):
    """A simulator pair (a cmu walk slowed 2x-8x, wandering, a pause in the slow take, idle before
    the natural one's motion): aligned without the pin, the DTW puts the slow take's first
    strides into the natural take's move out of pose B and matches a stride late after the idle
    (the map ~150 frames off there); pinned at the idle, it lands within a fraction of a stride
    (p95 on the time map's rows 4.9 and 10.9 frames, tools/bench_twopass.py). Seed 325's first
    match ran only 1.3 % of the slow motion through the idle (2.2 % once the map turns a corner
    at the idle's onset), below or near MISPLACED_SHARE: pinned all the same."""
    from processing.bvh import Motion, read_bvh
    from processing.retime import take_signals, twopass
    from processing.retime.takes import retime_signals
    from processing.retime.twopass import TwoPassSettings
    from processing.simulate.pairs import PairSpec, write_pair
    bvh = Path(__file__).resolve().parents[3] / ".." / "shared" / "data" / "bvh" / "cmu_131_02_start_walk_stop.bvh"
    m = read_bvh(bvh)
    a, b = int(round(5.0 * m.fps)), int(round(10.0 * m.fps)) + 1
    motion = Motion(m.joints, m.frame_time, m.frames[a:b], m.root_position)
    bones = ["RightShoulder->RightElbow", "RightElbow->RightWrist", "LeftShoulder->LeftElbow",
             "RightHip->RightKnee", "RightKnee->RightAnkle"]
    write_pair(tmp_path, motion, bones, PairSpec(wander_s=1.5), seed=seed, board_seed=seed, source="cmu_131_02")
    slow, nat = take_signals.load(tmp_path / "slow"), take_signals.load(tmp_path / "natural")
    st_, nt = (json.loads((tmp_path / k / f"{k}.truth.json").read_text()) for k in ("slow", "natural"))

    def p95_frames(settings):
        match = retime_signals(slow, nat, settings=settings).match
        fit = match.fit
        inside = (fit.t_s > nt["motion_start_s"]) & (fit.t_s < nt["motion_end_s"])
        true_u = st_["motion_start_s"] + np.interp(fit.t_s - nt["motion_start_s"], st_["tmap_src_s"], st_["tmap_out_s"])
        rate = np.gradient(true_u, fit.t_s)
        return float(np.percentile(np.abs(fit.u_s - true_u)[inside] / rate[inside] * 60.0, 95)), match

    # the premise: unpinned, the match slips (if it no longer does, this tests nothing)
    p95, match = p95_frames(TwoPassSettings(retry_pinned=False))
    assert p95 > 30.0
    p95, match = p95_frames(TwoPassSettings())
    assert p95 < p95_max and match.misplaced < twopass.MISPLACED_SHARE  # a stride is ~60 frames
    if seed == 25:  # its first match was marked: still shown, a retried match's own signs do not prove it right
        assert match.low_confidence


def test_the_map_turns_the_corner_where_the_natural_take_leaves_its_idle(tmp_path):
    """A simulator pair (a bandai2 raise slowed 2x-8x with a pause, idle before the natural
    motion): the natural take leaves its idle at full pace, the map's pace jumps there from
    the hold to ~6x. A smooth map rounds that corner and runs ahead of the motion's start
    (0.70 frame on average over its first 0.3 s, the forearm 8.9 deg off there); with a corner
    at the idle's onset it follows (0.32)."""
    from processing.bvh import Motion, read_bvh
    from processing.retime import take_signals
    from processing.retime.takes import retime_signals
    from processing.retime.twopass import TwoPassSettings
    from processing.simulate.pairs import PairSpec, write_pair
    m = read_bvh(SHARED / "data" / "bvh" / "bandai2_raise-up-both-hands_normal_002.bvh")
    motion = Motion(m.joints, m.frame_time, m.frames[:int(round(2.0 * m.fps)) + 1], m.root_position)
    bones = ["UpperArm_R->LowerArm_R", "LowerArm_R->Hand_R", "UpperArm_L->LowerArm_L",
             "UpperLeg_R->LowerLeg_R", "LowerLeg_R->Foot_R"]
    write_pair(tmp_path, motion, bones, PairSpec(wander_s=0.6, pause_s=0.8), seed=22, board_seed=22, source="bandai2")
    slow, nat = take_signals.load(tmp_path / "slow"), take_signals.load(tmp_path / "natural")
    st_, nt = (json.loads((tmp_path / k / f"{k}.truth.json").read_text()) for k in ("slow", "natural"))
    t = nt["motion_start_s"] + np.arange(0.0, 0.3, 1 / 120)
    true_u = st_["motion_start_s"] + np.interp(t - nt["motion_start_s"], st_["tmap_src_s"], st_["tmap_out_s"])
    rate = np.gradient(true_u, t)

    def ahead_frames(corners):
        tm = retime_signals(slow, nat, settings=TwoPassSettings(corners=corners)).match.time_map
        return float(np.mean((np.interp(t, tm.dst_s, tm.src_s) - true_u) / rate * 60.0))

    assert ahead_frames(False) > 0.55  # the premise: rounded, the map runs ahead there
    assert abs(ahead_frames(True)) < 0.45


SHARED = Path(__file__).resolve().parents[3] / ".." / "shared"


@pytest.mark.skipif(not (SHARED / "data" / "takes" / "board7_take_walk_slowwarp.wav").exists(),
                    reason="../shared/data not present")
def test_the_shared_walk_retimes_on_the_slow_takes_tilts_without_the_flick_test(tmp_path):
    """The flick test (core/dynamic.py) fires on the slow walk's hand; its tilts there follow the
    reading's own dynamics, which the prediction then counts twice: p95 6.51 frames with them,
    5.02 without (docs/BENCHMARKS.md), with the full_body rig; with the rig the walk's sensors are
    worn as (arm_leg: the third on the right hand), 0.69 / 2.82 frames."""
    import subprocess
    import sys

    from processing.commands._retime_twopass import write_map
    from processing.retime import take_signals
    from processing.retime.takes import retime_signals

    takes = SHARED / "data" / "takes"
    assert main(["calibrate-range", str(takes / "board7_range.wav"), "-o", str(tmp_path / "b.toml")]) == 0
    for t in ("walk_slowwarp", "walk_natural"):
        (tmp_path / t).mkdir()
        # the per-sensor path as the take's own orientation: the premise below is about its flick test
        (tmp_path / t / "take.toml").write_text(f'segments = ["{takes / f"board7_take_{t}.wav"}"]\n'
                                                'range = "../b.toml"\nrig = "arm_leg"\n'
                                                '[orient]\ndynamic = "compensate"\n')
    slow, nat = take_signals.load(tmp_path / "walk_slowwarp"), take_signals.load(tmp_path / "walk_natural")
    rot, _ = take_signals.limb_frames(slow)
    taken = slow.result.directions.quat[:, 2]  # s3, the hand, as the take's orient stage has it
    grid = slow.readings.time_s
    from scipy.spatial.transform import Rotation
    cached = Rotation.from_quat(np.stack([np.interp(grid, slow.result.directions.time_s, taken[:, i])
                                          for i in (1, 2, 3, 0)], 1)).as_matrix()
    assert np.max(np.abs(rot[:, 2] - cached)) > 0.1  # the premise: the two tilts differ where it fires
    res = retime_signals(slow, nat)
    write_map(tmp_path / "walk.timemap.csv", res.match)
    r = subprocess.run([sys.executable, str(SHARED / "tools" / "score_timemap.py"),
                        str(takes / "board7_take_walk_slowwarp.truth.json"),
                        str(takes / "board7_take_walk_natural.truth.json"), str(tmp_path / "walk.timemap.csv")],
                       capture_output=True, text=True, check=True)
    score = json.loads(r.stdout)
    assert score["err_frames_median"] <= 0.8 and score["err_frames_p95"] <= 3.5, score


def test_a_loosely_explained_walk_is_refined_on_coarser_knots(tmp_path):
    """The shared walk, with the rig it is worn as and the take workflow's defaults: its fit
    explains about 0.74 of the readings, and the last stage on 0.3 s knots (LOOSE_FIT_KNOT_S)
    keeps the map off the prediction's errors: 0.58 / 1.51 frames, against 0.69 / 2.82 on the
    0.15 s knots a well explained raise keeps (docs/BENCHMARKS.md)."""
    import subprocess
    import sys

    from processing.commands._retime_twopass import write_map
    from processing.retime import take_signals, twopass
    from processing.retime.takes import retime_signals

    takes = SHARED / "data" / "takes"
    assert main(["calibrate-range", str(takes / "board7_range.wav"), "-o", str(tmp_path / "b.toml")]) == 0
    for t in ("walk_slowwarp", "walk_natural"):
        (tmp_path / t).mkdir()
        (tmp_path / t / "take.toml").write_text(f'segments = ["{takes / f"board7_take_{t}.wav"}"]\n'
                                                'range = "../b.toml"\nrig = "arm_leg"\n')
    slow, nat = take_signals.load(tmp_path / "walk_slowwarp"), take_signals.load(tmp_path / "walk_natural")

    def score(settings):
        res = retime_signals(slow, nat, settings=settings)
        write_map(tmp_path / "walk.timemap.csv", res.match)
        r = subprocess.run([sys.executable, str(SHARED / "tools" / "score_timemap.py"),
                            str(takes / "board7_take_walk_slowwarp.truth.json"),
                            str(takes / "board7_take_walk_natural.truth.json"), str(tmp_path / "walk.timemap.csv")],
                           capture_output=True, text=True, check=True)
        return json.loads(r.stdout), res.match

    loose, match = score(twopass.TwoPassSettings())
    assert 0.5 < match.confidence < twopass.LOOSE_FIT_R2 and not match.low_confidence
    assert loose["err_frames_median"] <= 0.65 and loose["err_frames_p95"] <= 2.0, loose
    fine, _ = score(twopass.TwoPassSettings(loose_knot_s=0.0))
    assert fine["err_frames_p95"] > loose["err_frames_p95"] + 0.5, (fine, loose)


def test_a_long_take_that_repeats_itself_is_marked_where_a_moved_map_fits_as_well(pair, tmp_path, monkeypatch):
    """A natural take too long for a second look gets no retries; where its readings repeat the
    map moved by one repeat is tried against them: as good a fit leaves the match in doubt (the
    speed case's 10-minute walk slipped strides unmarked). The built-in walk repeats its strides
    exactly; the arm-wave pair's waves differ enough for a moved map to fit clearly worse; a reach
    does not repeat."""
    from processing.motions import builtin
    from processing.retime import take_signals, twopass
    from processing.retime.takes import retime_signals
    from processing.simulate.pairs import PairSpec, write_pair

    monkeypatch.setattr(twopass, "SECOND_LOOK_MAX_S", 1.0)  # every take here is "long"

    def match(p):
        return retime_signals(take_signals.load(p["slow"]), take_signals.load(p["natural"])).match

    spec = PairSpec(slow_min=2.0, slow_max=4.0)
    walk = match(write_pair(tmp_path / "walk", builtin("walk"), spec=spec, seed=3, board_seed=9, source="walk"))
    assert walk.low_confidence and "repeats itself every 1.1" in walk.doubt
    assert "repeats itself" not in match(pair).doubt
    reach = match(write_pair(tmp_path / "reach", builtin("reach"), spec=spec, seed=3, board_seed=9, source="reach"))
    assert "repeats itself" not in reach.doubt
