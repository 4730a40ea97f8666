#!/usr/bin/env python3
"""Retiming benchmark with ground truth (issue 7; docs/BENCHMARKS.md, "Retiming").

For every real motion in ../shared/data/bvh and a hand or foot joint:
- the actor's performance is the motion at its own timing, with a still lead-in
  and lead-out, seen by a sensor on that joint: specific force from the motion's
  kinematics (f = R^T (a - g), whose magnitude needs no R) plus noise, sampled at
  an uneven ~60 Hz cycle rate  [--sensor kinematic], or rendered to a line-in
  recording by the simulator, decoded and calibrated  [--sensor rendered];
- the animator's keys are the same joint's path pushed through a known smooth
  monotone time warp and thinned to keys every --key-step seconds (cubic);
- each method retimes the keys; the error of a key is |map(key) - true time| in
  frames at 60 fps.

    .venv/bin/python tools/bench_retime.py [--warps 4] [--sensor kinematic|rendered]
    .venv/bin/python tools/bench_retime.py --pair      # raise-up 001 keys vs 002 performance
    .venv/bin/python tools/bench_retime.py --speed     # a 10-minute take
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import resource
import sys
import time
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from processing.bvh import read_bvh  # noqa: E402
from processing.errors import MocapError  # noqa: E402
from processing.retime import accel  # noqa: E402
from processing.retime.dtw import DtwSettings  # noqa: E402
from processing.retime.keys import Channel, KeyedAnimation  # noqa: E402
from processing.retime.pipeline import (RetimeSettings, curves_for, make_curves, retime,  # noqa: E402
                                       sensor_smooth_s)

DATA = ROOT / "../shared/data/bvh"
FRAME_S = 1 / 60  # errors are counted in frames at 60 fps
G = accel.G_MPS2
UNIT_M = {"cmu_131": 0.056444, "bandai": 0.01, "cmuiclone": 0.01}  # SOURCES.md
CASES = [  # file, joint (the sensor rides on it), root_position mode
    ("bandai2_raise-up-both-hands_normal_001.bvh", "Hand_R", "replace"),
    ("bandai2_raise-up-both-hands_normal_002.bvh", "Hand_L", "replace"),
    ("cmu_131_02_start_walk_stop.bvh", "RightAnkle", "replace"),
    ("cmu_131_02_start_walk_stop.bvh", "rhand", "replace"),
    ("cmuiclone_006_05_basketball_forward_dribble.bvh", "CC_Base_R_Hand", "add"),
    ("cmuiclone_006_05_basketball_forward_dribble.bvh", "CC_Base_L_Foot", "add"),
    ("cmuiclone_007_01_walk.bvh", "CC_Base_R_Foot", "replace"),
    ("cmuiclone_007_01_walk.bvh", "CC_Base_L_Hand", "replace"),
]
LEAD_S = 0.4  # still time before and after the action in the performance
NOISE_G = 0.01  # sensor noise per axis, rms (after calibration)
CYCLE_HZ = 58.7  # the performance's cycle rate (an RC timer, not 60 Hz)


def unit_m(name: str) -> float:
    return next(v for k, v in UNIT_M.items() if name.startswith(k))


def joint_path(name: str, joint: str, root_position: str):
    m = read_bvh(DATA / name, root_position=root_position)
    pos, _ = m.world_transforms()
    return m.times, pos[:, m.index(joint)] * unit_m(name), m


def smooth_warp(duration: float, rng: np.random.Generator, strength: float = 0.35):
    """s = w(t) on [0, T]: w' = scale * (1 + sum a_k cos(pi k t / T)), sum |a_k| <= strength."""
    k = np.arange(1, 5)
    a = rng.uniform(-1, 1, k.size)
    a *= strength * rng.uniform(0.6, 1.0) / np.abs(a).sum()
    scale = rng.uniform(0.85, 1.2)
    t = np.linspace(0, duration, 2001)
    u = t / duration
    w = scale * (t + duration * np.sum(a[:, None] * np.sin(np.pi * k[:, None] * u) / (np.pi * k[:, None]), axis=0))
    return t, w  # monotone: w' >= scale * (1 - strength) > 0


def kinematic_sensor(t_m: np.ndarray, p_m: np.ndarray, rng: np.random.Generator):
    """Sensor on the joint: |f| = |a - g_vec| with Y-up BVH axes, noise, uneven cycle times."""
    spline = CubicSpline(t_m, p_m, axis=0)
    T = t_m[-1]
    n = int((T + 2 * LEAD_S) * CYCLE_HZ)
    ts = np.arange(n) / CYCLE_HZ + rng.normal(0, 2e-4, n)
    ts = np.sort(ts)
    tm_ = np.clip(ts - LEAD_S, 0, T)
    a = spline(tm_, 2) / G
    a[(ts < LEAD_S) | (ts > LEAD_S + T)] = 0.0
    f = a + np.array([0.0, 1.0, 0.0])  # specific force, g (world frame; |f| is what matters)
    # an unknown sensor rotation does not change |f|; give it one anyway, then noise per axis
    from scipy.spatial.transform import Rotation
    f = Rotation.random(random_state=int(rng.integers(1 << 31))).apply(f)
    f = f + rng.normal(0, NOISE_G, f.shape)
    return ts, np.clip(f, -2.0, 2.0)  # the LIS3L02AQ's +-2 g range


_CAL = {}


def board_calibration(board_seed: int = 7):
    """The board's range calibration as a user gets it: render its range recording,
    decode it, fit it (mocap calibrate-range's code)."""
    if board_seed not in _CAL:
        from processing.commands.calibrate_range import calibrate
        from processing.core.decoder import DecoderSettings, decode
        from processing.simulate import render_range

        rec = render_range(board_seed=board_seed)
        _CAL[board_seed] = calibrate(decode(rec.audio, DecoderSettings(sample_rate_hz=rec.fs)))
    return _CAL[board_seed]


def rendered_sensor(name: str, joint: str, root_position: str, board_seed: int = 7):
    """The sensor at `joint` (the end of its parent's bone, fraction 1) in a take rendered to
    a line-in recording at the motion's own speed, decoded and range-calibrated; cut to the
    acted part with LEAD_S either side and re-timed so the motion starts at LEAD_S."""
    from processing.core.decoder import DecoderSettings, decode
    from processing.simulate import render_take
    from processing.simulate.scenes import TakeTimeline

    m = read_bvh(DATA / name, root_position=root_position)
    k = m.index(joint)
    while np.linalg.norm(m.joints[k].offset) < 1e-9:  # CMU's rhand sits on RightWrist: same point
        k = m.joints[k].parent
    bone = f"{m.joints[m.joints[k].parent].name}->{m.joints[k].name}"
    tl = TakeTimeline()
    take = render_take(m, [bone] * 5, speed=1.0, board_seed=board_seed, fraction=1.0,
                       unit_m=unit_m(name), timeline=tl)
    frames = decode(take.audio, DecoderSettings(sample_rate_hz=take.fs))
    frames = frames[frames.good]
    f = board_calibration(board_seed).apply(frames.values)[:, 0]
    t0 = tl.motion_start - LEAD_S
    sel = (frames.time_s >= t0) & (frames.time_s <= tl.motion_start + m.duration_s + LEAD_S)
    return frames.time_s[sel] - t0, f[sel]


def make_keys(t_m, p_m, t_w, w, key_step_s):
    """Keys every key_step_s of animator time: the path at the true time w^-1(s)."""
    spline = CubicSpline(t_m, p_m, axis=0)
    s_end = w[-1]
    s = np.arange(0.0, s_end + 1e-9, key_step_s)
    if s_end - s[-1] > 0.3 * key_step_s:
        s = np.r_[s, s_end]
    true_t = np.interp(s, w, t_w)
    vals = spline(true_t)
    chans = {c: Channel(s, vals[:, k], "cubic") for k, c in enumerate(("location_x", "location_y", "location_z"))}
    return KeyedAnimation({"obj": chans}, unit_m=1.0, up="y"), s, true_t


def run_case(anim: KeyedAnimation, sensor_t, sensor_f, settings: RetimeSettings):
    """The command's steps on a key file and a sensor's accelerations (curves_for)."""
    from processing.retime.keys import object_path_from_keys
    from processing.retime.performance import Performance, saturated

    path = object_path_from_keys(anim, "obj", settings.rate_hz)
    perf = Performance(np.asarray(sensor_t), np.asarray(sensor_f), "s1", saturated(sensor_f).any(axis=1))
    return retime(curves_for(path, perf, settings), settings)


METHODS = {
    "dtw": RetimeSettings(method="dtw"),
    "dtw-dtaidistance": RetimeSettings(method="dtw", dtw=DtwSettings(engine="dtaidistance")),
    # the thesis's method unattended: in-order pairing whatever the counts; the map is
    # scored even where it moves keys outside the performance (counted as "outside")
    "peaks": RetimeSettings(method="peaks", pairing="in-order", check_span=False),
}


def bench_cases(warps: int, key_step_s: float, methods: dict, seed: int = 7, verbose: bool = True,
                sensor: str = "kinematic", pace: float = 1.0):
    rng = np.random.default_rng(seed)
    rows = []
    for name, joint, rp in CASES:
        t_m, p_m, _ = joint_path(name, joint, rp)
        if sensor == "rendered":
            t0 = time.perf_counter()
            rendered = rendered_sensor(name, joint, rp)
            if verbose:
                print(f"rendered {name} {joint} in {time.perf_counter() - t0:.1f} s", flush=True)
        for wk in range(warps):
            t_w, w = smooth_warp(t_m[-1], rng)
            w = w * pace  # pace 4: keys for a quarter-speed (slow-motion) version, keyed as densely
            anim, s_keys, true_t = make_keys(t_m, p_m, t_w, w, key_step_s * pace)
            st, sf = kinematic_sensor(t_m, p_m, rng)  # drawn always: the same warps either way
            if sensor == "rendered":
                st, sf = rendered
            for label, settings in methods.items():
                t0 = time.perf_counter()
                try:
                    res = run_case(anim, st, sf, settings)
                    new = res.time_map(s_keys)
                    err = np.abs(new - (true_t + LEAD_S)) / FRAME_S
                    outside = (new.min() < st[0] - FRAME_S) or (new.max() > st[-1] + FRAME_S)
                    status = "ok (keys outside the performance)" if outside else "ok"
                except MocapError as e:
                    err, status = np.full(s_keys.size, np.nan), f"failed: {e}"
                rows.append(dict(case=f"{name.split('.')[0]}:{joint}", warp=wk, method=label,
                                 median=float(np.median(err)), p95=float(np.percentile(err, 95)),
                                 max=float(np.max(err)), keys=int(s_keys.size), err=err,
                                 seconds=time.perf_counter() - t0, status=status))
                rows[-1]["seconds"] = time.perf_counter() - t0
                if verbose:
                    r_ = rows[-1]
                    print(f"{r_['case']:60s} w{wk} {label:8s} med {r_['median']:6.2f} p95 {r_['p95']:6.2f} "
                          f"max {r_['max']:6.1f} {status[:60]}", flush=True)
    return rows


def summary(rows, methods):
    out = {}
    for label in methods:
        rs = [r for r in rows if r["method"] == label]
        e = np.concatenate([r["err"] for r in rs])
        failed = sum(r["status"].startswith("failed") for r in rs)
        outside = sum("outside" in r["status"] for r in rs)
        e = e[np.isfinite(e)]
        out[label] = dict(cases=len(rs), failed=failed, keys_outside=outside, keys=int(e.size),
                          median=float(np.median(e)) if e.size else None,
                          p95=float(np.percentile(e, 95)) if e.size else None,
                          case_median_worst=float(np.nanmax([r["median"] for r in rs])),
                          seconds_total=float(sum(r["seconds"] for r in rs)))
    return out


def pose_alignment(m_a, m_b, rate_hz: float = 60.0):
    """Reference: DTW on joint positions (hips-relative, every joint) between two takes,
    as a map from take a's time to take b's."""
    from processing.retime.dtw import align
    from processing.retime.timemap import from_path

    def feats(m):
        pos, _ = m.world_transforms()
        rel = pos - pos[:, m.index("Hips")][:, None]
        grid = np.arange(0, m.duration_s + 1e-9, 1 / rate_hz)
        return CubicSpline(m.times, rel.reshape(len(rel), -1), axis=0)(grid)

    fa, fb = feats(m_a), feats(m_b)
    mu, sd = fb.mean(0), fb.std(0) + 1e-6
    path, _ = align((fa - mu) / sd, (fb - mu) / sd, DtwSettings(band=0.3))
    return from_path(path, rate_hz)


def bench_pair(joint: str = "Hand_R", seed: int = 11, sensor: str = "kinematic"):
    """Retime take 001's keys (its BVH, every frame a key) to take 002's performance;
    compare with the pose-based alignment of the two takes."""
    from processing.retime.keys import object_path_from_bvh

    rng = np.random.default_rng(seed)
    a = "bandai2_raise-up-both-hands_normal_001.bvh"
    b = "bandai2_raise-up-both-hands_normal_002.bvh"
    m_a, m_b = read_bvh(DATA / a), read_bvh(DATA / b)
    t_b, p_b, _ = joint_path(b, joint, "replace")
    st, sf = kinematic_sensor(t_b, p_b, rng)
    if sensor == "rendered":
        st, sf = rendered_sensor(b, joint, "replace")
    out = {}
    ref = pose_alignment(m_a, m_b)
    for label, settings in METHODS.items():
        path = object_path_from_bvh(m_a, joint, settings.rate_hz, unit_m=0.01, up="y")
        curves = make_curves(path.position, path.t0_s, path.unit_m, path.up, st, sf, settings.rate_hz,
                             sensor_smooth_s(path.key_times, settings))
        try:
            tm = retime(curves, settings).time_map
            d = np.abs((tm(m_a.times) - LEAD_S) - ref(m_a.times)) / FRAME_S
            out[label] = dict(median=float(np.median(d)), p95=float(np.percentile(d, 95)), max=float(d.max()))
        except MocapError as e:
            out[label] = dict(failed=str(e))
    return out


def long_take(minutes: float, seed: int = 3):
    """A long performance: CMU 131 (start, walk, stop) played forwards and backwards in turn
    (continuous: it starts and ends at rest) for `minutes`; keys through a slow warp."""
    t_m, p_m, _ = joint_path("cmu_131_02_start_walk_stop.bvh", "RightAnkle", "replace")
    T = t_m[-1]
    reps = int(np.ceil(minutes * 60 / T))
    dt = t_m[1] - t_m[0]
    parts = [p_m if k % 2 == 0 else p_m[::-1] for k in range(reps)]
    p_long = np.concatenate([parts[0]] + [q[1:] for q in parts[1:]])
    t_long = np.arange(len(p_long)) * dt
    rng = np.random.default_rng(seed)
    t_w, w = smooth_warp(t_long[-1], rng, strength=0.3)
    # plus local tempo changes every ~20 s (the warp above is slow over 10 minutes)
    wiggle = 0.15 * np.sin(2 * np.pi * t_w / 20.0) * 20.0 / (2 * np.pi)
    w = w + wiggle - wiggle[0]
    return t_long, p_long, t_w, w


def bench_speed(minutes: float = 10.0):
    rng = np.random.default_rng(5)
    t_m, p_m, t_w, w = long_take(minutes)
    anim, s_keys, true_t = make_keys(t_m, p_m, t_w, w, 0.1)
    st, sf = kinematic_sensor(t_m, p_m, rng)
    settings = METHODS["dtw"]
    t0 = time.perf_counter()
    res = run_case(anim, st, sf, settings)
    seconds = time.perf_counter() - t0
    err = np.abs(res.time_map(s_keys) - (true_t + LEAD_S)) / FRAME_S
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return dict(minutes=minutes, keys=int(s_keys.size), sensor_frames=int(st.size), seconds=seconds,
                peak_rss_mb=rss_mb, median=float(np.median(err)), p95=float(np.percentile(err, 95)))


def table(rows, methods) -> str:
    """Markdown: per motion and joint, each method's median and p95 over its warps' keys."""
    cases = list(dict.fromkeys(r["case"] for r in rows))
    head = "| motion : sensor joint | " + " | ".join(f"{m} median / p95" for m in methods) + " |"
    out = [head, "|" + "---|" * (len(methods) + 1)]
    for c in cases:
        cells = []
        for m in methods:
            rs = [r for r in rows if r["case"] == c and r["method"] == m]
            e = np.concatenate([r["err"] for r in rs])
            e = e[np.isfinite(e)]
            bad = sum(not r["status"] == "ok" for r in rs)
            note = f" ({bad} of {len(rs)} out/failed)" if bad else ""
            cells.append(f"{np.median(e):.1f} / {np.percentile(e, 95):.1f}{note}" if e.size else "failed")
        out.append(f"| {c} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def ablation(warps: int, sensor: str):
    """The DTW method with one choice changed at a time (docs/RETIMING.md, "Choices")."""
    from processing.retime.features import FeatureSettings as F
    base = RetimeSettings()
    variants = {
        "default": base,
        "no signed column": dataclasses.replace(base, features=F(sign_weight=0.0)),
        "feature logz + signed": dataclasses.replace(base, features=F(kind="logz")),
        "feature dlog + signed": dataclasses.replace(base, features=F(kind="dlog")),
        "feature rank + signed": dataclasses.replace(base, features=F(kind="rank")),
        "object curve eq. 19 (|a|)": dataclasses.replace(base, object_curve="eq19"),
        "no sensor smoothing": dataclasses.replace(base, sensor_smooth_keys=0.0),
        "no slope penalty": dataclasses.replace(base, dtw=DtwSettings(penalty=0.0)),
        "max slope 3": dataclasses.replace(base, dtw=DtwSettings(max_slope=3)),
        "time map smoothing 0.25 s": dataclasses.replace(base, map_smooth_s=0.25),
    }
    rows = bench_cases(warps, 0.1, variants, verbose=False, sensor=sensor)
    for k, v in summary(rows, variants).items():
        print(f"| {k} | {v['median']:.2f} | {v['p95']:.2f} | {v['case_median_worst']:.2f} |", flush=True)


def write_performance(out: Path, st, sf, note: str) -> None:
    """A capture (sensor s5 = sf at times st, the others still) and its board calibration."""
    from processing.calibfile import write_board
    from processing.capture import write_capture
    from processing.core.calibration import RangeCalibration
    from processing.core.frames import Frames

    n = len(st)
    cal = RangeCalibration(offset=np.full(15, 0.01), gain=np.full(15, 0.2), method="ellipsoid")
    f5 = np.zeros((n, 5, 3))
    f5[:, :, 2] = 1.0
    f5[:, 4] = sf
    write_capture(out / "capture.npz", Frames(np.arange(n), st, cal.to_values(f5), np.ones(n, bool),
                                              np.zeros(n, bool), np.zeros(n, bool)))
    write_board(out / "board.toml", cal, note)


def write_long_take(out: Path, minutes: float = 10.0) -> list[str]:
    """bench_speed's case as files, for timing `mocap retime` itself end to end."""
    from processing.retime.keys import write_keys

    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(5)
    t_m, p_m, t_w, w = long_take(minutes)
    anim, _, _ = make_keys(t_m, p_m, t_w, w, 0.1)
    write_keys(out / "keys.json", dataclasses.replace(anim, objects={"foot": anim.objects["obj"]}))
    write_performance(out, *kinematic_sensor(t_m, p_m, rng), "bench_retime --long-files")
    return ["mocap", "retime", str(out / "keys.json"), "--object", "foot", "--capture", str(out / "capture.npz"),
            "--calibration", str(out / "board.toml"), "--sensor", "s5", "-o", str(out / "retimed.json")]


# Hidden-case kinds of issue 14 point 8: 120 fps BVHs (every frame a key) of fast limbs,
# the performance rendered through the simulator at a speed that makes about 15 % of the
# sensor's frames clip at +-2 g. "tune": what the clipping handling was designed on;
# "test": motions, limbs and warp seeds it never saw (the figures that count).
HIDDEN = [  # file, joint, root_position, speed, set; clipped frames: see the bench's output
    ("cmu_131_02_start_walk_stop.bvh", "RightAnkle", "replace", 1.0, "tune"),
    ("bandai2_raise-up-both-hands_normal_001.bvh", "Hand_R", "replace", 1.6, "tune"),
    ("cmuiclone_006_05_basketball_forward_dribble.bvh", "CC_Base_R_Hand", "add", 0.7, "tune"),
    ("cmu_131_02_start_walk_stop.bvh", "rhand", "replace", 1.3, "test"),
    ("bandai2_raise-up-both-hands_normal_002.bvh", "Hand_L", "replace", 1.5, "test"),
    ("cmuiclone_006_05_basketball_forward_dribble.bvh", "CC_Base_L_Foot", "add", 0.7, "test"),
    ("cmuiclone_007_01_walk.bvh", "CC_Base_R_Foot", "replace", 0.7, "test"),
    ("cmuiclone_007_01_walk.bvh", "CC_Base_L_Hand", "replace", 0.7, "test"),
]
HIDDEN_FPS = 120.0
HIDDEN_ENDS = ("rest", "moving", "keys-short")  # bench_hidden's `ends`
MOVING_END_S = 0.02  # "moving", "keys-short": the performance is cut this soon after the motion's end
# (the first jolt of the actor's stop is inside it)
SHORT_KEYS_S = 0.3  # "keys-short": the keys stop this much (performance time) before the motion does
HIDDEN_SEEDS = {"tune": 101, "test": 202}  # warps of the test set are drawn from another seed
CACHE = Path("/tmp/bench_retime_cache")


def at_120(m):
    """The motion at 120 fps. A 30 or 60 fps file is up-sampled smoothly (a rotation spline
    per joint, a cubic spline per position channel): slerp between frames 4 or 2 steps apart
    would put an acceleration spike at every source frame, clipping that no limb makes."""
    from scipy.spatial.transform import RotationSpline

    from scipy.spatial.transform import Rotation

    from processing.bvh import Motion

    if abs(m.fps - HIDDEN_FPS) < 0.01:
        return m
    u = np.arange(0.0, m.duration_s + 1e-9, 1 / HIDDEN_FPS)
    frames = CubicSpline(m.times, m.frames, axis=0)(u)
    col = 0
    for j in m.joints:
        order = j.rotation_order
        if order:
            idx = [col + j.channels.index(f"{a}rotation") for a in order]
            r = RotationSpline(m.times, Rotation.from_euler(order, m.frames[:, idx], degrees=True))(u)
            e = np.unwrap(r.as_euler(order, degrees=True), period=360.0, axis=0)
            frames[:, idx] = e + 360.0 * np.round((m.frames[0, idx] - e[0]) / 360.0)
        col += len(j.channels)
    return Motion(m.joints, 1 / HIDDEN_FPS, frames, m.root_position)


def hidden_performance(name: str, joint: str, rp: str, speed: float, board_seed: int = 7):
    """The decoded frames of the motion (at 120 fps) played at `speed` by a sensor at `joint`,
    cached; returns (frames, motion start on the take's clock, the 120 fps motion)."""
    from processing.core.decoder import DecoderSettings, decode
    from processing.core.frames import Frames
    from processing.simulate import render_take
    from processing.simulate.scenes import TakeTimeline

    m = at_120(read_bvh(DATA / name, root_position=rp))
    CACHE.mkdir(exist_ok=True)
    f = CACHE / f"{name}.{joint}.{speed}.{board_seed}.v2.npz"
    tl = TakeTimeline()
    if not f.exists():
        k = m.index(joint)
        while np.linalg.norm(m.joints[k].offset) < 1e-9:
            k = m.joints[k].parent
        bone = f"{m.joints[m.joints[k].parent].name}->{m.joints[k].name}"
        take = render_take(m, [bone] * 5, speed=speed, board_seed=board_seed, fraction=1.0,
                           unit_m=unit_m(name), timeline=tl)
        fr = decode(take.audio, DecoderSettings(sample_rate_hz=take.fs))
        np.savez(f, **{k_: getattr(fr, k_) for k_ in ("seq", "time_s", "values", "locked", "clipped", "suspect")})
    z = np.load(f)
    return Frames(**{k_: z[k_] for k_ in z.files}), tl.motion_start, m


def bench_hidden(warps: int = 3, which: str = "test", settings: RetimeSettings = RetimeSettings(),
                 verbose: bool = True, only: str | None = None, ends: str = "rest"):
    """Issue 14 point 8's kind of case, through the command's own steps (keys from the BVH
    by forward kinematics, the performance from decoded frames and the board calibration).
    Errors in frames at the BVH's 120 fps; the last key's error in ms. `ends` (HIDDEN_ENDS):
    what follows the keys' last frame in the performance."""
    from processing.retime import performance
    from processing.retime.apply import resample_motion
    from processing.retime.keys import object_path_from_bvh

    rows = []
    rng = np.random.default_rng(HIDDEN_SEEDS[which])
    cal = board_calibration(7)
    for name, joint, rp, speed, kind in HIDDEN:
        if kind != which or (only and only not in name + joint):
            continue
        frames, start, m = hidden_performance(name, joint, rp, speed)
        T = m.duration_s / speed  # the action's length in the performance
        lead_out = LEAD_S if ends == "rest" else MOVING_END_S
        perf = performance.from_frames(frames, cal, "s1").cut(start - LEAD_S, start + T + lead_out)
        clip = float(np.mean(performance.saturated(perf.acc_g).any(axis=1)))
        for wk in range(warps):
            t_w, w = smooth_warp(T, rng)
            s_k = np.arange(0.0, w[-1], 1 / HIDDEN_FPS)  # the animator's frames
            if ends == "keys-short":
                s_k = s_k[np.interp(s_k, w, t_w) <= T - SHORT_KEYS_S]
            true = start + np.interp(s_k, w, t_w)  # their true performance times
            keys = resample_motion(m, speed * (true - start), 1 / HIDDEN_FPS)
            t0 = time.perf_counter()
            try:
                path = object_path_from_bvh(keys, joint, settings.rate_hz, unit_m(name), "y")
                curves = curves_for(path, perf, settings)
                tm = retime(curves, settings).time_map
                signed = (tm(s_k) - true) * HIDDEN_FPS
                err, status = np.abs(signed), "ok"
            except MocapError as e:
                err, signed, status = np.full(s_k.size, np.nan), np.full(s_k.size, np.nan), f"failed: {e}"
            rows.append(dict(case=f"{name.split('.')[0]}:{joint}@{speed}", warp=wk, clipped=clip,
                             median=float(np.median(err)), p95=float(np.percentile(err, 95)),
                             max=float(np.max(err)), last_ms=float(err[-1] / HIDDEN_FPS * 1000),
                             last_signed_ms=float(signed[-1] / HIDDEN_FPS * 1000),
                             first_signed_ms=float(signed[0] / HIDDEN_FPS * 1000),
                             err=err, status=status, seconds=time.perf_counter() - t0))
            if verbose:
                r_ = rows[-1]
                print(f"{r_['case']:64s} clip {clip:4.0%} w{wk} med {r_['median']:6.2f} p95 {r_['p95']:6.2f} "
                      f"max {r_['max']:6.1f} first {r_['first_signed_ms']:+6.0f} last {r_['last_signed_ms']:+6.0f} ms "
                      f"{status[:50]}", flush=True)
    e = np.concatenate([r["err"] for r in rows])
    return dict(set=which, cases=len(rows), failed=sum(r["status"] != "ok" for r in rows),
                clipped_frames=float(np.mean([r["clipped"] for r in rows])),
                median=float(np.nanmedian(e)), p95=float(np.nanpercentile(e, 95)), worst=float(np.nanmax(e)),
                worst_case_median=float(max(r["median"] for r in rows)),
                last_key_median_ms=float(np.median([r["last_ms"] for r in rows])),
                last_key_worst_ms=float(max(r["last_ms"] for r in rows)),
                last_key_signed_median_ms=float(np.median([r["last_signed_ms"] for r in rows])))


def write_long_bvh(out: Path, minutes: float = 10.0, fps: float = 30.0) -> list[str]:
    """A 10-minute BVH retime as files: CMU 131 (31 joints) played forwards and backwards in
    turn, keyed through long_take's slow warp at `fps` (every frame a key; 30: a keyed
    animation's export); the performance is its right ankle's kinematic sensor on the true
    timing. Returns the `mocap retime` command line."""
    from processing.bvh import Motion, write_bvh
    from processing.retime.apply import resample_motion

    out.mkdir(parents=True, exist_ok=True)
    m = read_bvh(DATA / "cmu_131_02_start_walk_stop.bvh")
    t_long, p_long, t_w, w = long_take(minutes)
    reps = -(-(len(t_long) - 1) // (m.n_frames - 1))
    rows = [m.frames if k % 2 == 0 else m.frames[::-1] for k in range(reps)]
    frames = np.concatenate([rows[0]] + [r[1:] for r in rows[1:]])[:len(t_long)]
    long_m = Motion(m.joints, m.frame_time, frames)
    s = np.arange(0.0, w[-1], 1 / fps)  # the animator's frames
    write_bvh(out / "keys.bvh", resample_motion(long_m, np.interp(s, w, t_w), 1 / fps))
    rng = np.random.default_rng(5)
    write_performance(out, *kinematic_sensor(t_long, p_long, rng), "bench_retime --long-bvh")
    return long_bvh_command(out)


def long_bvh_command(out: Path) -> list[str]:
    return ["retime", str(out / "keys.bvh"), "--object", "RightAnkle", "--unit-m", str(UNIT_M["cmu_131"]),
            "--capture", str(out / "capture.npz"), "--calibration", str(out / "board.toml"), "--sensor", "s5",
            "-o", str(out / "retimed.bvh")]


def profile_long_bvh(out: Path, repeats: int = 3) -> dict:
    """`mocap retime` of write_long_bvh's files: the wall time of the command (a fresh
    process each run), and in-process the split by stage, the same calls as the command."""
    import subprocess

    from processing.bvh import write_bvh
    from processing.retime import apply, performance
    from processing.retime.keys import object_path_from_bvh
    from processing.retime.pipeline import RetimeSettings

    argv = write_long_bvh(out) if not (out / "keys.bvh").exists() else long_bvh_command(out)
    walls, cpus = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
        subprocess.run([sys.executable, "-m", "processing.cli", *argv], check=True, cwd=ROOT,
                       stdout=subprocess.DEVNULL)
        c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        walls.append(time.perf_counter() - t0)
        cpus.append(c1.ru_utime + c1.ru_stime - c0.ru_utime - c0.ru_stime)
    settings = RetimeSettings()
    runs = {"wall": [], "cpu": []}
    for kind, clock in (("wall", time.perf_counter), ("cpu", time.process_time)):
        for _ in range(repeats):
            st, t0 = {}, clock()

            def lap(stage):
                nonlocal t0
                t1 = clock()
                st[stage], t0 = t1 - t0, t1

            m = read_bvh(out / "keys.bvh")
            lap("read BVH")
            path = object_path_from_bvh(m, "RightAnkle", settings.rate_hz, UNIT_M["cmu_131"], "y")
            lap("forward kinematics + key grid")
            perf = performance.from_capture(out / "capture.npz", out / "board.toml", "s5")
            lap("read capture")
            tm = retime(curves_for(path, perf, settings), settings).time_map
            lap("curves + DTW + map")
            new, _ = apply.retime_bvh(m, tm, perf.span)
            lap("resample BVH")
            write_bvh(out / "retimed_inproc.bvh", new)
            lap("write BVH")
            runs[kind].append(st)
    med = {kind: {k: round(float(np.median([r[k] for r in rs])), 3) for k in rs[0]} for kind, rs in runs.items()}
    return dict(frames=int(m.n_frames), fps=float(m.fps), sensor_frames=int(len(perf.time_s)),
                command_wall_s=walls, command_cpu_s=cpus, command_wall_median_s=float(np.median(walls)),
                command_cpu_median_s=float(np.median(cpus)), split_median_s=med)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--warps", type=int, default=4, help="time warps per motion and joint")
    ap.add_argument("--key-step", type=float, default=0.1, help="animator key spacing, s")
    ap.add_argument("--json", help="write the summary here")
    ap.add_argument("--sensor", choices=("kinematic", "rendered"), default="kinematic",
                    help="the performance: specific force from the kinematics, or rendered+decoded+calibrated")
    ap.add_argument("--pair", action="store_true", help="raise-up 001 keys vs 002 performance")
    ap.add_argument("--speed", type=float, metavar="MINUTES", help="time one long take")
    ap.add_argument("--long-files", metavar="DIR", help="write the 10-minute case as files and print the command")
    ap.add_argument("--long-bvh", metavar="DIR", help="time `mocap retime` of a 10-minute 120 fps BVH (files "
                    "written there on the first run), with the split by stage")
    ap.add_argument("--pace", type=float, default=1.0,
                    help="the keys' overall pace: 4 = a slow-motion (quarter speed) capture retimed to real time")
    ap.add_argument("--methods", help="comma-separated subset of " + ", ".join(METHODS))
    ap.add_argument("--hidden", choices=("tune", "test"), help="issue 14 point 8's cases: 120 fps BVH keys, "
                    "fast limbs rendered with clipping")
    ap.add_argument("--only", help="--hidden: only cases whose file:joint contains this")
    ap.add_argument("--hold", type=float, default=RetimeSettings().key_hold_s,
                    help="--hidden: RetimeSettings.key_hold_s (0: the keyed curve ends at the keys)")
    ap.add_argument("--hold-mode", default=RetimeSettings().hold, choices=("still", "always", "never"),
                    help="--hidden: RetimeSettings.hold (how much of --hold each end of the keys gets)")
    ap.add_argument("--ends", default="rest", choices=HIDDEN_ENDS,
                    help="--hidden: rest: the performance rests 0.4 s past the keys; moving: it ends with "
                         "them, mid-motion; keys-short: the keys end 0.3 s before the motion does")
    ap.add_argument("--saturation", default="cap", choices=("cap+weight", "cap", "weight", "ignore"),
                    help="--hidden: how saturated sensor samples are handled (RetimeSettings.saturation)")
    ap.add_argument("--ablation", action="store_true", help="the DTW method with one choice changed at a time")
    args = ap.parse_args(argv)
    if args.hidden:
        settings = RetimeSettings(saturation=args.saturation, key_hold_s=args.hold, hold=args.hold_mode)
        print(json.dumps(bench_hidden(args.warps, args.hidden, settings, only=args.only, ends=args.ends), indent=1))
        return 0
    if args.long_bvh:
        print(json.dumps(profile_long_bvh(Path(args.long_bvh)), indent=1))
        return 0
    if args.long_files:
        print(" ".join(write_long_take(Path(args.long_files))))
        return 0
    if args.ablation:
        ablation(args.warps, args.sensor)
        return 0
    if args.pair:
        print(json.dumps({j: bench_pair(j, sensor=args.sensor) for j in ("Hand_R", "Hand_L")}, indent=1))
        return 0
    if args.speed:
        print(json.dumps(bench_speed(args.speed), indent=1))
        return 0
    methods = {k: v for k, v in METHODS.items() if not args.methods or k in args.methods.split(",")}
    rows = bench_cases(args.warps, args.key_step, methods, sensor=args.sensor, pace=args.pace)
    s = summary(rows, methods)
    print(table(rows, methods))
    print(json.dumps(s, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps(s, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
