"""Per-sensor dynamic compensation against the plain tilt, sensor by sensor (issue 15).

For the shared board7 takes (broad: real BROAD accelerometer trials; raise/walk at
natural and slow speed) and for takes the simulator renders from every BVH in
../shared/data/bvh at natural speed (cases the compensation was not tuned on), prints the
limb elevation rms per sensor (../shared/tools/score_orient.py) for the plain tilt with
smoothing (`--dynamic none --smooth 9,3`), the default compensation with the same
smoothing, and on broad the 2006 method; then the simulator cases of
tests/processing/test_orient_dynamic.py (shaking, translation, clipping at 2 g).

    .venv/bin/python tools/bench_dynamic.py [--quick] [--holdout]  # holdout: the held-out renders instead
    .venv/bin/python tools/bench_dynamic.py --joint   # `mocap process`, full_body, compensate vs joint
        [--holdout]  # the held-out renders (half speed, other boards) instead
        [--clipped]  # renders whose line-in clips (recorder gain 0.75 fs/V, boards 51-55) instead
    .venv/bin/python tools/bench_dynamic.py --long    # a 10-minute take: orient stage, compensate vs joint
    .venv/bin/python tools/bench_dynamic.py --explain # what explains the walk's readings (source BVH)
    .venv/bin/python tools/bench_dynamic.py --stretches "board7 walk_slowwarp" 3  # where s3 loses
    .venv/bin/python tools/bench_dynamic.py --variants  # the table's summary for other settings
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tools"))
sys.path.insert(0, str(ROOT / "tests/processing"))
SHARED = ROOT / "../shared"

from bench_orient import BONES, _decode_ours, paper, score  # noqa: E402
from processing.commands.calibrate_range import calibrate  # noqa: E402
from processing.directions import write_directions  # noqa: E402
from processing.orient import OrientSettings, orient_take  # noqa: E402
from processing.core.dynamic import CompensationSettings  # noqa: E402
from processing.smoothing import Smoothing  # noqa: E402

SMOOTH = Smoothing(9, 3)
NO_FLICK = CompensationSettings(flick_r2=(1.0, 1.0))  # the compensation before the flick test (18 Dec)
VARIANTS = {"plain tilt + smoothing": OrientSettings(dynamic="none", smoothing=SMOOTH),
            "compensated + smoothing": OrientSettings(smoothing=SMOOTH)}
MAIN_TABLE = {**VARIANTS, "compensated, no flick test": OrientSettings(smoothing=SMOOTH, compensation=NO_FLICK)}


def _fmt(v):
    return "[" + ", ".join(f"{x:.2f}" for x in v) + "]"


def takes(work: Path, quick: bool):
    from processing.bvh import read_bvh
    from processing.simulate import render_range, render_take

    t = SHARED / "data/takes"
    for n in ("broad", "raise_slow", "walk_slowwarp", "raise_natural", "walk_natural"):
        yield f"board7 {n}", t / "board7_range.wav", t / f"board7_take_{n}.wav", t / f"board7_take_{n}.truth.json"
    bvhs = sorted((SHARED / "data/bvh").glob("*.bvh"))
    for i, path in enumerate(bvhs[:2] if quick else bvhs):
        seed = 11 + i
        r = render_range(board_seed=seed).write(work, f"range{seed}")
        tk = render_take(read_bvh(path), BONES[path.name.split("_")[0]], speed=1.0, board_seed=seed,
                         source=path.name).write(work, f"take{seed}")
        yield f"{path.stem}@1", r["wav"], tk["wav"], tk["truth_json"]


def held_out(work: Path):
    """Takes the joint fit's settings were not chosen on: every BVH at half speed (boards
    31-35) and at natural speed on other boards (41-45)."""
    from processing.bvh import read_bvh
    from processing.simulate import render_range, render_take

    for i, path in enumerate(sorted((SHARED / "data/bvh").glob("*.bvh"))):
        for speed, seed in ((0.5, 31 + i), (1.0, 41 + i)):
            r = render_range(board_seed=seed).write(work, f"range{seed}")
            tk = render_take(read_bvh(path), BONES[path.name.split("_")[0]], speed=speed, board_seed=seed,
                             source=path.name).write(work, f"take{seed}")
            yield f"{path.stem}@{speed:g} board {seed}", r["wav"], tk["wav"], tk["truth_json"]


CLIPPING_GAIN_FS_PER_V = 0.75  # a sensor's 2 g rail then reaches the line-in's full scale: ~10-20 % of a walk's cycles clip


def clipping(work: Path):
    """Takes whose line-in clips now and then (the decoder flags those cycles): every BVH at
    natural speed on boards 51-55, range and take recorded with a gain that reaches full scale."""
    from processing.bvh import read_bvh
    from processing.simulate import render_range, render_take
    from processing.simulate.settings import LineInSettings

    st = LineInSettings(gain_fs_per_v=CLIPPING_GAIN_FS_PER_V)
    for i, path in enumerate(sorted((SHARED / "data/bvh").glob("*.bvh"))):
        seed = 51 + i
        r = render_range(board_seed=seed, settings=st).write(work, f"range{seed}")
        tk = render_take(read_bvh(path), BONES[path.name.split("_")[0]], speed=1.0, board_seed=seed, settings=st,
                         source=path.name).write(work, f"take{seed}")
        yield f"{path.stem}@1 board {seed} clipping", r["wav"], tk["wav"], tk["truth_json"]


def joint(work: Path, quick: bool = False, holdout: bool = False, clipped: bool = False,
          rig: str = "full_body"):
    """The shared natural and slow takes, then the rendered takes of every BVH at natural
    speed (boards 11-15, not tuned on), through `mocap process` (full_body rig, or `rig`; the
    truth's pose intervals), [orient] dynamic = compensate and = joint: overall and per-sensor
    rms. holdout: the takes of `held_out` instead; clipped: those of `clipping`."""
    from processing.calibfile import write_board
    from processing.take import process_take


    print("| take | dynamic | elevation rms | per sensor | still rms | orient stage s |")
    print("|---|---|---|---|---|---|")
    boards = {}
    cases = clipping(work) if clipped else held_out(work) if holdout else takes(work, quick)
    for name, rng_wav, tk, tj in cases:
        if name == "board7 broad":
            continue  # BROAD trials: no rig (sensors held, not worn)
        truth = json.loads(Path(tj).read_text())
        if clipped:
            print(f"| {name}: {int(_decode_ours(tk).clipped.sum())} cycles clipped | | | | | |")
        if rng_wav not in boards:
            boards[rng_wav] = work / f"board{len(boards)}.toml"
            write_board(boards[rng_wav], calibrate(_decode_ours(rng_wav)), Path(rng_wav).name)
        for mode in ("compensate", "joint"):
            folder = work / f"{name.replace(' ', '_')}_{mode}"
            folder.mkdir()
            (folder / "take.wav").symlink_to(Path(tk).resolve())
            (folder / "take.toml").write_text(
                f'range = "{boards[rng_wav]}"\nrig = "{rig}"\npose_a = {list(truth["pose_a_s"])}\n'
                f'pose_b = {list(truth["pose_b_s"])}\n[orient]\ndynamic = "{mode}"\n')
            t0 = time.perf_counter()
            res = process_take(folder, progress=None)
            el = time.perf_counter() - t0
            sc = score(tj, res.outputs["directions"])
            print(f"| {name} | {mode} | {sc['elev_rms_deg']:.3f} | {_fmt(sc['elev_rms_per_sensor'])} | "
                  f"{sc['still_rms_deg']:.3f} | {el:.1f} |", flush=True)


def long_take(minutes: float = 10.0, repeats: int = 3):
    """The take workflow's orient stage on a 10-minute take: board7's walk at natural speed
    (decoded frames, 16.5 s) looped end to end, the cycle count and clock carried on; the
    per-sensor path alone, then with the joint fit (full_body rig). Median of `repeats`."""
    import os
    from processing.core.frames import Frames
    from processing.jointfit import fit_take
    from processing.orient import calibrate_poses
    from processing.rig import load_rig

    t = SHARED / "data/takes"
    truth = json.loads((t / "board7_take_walk_natural.truth.json").read_text())
    cal = calibrate(_decode_ours(t / "board7_range.wav"))
    one = _decode_ours(t / "board7_take_walk_natural.wav")
    period_s = float(one.time_s[-1] - one.time_s[0]) + float(np.median(np.diff(one.time_s)))
    period_seq = int(one.seq[-1] - one.seq[0]) + 1
    k = int(np.ceil(minutes * 60 / period_s))
    fr = Frames(np.concatenate([one.seq + i * period_seq for i in range(k)]),
                np.concatenate([one.time_s + i * period_s for i in range(k)]),
                np.tile(one.values, (k, 1)), np.tile(one.locked, k), np.tile(one.clipped, k),
                np.tile(one.suspect, k), np.tile(one.polarity_uncertain, k))
    g = fr[fr.good]
    mount, _ = calibrate_poses(g.time_s, cal.apply(g.values), truth["pose_a_s"], truth["pose_b_s"])
    rig = load_rig("full_body")
    per, joint = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        d, _ = orient_take(fr, cal, OrientSettings(), mountings=mount)
        t1 = time.perf_counter()
        fit_take(fr, cal, mount, d, rig)
        per.append(t1 - t0)
        joint.append(time.perf_counter() - t1)
    print(f"take: {k} x board7 walk_natural = {k * period_s / 60:.1f} min, {len(g)} good frames; "
          f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}")
    print(f"per-sensor path s: {_fmt(per)}, median {np.median(per):.1f}")
    print(f"joint fit s: {_fmt(joint)}, median {np.median(joint):.1f}; orient stage with the joint fit, "
          f"median {np.median(np.add(per, joint)):.1f} s")


def _explain_readings(name: str = "walk_natural"):
    """The shared take's calibrated limb-frame readings (as the joint fit gets them) against
    what its source BVH's full motion makes each sensor read, on the true time alignment."""
    from processing.bvh import BVH_TO_WORLD, read_bvh
    from processing.core.orientation import limb_force
    from processing.orient import calibrate_poses
    from processing.simulate.scenes import CMU_UNIT_M, motion_limbs
    from scipy.interpolate import CubicSpline
    from scipy.spatial.transform import Rotation, RotationSpline

    t = SHARED / "data/takes"
    truth = json.loads((t / f"board7_take_{name}.truth.json").read_text())
    cal = calibrate(_decode_ours(t / "board7_range.wav"))
    fr = _decode_ours(t / f"board7_take_{name}.wav")
    fr = fr[fr.good]
    f = cal.apply(fr.values)
    mount, _ = calibrate_poses(fr.time_s, f, truth["pose_a_s"], truth["pose_b_s"])
    mo = read_bvh(SHARED / "data/bvh" / truth["source"])
    joint, bone, limb, _ = motion_limbs(mo, BONES["cmu"], CMU_UNIT_M, 0.6)
    tm = truth["motion_start_s"] + mo.times / truth.get("speed", 1.0)
    sel = (fr.time_s > tm[0] + 0.1) & (fr.time_s < tm[-1] - 0.1)
    ts, fs = fr.time_s[sel], limb_force(f, mount)[sel]
    hips = (BVH_TO_WORLD @ mo.world_transforms()[0][:, 0].T).T * CMU_UNIT_M
    return ts, fs, joint, bone, limb, tm, hips


def explain(name: str = "walk_natural"):
    """Median reading residual (g) per sensor of candidate models of the shared walk, then
    the joint fit's own model at the TRUE rotations (root term and levers by least squares)."""
    import scipy.sparse as sp
    from scipy.interpolate import CubicSpline
    from scipy.sparse.linalg import lsqr
    from scipy.spatial.transform import Rotation, RotationSpline
    from processing.core.dynamic import G_M_S2
    from processing.jointfit import _design

    ts, fs, joint, bone, limb, tm, hips = _explain_readings(name)
    ez = np.array([0.0, 0.0, 1.0])
    rot = [RotationSpline(tm, Rotation.from_quat(limb[:, k]))(ts) for k in range(5)]

    def reads(acc, roll):  # world acceleration (n, 5, 3) m/s2 -> limb-frame readings, g
        return np.stack([(rot[k] * Rotation.from_euler("x", roll[k])).inv().apply(ez + acc[:, k] / G_M_S2)
                         for k in range(5)], 1)

    def med(p):
        return np.median(np.linalg.norm(p - fs, axis=-1), 0)

    acc = lambda x, dt=0.0: CubicSpline(tm, x, axis=0)(ts + dt, 2)  # noqa: E731
    full = acc(joint + 0.6 * bone)
    # The limb frame's roll about the bone is a convention (pose A's): one constant per sensor.
    grid = np.radians(np.arange(0, 360, 2))
    roll = [grid[np.argmin([med(reads(full, np.full(5, a)))[k] for a in grid])] for k in range(5)]
    print("| model of the readings | median residual g [s1..s5] |\n|---|---|")
    rows = [("gravity only", np.zeros_like(full))]
    rows += [(f"full motion (root translation, all joints), sensor {fr:.1f} along its bone",
              acc(joint + fr * bone)) for fr in (0.0, 0.3, 0.5, 0.6, 0.7, 1.0)]
    rows += [("same, 0.6, acceleration by two np.gradient (no spline)",
              np.stack([np.interp(ts, tm, np.gradient(np.gradient(x, tm), tm)) for x in
                        (joint + 0.6 * bone).reshape(len(tm), -1).T], 1).reshape(len(ts), 5, 3)),
             ("same, 0.6, read 8 ms late", acc(joint + 0.6 * bone, -0.008)),
             ("0.6, without the root's translation", acc(joint + 0.6 * bone - hips[:, None])),
             ("0.6, own bone only (joint held still)", acc(0.6 * bone))]
    for label, a in rows:
        print(f"| {label} | {_fmt(med(reads(a, roll)))} |")
    hip_a, joint_a = acc(hips), acc(joint)
    rms = lambda v: np.sqrt(np.mean(np.sum(v ** 2, -1), 0))  # noqa: E731
    print(f"\nBVH: the hips' acceleration {rms(hip_a):.2f} m/s^2 rms; each sensor's joint's minus the "
          f"hips', g rms: {_fmt(rms(joint_a - hip_a[:, None]) / G_M_S2)}")
    # The joint fit's model at the true rotations: A_s = a_root + sum_anc l_b d_b'' + lever l_s d_s''.
    a_meas = np.stack([((rot[k] * Rotation.from_euler("x", roll[k])).apply(fs[:, k]) - ez) * G_M_S2
                       for k in range(5)], 1)
    d = bone / np.linalg.norm(bone, axis=-1, keepdims=True)
    dd = CubicSpline(tm, d, axis=0)(ts, 2)
    rig_l = np.array([0.30, 0.27, 0.30, 0.44, 0.42])  # full_body: upper arm, forearm, upper arm, thigh, shin
    true_l = np.linalg.norm(bone, axis=-1).mean(0)
    n = len(ts)

    def fit(anc, length, knot):
        b, kb = (sp.identity(n, format="csr"), n) if knot is None else _design(ts, knot, deriv=1)
        blocks, y = [], []
        for k in range(5):
            for i in range(3):
                row = [b if j == i else None for j in range(3)]
                lev = np.zeros((n, 5))
                lev[:, k] = length[k] * dd[:, k, i]
                blocks.append(row + [sp.csr_matrix(lev)])
                y.append(a_meas[:, k, i] - sum(length[j] * dd[:, j, i] for j in anc[k]))
        m, y = sp.bmat(blocks, format="csr"), np.concatenate(y)
        r = (y - m @ lsqr(m, y, damp=1e-3)[0]).reshape(5, 3, n)
        return np.median(np.linalg.norm(r, axis=1), 1) / G_M_S2

    rig = [[], [0], [], [], [3]]  # the full_body rig: s3 on the left upper arm, no sensed parent
    hand = [[], [0], [0, 1], [], [3]]  # the take's truth: s3 on the right hand, below s1 and s2
    print(f"\nAt the true rotations (truth 'direction' = the BVH's bones), root acceleration and levers "
          f"by least squares; BVH bone lengths {_fmt(true_l)} m:\n\n| chain, lengths | root term | "
          "median residual g [s1..s5] |\n|---|---|---|")
    for label, anc, length in (("full_body rig", rig, rig_l), ("s3 on the right hand, BVH lengths", hand, true_l)):
        for knot, kl in ((0.25, "velocity knots 0.25 s"), (0.1, "knots 0.1 s"), (None, "free per frame")):
            print(f"| {label} | {kl} | {_fmt(fit(anc, length, knot))} |", flush=True)


STRETCH_S = 0.25  # about one burst: a flick of the hand or a heel strike
# Settings tried against the default for the summary of --variants (docs/BENCHMARKS.md).
TRIED = {"antipodal_deg 180 (before)": dict(antipodal_deg=180.0), "antipodal_deg 140": dict(antipodal_deg=140.0),
         "antipodal_deg 160": dict(antipodal_deg=160.0), "tilt_bound_k 1": dict(tilt_bound_k=1.0), "tilt_bound_k 0.5": dict(tilt_bound_k=0.5),
         "tilt_bound_k 3": dict(tilt_bound_k=3.0), "no tilt bound": dict(tilt_bound_k=0.0),
         "median_s 0": dict(median_s=0.0), "gravity_hz 2": dict(gravity_hz=2.0),
         "trust_g 0.2": dict(trust_g=0.2), "swing_window_s 0.3": dict(swing_window_s=0.3),
         "joint_distance_m 0.2": dict(joint_distance_m=0.2), "no flick test": dict(flick_r2=(1.0, 1.0)),
         "flick_window_s 0.4": dict(flick_window_s=0.4), "flick_window_s 0.6": dict(flick_window_s=0.6),
         "flick_r2 (0.7, 0.95)": dict(flick_r2=(0.7, 0.95)), "flick_turn_s 0.15": dict(flick_turn_s=0.15),
         "flick_smooth_s 0": dict(flick_smooth_s=0.0)}


def _frame_errors(tj, d):
    """Elevation error (deg) per scored frame and sensor, matched to the truth as
    ../shared/tools/score_orient.py does: (time (m,), error (m, 5))."""
    from score_orient import elevation
    tr = json.loads(Path(tj).read_text())
    tt = np.array(tr["time_s"])
    td = np.array([[[np.nan] * 3 if v is None else v for v in row] for row in tr["direction"]], float)
    j = np.clip(np.searchsorted(tt, d.time_s), 1, len(tt) - 1)
    j = np.where(np.abs(tt[j - 1] - d.time_s) < np.abs(tt[j] - d.time_s), j - 1, j)
    m = (np.abs(tt[j] - d.time_s) < 0.005) & (d.time_s > tr["motion_start_s"])
    return d.time_s[m], (elevation(d.direction) - elevation(td[j]))[m]


def stretches(take: str, sensor: int, top: int = 8):
    """The error's structure over time: the STRETCH_S stretches of one take and sensor that
    add most to the compensated estimate's mean square error over the plain tilt's."""
    sys.path.insert(0, str(SHARED / "tools"))
    work = Path(tempfile.mkdtemp(prefix="bench_dynamic_"))
    for name, rng, tk, tj in takes(work, quick=not take.startswith("board7")):
        if name != take:
            continue
        truth = json.loads(Path(tj).read_text())
        cal, fr = calibrate(_decode_ours(rng)), _decode_ours(tk)
        t, e = zip(*(_frame_errors(tj, orient_take(fr, cal, s, truth["pose_a_s"], truth["pose_b_s"])[0])
                     for s in VARIANTS.values()))
        ep, ec = e[0][:, sensor - 1], e[1][:, sensor - 1]
        add = ec ** 2 - ep ** 2
        k = np.floor((t[0] - t[0][0]) / STRETCH_S).astype(int)
        gain = np.bincount(k, np.nan_to_num(add)) / len(add)
        rms = lambda x: np.sqrt(np.nanmean(x ** 2))  # noqa: E731
        print(f"{take} s{sensor}: plain {rms(ep):.2f}, compensated {rms(ec):.2f} deg rms; mean square "
              f"{np.nanmean(add):+.2f} deg^2 in all, over the {top} stretches below "
              f"{np.sort(gain)[::-1][:top].sum():+.2f}\n")
        print("| from s | plain rms (mean) | compensated rms (mean) | adds deg^2 to the take's mean square |")
        print("|---|---|---|---|")
        for i in np.argsort(gain)[::-1][:top]:
            m = k == i
            print(f"| {t[0][m][0]:.2f} | {rms(ep[m]):.2f} ({np.nanmean(ep[m]):+.2f}) | "
                  f"{rms(ec[m]):.2f} ({np.nanmean(ec[m]):+.2f}) | {gain[i]:+.3f} |")
        return 0
    print(f"no take named {take!r}; expected one of the default table's names")
    return 2


def variants():
    """The default table for each of TRIED: broad per sensor, walk_slowwarp s3, the largest
    change of any other row's sensor against the default, the largest against the plain tilt."""
    sys.path.insert(0, str(SHARED / "tools"))
    from test_orient_dynamic import _rms, _take
    work = Path(tempfile.mkdtemp(prefix="bench_dynamic_"))
    cases, cals = [], {}
    for name, rng, tk, tj in takes(work, False):
        if rng not in cals:
            cals[rng] = calibrate(_decode_ours(rng))
        cases.append((name, cals[rng], _decode_ours(tk), tj, json.loads(Path(tj).read_text())))
    eye = np.tile(np.eye(3), (5, 1, 1))
    sims = {kind: _take(kind) for kind in ("translation", "shaking", "clipping")}

    def table(s):
        r = {n: np.sqrt(np.nanmean(_frame_errors(tj, orient_take(fr, cal, s, tr["pose_a_s"], tr["pose_b_s"])[0])[1]
                                   ** 2, 0)) for n, cal, fr, tj, tr in cases}
        r.update({f"simulator: {k}": _rms(orient_take(fr, cal, s, mountings=eye)[0].direction, tru)
                  for k, (fr, cal, tru, _) in sims.items()})
        return r

    plain, base = (table(s) for s in VARIANTS.values())
    print("| settings | board7 broad | walk_slowwarp s3 | worst other sensor vs default | "
          "worst sensor vs plain tilt (take) | simulator, worst sensor vs plain |")
    print("|---|---|---|---|---|---|")
    for label, kw in [("default", {})] + list(TRIED.items()):
        r = base if not kw else table(OrientSettings(smoothing=SMOOTH, compensation=CompensationSettings(**kw)))
        other = max((np.max(r[n] - base[n]), n) for n in r if n not in ("board7 broad", "board7 walk_slowwarp"))
        vs = max((np.max(r[n] - plain[n]), n) for n in r)
        sim = [np.max(r[n] - plain[n]) for n in r if n.startswith("simulator")]
        print(f"| {label} | {_fmt(r['board7 broad'])} | {r['board7 walk_slowwarp'][2]:.2f} | "
              f"{other[0]:+.2f} ({other[1]}) | {vs[0]:+.2f} ({vs[1]}) | {_fmt(sim)} |", flush=True)
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two BVH files only")
    ap.add_argument("--joint", action="store_true", help="the joint fit through mocap process")
    ap.add_argument("--holdout", action="store_true", help="the held-out renders (with --joint or without)")
    ap.add_argument("--clipped", action="store_true", help="with --joint: renders whose line-in clips")
    ap.add_argument("--rig", default="full_body", help="with --joint: the rig the takes are processed with")
    ap.add_argument("--long", action="store_true", help="a 10-minute take's orient stage (timing)")
    ap.add_argument("--explain", action="store_true", help="what explains the walk's readings")
    ap.add_argument("--stretches", nargs=2, metavar=("TAKE", "SENSOR"),
                    help="where one take's sensor loses against the plain tilt, stretch by stretch")
    ap.add_argument("--variants", action="store_true", help="the table's summary for other settings")
    a = ap.parse_args(argv)
    if a.stretches:
        return stretches(a.stretches[0], int(a.stretches[1]))
    if a.variants:
        return variants()
    if a.explain:
        explain()
        return 0
    if a.long:
        long_take()
        return 0
    work = Path(tempfile.mkdtemp(prefix="bench_dynamic_"))
    if a.joint:
        joint(work, a.quick, a.holdout, a.clipped, a.rig)
        return 0
    t0 = time.time()
    print("| take | " + " | ".join(MAIN_TABLE) + " | 2006 | worst sensor, compensated - plain |")
    print("|---|---|---|---|---|---|")
    cals = {}
    for name, rng, tk, tj in held_out(work) if a.holdout else takes(work, a.quick):
        truth = json.loads(Path(tj).read_text())
        if rng not in cals:
            cals[rng] = calibrate(_decode_ours(rng))
        fr = _decode_ours(tk)
        res = []
        for s in MAIN_TABLE.values():
            d, _ = orient_take(fr, cals[rng], s, truth["pose_a_s"], truth["pose_b_s"])
            csv = work / "d.csv"
            write_directions(csv, d)
            res.append(np.array(score(tj, csv)["elev_rms_per_sensor"]))
        p06 = ""
        if name == "board7 broad":
            paper(rng, tk, truth, work / "p.csv")
            p06 = _fmt(score(tj, work / "p.csv")["elev_rms_per_sensor"])
        print(f"| {name} | {_fmt(res[0])} | {_fmt(res[1])} | {_fmt(res[2])} | {p06} | {np.max(res[1] - res[0]):+.2f} |",
              flush=True)
    from test_orient_dynamic import _rms, _take
    eye = np.tile(np.eye(3), (5, 1, 1))
    for kind in ("translation", "shaking", "clipping"):
        fr, cal, tru, _ = _take(kind)
        res = [_rms(orient_take(fr, cal, s, mountings=eye)[0].direction, tru) for s in MAIN_TABLE.values()]
        print(f"| simulator: {kind} | {_fmt(res[0])} | {_fmt(res[1])} | {_fmt(res[2])} | | {np.max(res[1] - res[0]):+.2f} |")
    print(f"\n{time.time() - t0:.0f} s; work dir {work}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
