#!/usr/bin/env python3
"""Two-pass retiming benchmark (docs/BENCHMARKS.md, "Two-pass retiming").

    tools/bench_twopass.py [--work DIR] [--only shared,sim,kinds,kinds-cycle,walk-seeds,keyed,keyed-extra,keyed-shared,speed] [--quick] [--seed-offset K]

- shared: the two shared pairs (../shared/data/takes, README "Two-pass pairs");
- sim: simulator pairs of other motions: slowdown wandering 2x-8x with a pause, idle time
  in the natural take, one pair whose natural take comes from an inverting 44.1 kHz recorder
  (`--seed-offset K`: the same motions rendered with seeds + K);
- kinds: simulator pairs of the shared pairs' two kinds on other motions and seeds (a uniform
  4x slow pass like the raise, a slowdown wandering over 3x-5.5x without pauses like the
  slowwarp walk, no idle before the natural motion): what hidden pairs of those kinds meet;
- kinds-cycle: the same pairs from a board that samples every input at the cycle's start (as
  the shared data's renderer does), read with the board file's measured slot timing and
  again with per-slot times;
- walk-seeds: the kinds' cmu 5-11 s 3-5.5x walk rendered again with seeds 71-73 (+ K), from
  per-slot and from cycle-sampling boards: how often a walk pair slips a stride;
- keyed: a keyed BVH retimed from a take rendered from the same BVH under a known smooth
  warp, against the one-sensor path (`--object --sensor s2`); keyed-extra: held-out ones;
- keyed-shared: each shared take's source BVH retimed onto it (the independent renderer),
  with the board's measured slot timing and with per-slot timing;
- speed: a 10-minute natural take against a 40-minute slow one, readings synthesised from
  the simulator's kinematics (the decoder's speed is bench_decode's), wall time and peak RSS.

Time map error: `../shared/tools/score_timemap.py` (frames at 60 fps). Elevations: rms per
sensed bone over the natural take's motion, against its truth, mean over the five bones, for
the retimed animation, the slow capture on the TRUE map, and the natural take captured directly.
"""
from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
SHARED = REPO.parent / "shared"
SCORE = SHARED / "tools" / "score_timemap.py"


def elevation(v):
    return np.degrees(np.arcsin(np.clip(v[..., 2] / np.linalg.norm(v, axis=-1), -1, 1)))


def true_u(slow_truth, nat_truth, t):
    """Slow-take time showing what the natural take shows at t."""
    src = (np.asarray(t) - nat_truth["motion_start_s"]) * nat_truth.get("speed", 1.0)
    if "tmap_out_s" in slow_truth:
        k = np.interp(src, slow_truth["tmap_src_s"], slow_truth["tmap_out_s"])
    else:
        k = src / slow_truth["speed"]
    return slow_truth["motion_start_s"] + k


def bone_elevations(pose, times):
    """(n, 5) elevation of the bone each sensor drives, at `times` (pose slerped there)."""
    from scipy.spatial.transform import Rotation, Slerp
    out = np.full((len(times), 5), np.nan)
    t = np.clip(times, pose.times_s[0], pose.times_s[-1])
    for b, bone in enumerate(pose.rig.bones):
        if bone.sensor:
            r = Slerp(pose.times_s, Rotation.from_quat(pose.rotations[:, b]))(t)
            out[:, int(bone.sensor[1:]) - 1] = elevation(r.apply(bone.rest))
    return out


def score_map(slow_truth_path, nat_truth_path, map_path):
    r = subprocess.run([sys.executable, str(SCORE), str(slow_truth_path), str(nat_truth_path), str(map_path)],
                       capture_output=True, text=True)
    return json.loads(r.stdout) if r.returncode == 0 else {"error": r.stderr.strip()}


def evaluate_pair(name, slow_dir, nat_dir, slow_truth_path, nat_truth_path, work: Path) -> dict:
    from processing.commands._retime_twopass import write_map
    from processing.retime import take_signals
    from processing.retime.takes import retime_signals

    st, nt = (json.loads(Path(p).read_text()) for p in (slow_truth_path, nat_truth_path))
    t0 = time.perf_counter()
    slow = take_signals.load(slow_dir)
    nat = take_signals.load(nat_dir)
    t1 = time.perf_counter()
    res = retime_signals(slow, nat)
    t2 = time.perf_counter()
    map_path = work / f"{name}.timemap.csv"
    write_map(map_path, res.match)
    sc = score_map(slow_truth_path, nat_truth_path, map_path)
    # elevations over the natural take's motion, at the retimed frames' times
    tt, td = np.array(nt["time_s"]), np.array(nt["direction"], float)
    end = nt.get("motion_end_s", tt[-1])
    times = res.pose.times_s
    times = times[(times >= nt["motion_start_s"]) & (times <= end)]
    truth = np.stack([np.interp(times, tt, elevation(td[:, k])) for k in range(5)], axis=1)

    def rms(e):
        return np.sqrt(np.nanmean((e - truth) ** 2, axis=0))

    retimed = rms(bone_elevations(res.pose, times))
    on_truth = rms(bone_elevations(slow.result.pose, true_u(st, nt, times)))
    direct = rms(bone_elevations(nat.result.pose, times))
    return {"case": name, "map": sc, "retimed_deg": retimed.round(2).tolist(), "true_map_deg": on_truth.round(2).tolist(),
            "direct_deg": direct.round(2).tolist(), "retimed_mean": round(float(retimed.mean()), 2),
            "true_map_mean": round(float(on_truth.mean()), 2), "direct_mean": round(float(direct.mean()), 2),
            "beats_direct_every_bone": bool(np.all(retimed < direct)),
            "r2": round(res.match.confidence, 3), "low_confidence": res.match.low_confidence, "misplaced": round(res.match.misplaced, 3), "retime_s": round(t2 - t1, 2), "load_s": round(t1 - t0, 2)}


def shared_cases(work: Path):
    from processing.cli import main as mocap
    takes = SHARED / "data" / "takes"
    board = work / "board7.toml"
    if not board.exists():
        mocap(["calibrate-range", str(takes / "board7_range.wav"), "-o", str(board)])
    # each pair with the rig its sensors are worn as (the truth files' bones): the raises'
    # third sensor on the left upper arm (full_body), the walks' on the right hand (arm_leg)
    for slow, nat, rig in (("raise_slow", "raise_natural", "full_body"), ("walk_slowwarp", "walk_natural", "arm_leg")):
        for t in (slow, nat):
            d = work / t
            d.mkdir(exist_ok=True)
            (d / "take.toml").write_text(f'segments = ["{takes / f"board7_take_{t}.wav"}"]\nrange = "../board7.toml"\n'
                                         f'rig = "{rig}"\n')
        yield (f"shared {slow}->{nat}", work / slow, work / nat, takes / f"board7_take_{slow}.truth.json",
               takes / f"board7_take_{nat}.truth.json")


sys.path.insert(0, str(REPO / "tools"))
from bench_orient import BONES as ORIENT_BONES  # noqa: E402

# The orientation benchmark's bones, but the CMU skeleton's third sensor on the left upper
# arm, as the full_body rig has it (the shared walk wears it on the right hand).
BONES = {**ORIENT_BONES, "cmu": ["RightShoulder->RightElbow", "RightElbow->RightWrist", "LeftShoulder->LeftElbow",
                                 "RightHip->RightKnee", "RightKnee->RightAnkle"]}


def crop(motion, start_s, dur_s):
    from processing.bvh import Motion
    a = int(round(start_s * motion.fps))
    b = min(motion.n_frames, a + int(round(dur_s * motion.fps)) + 1)
    return Motion(motion.joints, motion.frame_time, motion.frames[a:b], motion.root_position)


def _rendered_pairs(work: Path, cases, folder: str):
    """(name, start_s, dur_s, PairSpec, seed) -> (the same, pair folder), rendered once."""
    from processing.bvh import read_bvh
    from processing.motions import builtin
    from processing.simulate.pairs import write_pair
    for name, start, dur, spec, seed in cases:
        if name.startswith("builtin"):
            motion, bones = builtin(name.split()[1]), None
        else:
            motion = crop(read_bvh(SHARED / "data" / "bvh" / f"{name}.bvh"), start, dur)
            bones = BONES[name.split("_")[0]]
        d = work / f"{folder}_{seed}"
        if not (d / "natural" / "natural.truth.json").exists():
            write_pair(d, motion, bones, spec, seed=seed, board_seed=seed, source=name)
        yield name, start, dur, spec, d


def _as_per_slot(case):
    """The same pair read with per-slot sample times: its board file copied with slot_timing = 1."""
    import re
    import shutil
    label, slow, nat, st, nt = case
    d = slow.parent
    alt = d.parent / f"{d.name}_perslot"
    if not alt.exists():
        shutil.copytree(d, alt, ignore=shutil.ignore_patterns(".cache", "out"))
        board = alt / "board.toml"
        text = board.read_text()
        board.write_text(re.sub(r"^slot_timing = .*$", "slot_timing = 1.0", text, flags=re.M)
                         if "slot_timing" in text else text.replace('method = ', 'slot_timing = 1.0\nmethod = ', 1))
    return f"{label}, read per slot", alt / "slow", alt / "natural", alt / "slow" / "slow.truth.json", \
        alt / "natural" / "natural.truth.json"


def _pair_paths(label, d):
    return label, d / "slow", d / "natural", d / "slow" / "slow.truth.json", d / "natural" / "natural.truth.json"


def _short(name):
    return name if name.startswith("builtin") else name.split("_")[0]


def sim_cases(work: Path, quick: bool, seed_offset: int = 0):
    from processing.simulate.pairs import PairSpec
    cases = [("bandai2_raise-up-both-hands_normal_002", 0.0, 2.0, PairSpec(wander_s=0.6, pause_s=0.8), 22),
             ("cmu_131_02_start_walk_stop", 5.0, 5.0, PairSpec(wander_s=1.5), 25),
             ("builtin arm-wave", 0.0, 8.0, PairSpec(natural_invert=True, natural_fs=44100, idle_before_s=3.0), 24),
             ("cmuiclone_006_05_basketball_forward_dribble", 0.0, 3.2, PairSpec(wander_s=0.8, pause_s=0.8), 23),
             ("cmuiclone_007_01_walk", 0.0, 2.6, PairSpec(wander_s=0.8, pause_s=0.8), 21)]
    cases = [(*c[:4], c[4] + seed_offset) for c in cases]
    for name, _, _, spec, d in _rendered_pairs(work, cases[:2] if quick else cases, "sim"):
        label = f"sim {_short(name)} {spec.slow_min:g}-{spec.slow_max:g}x pause{' inverted 44.1k' if spec.natural_invert else ''}"
        yield _pair_paths(label, d)


def kind_cases(work: Path, quick: bool, sample_at: str = "slot"):
    """The shared pairs' kinds on other motions: uniform 4x, or 3x-5.5x wandering slowly, no pause;
    `sample_at="cycle"`: from a board that samples every input at the cycle's start, as the
    shared data's renderer has it (`--only kinds-cycle`)."""
    from processing.simulate.pairs import PairSpec
    uniform = PairSpec(slow_min=4.0, slow_max=4.0, pauses=0, idle_before_s=0.0, idle_after_s=0.5, sample_at=sample_at)
    warp = PairSpec(slow_min=3.0, slow_max=5.5, wander_s=2.0, pauses=0, idle_before_s=0.0, idle_after_s=0.5,
                    sample_at=sample_at)
    cases = [("bandai2_raise-up-both-hands_normal_001", 0.0, 3.0, uniform, 61),
             ("cmu_131_02_start_walk_stop", 5.0, 6.0, warp, 62),
             ("cmuiclone_007_01_walk", 0.0, 4.0, warp, 63),
             ("builtin arm-wave", 0.0, 6.0, uniform, 64),
             ("cmu_131_02_start_walk_stop", 2.0, 8.0, uniform, 65),
             ("bandai2_raise-up-both-hands_normal_002", 0.0, 2.0, warp, 66)]
    folder, tag = ("kind", "") if sample_at == "slot" else ("kindcycle", " cycle-sampled")
    for name, start, dur, spec, d in _rendered_pairs(work, cases[:2] if quick else cases, folder):
        kind = "uniform 4x" if spec is uniform else "3-5.5x"
        yield _pair_paths(f"kind {_short(name)} {start:g}-{start + dur:g}s {kind}{tag}", d)


def walk_seed_cases(work: Path, seed_offset: int = 0):
    """The cmu 5-11 s walk of the kinds, 3-5.5x wandering, on other seeds and both kinds of board."""
    from processing.simulate.pairs import PairSpec
    for seed in (71 + seed_offset, 72 + seed_offset, 73 + seed_offset):
        for sample_at in ("slot", "cycle"):
            spec = PairSpec(slow_min=3.0, slow_max=5.5, wander_s=2.0, pauses=0, idle_before_s=0.0,
                            idle_after_s=0.5, sample_at=sample_at)
            case = ("cmu_131_02_start_walk_stop", 5.0, 6.0, spec, seed)
            for *_, d in _rendered_pairs(work, [case], f"walkseed_{sample_at}"):
                yield _pair_paths(f"walk cmu 5-11s 3-5.5x seed {seed} {sample_at}-sampled", d)


KEYED = [("bandai2_raise-up-both-hands_normal_001", 0.0, 6.0, 31), ("cmuiclone_007_01_walk", 1.0, 6.0, 32),
         ("cmu_131_02_start_walk_stop", 0.0, 8.0, 33)]
# Held out: other shared BVHs, other spans and warp seeds (`--only keyed-extra`).
KEYED_EXTRA = [("bandai2_raise-up-both-hands_normal_002", 0.0, 6.0, 41), ("cmuiclone_006_05_basketball_forward_dribble", 0.0, 6.0, 42),
               ("cmuiclone_007_01_walk", 0.0, 6.0, 43), ("cmu_131_02_start_walk_stop", 4.0, 6.0, 44),
               ("bandai2_raise-up-both-hands_normal_001", 0.0, 6.0, 45), ("cmu_131_02_start_walk_stop", 1.0, 5.0, 46)]


def keyed_cases(work: Path, quick: bool, cases=KEYED):
    """A shared BVH, a smooth hidden warp, the take rendered through the simulator."""
    from processing.bvh import read_bvh, write_bvh
    from processing.simulate.pairs import played
    from processing.simulate.render import render_range, render_take
    from processing.simulate.settings import LineInSettings
    from processing.cli import main as mocap
    bvh = SHARED / "data" / "bvh"
    out = []
    for name, start, dur, seed in cases[:2] if quick else cases:
        d = work / f"keyed_{seed}"
        d.mkdir(exist_ok=True)
        motion = crop(read_bvh(bvh / f"{name}.bvh"), start, dur)
        keys_path = d / "anim.bvh"
        write_bvh(keys_path, motion)
        # hidden warp: the actor's local speed 0.7x-1.4x of the keys', smooth
        rng = np.random.default_rng(seed)
        s = np.linspace(0, motion.duration_s, 200)
        rate = np.exp(np.interp(s, np.linspace(0, motion.duration_s, 6), rng.uniform(np.log(0.7), np.log(1.4), 6)))
        out_s = np.r_[0.0, np.cumsum(np.diff(s) / rate[1:])]
        board = d / "board.toml"
        if not board.exists():
            render_range(seed, LineInSettings(seed=seed)).write(d, "range")
            mocap(["calibrate-range", str(d / "range.wav"), "-o", str(board)])
        take = d / "natural"
        if not (take / "natural.truth.json").exists():
            take.mkdir(exist_ok=True)
            tk = render_take(played(motion, out_s, s), BONES[name.split("_")[0]], 1.0, seed,
                             LineInSettings(seed=seed + 1), source=name)
            tk.write(take, "natural")
            (take / "take.toml").write_text('segments = ["natural.wav"]\nrange = "../board.toml"\nrig = "full_body"\n')
        table = d / "bones.toml"  # the rig's sensors onto this BVH's joints
        table.write_text("".join(f's{k + 1} = "{spec}"\n' for k, spec in enumerate(BONES[name.split("_")[0]])))
        truth = {"table": str(table), "keys_t0": float(motion.times[0]), "out_s": out_s.tolist(), "src_s": s.tolist(), "motion_start_s": 6.0}
        out.append((name, keys_path, take, truth, BONES[name.split("_")[0]][1].split("->")[0]))
    return out


def evaluate_keyed(name, keys_path, take, truth, joint, work: Path) -> dict:
    from processing.bvh import read_bvh
    from processing.retime.keyed import retime_keyed_bvh
    from processing.retime.timemap import read_csv
    motion = read_bvh(keys_path)
    t0 = time.perf_counter()
    match, used, _ = retime_keyed_bvh(motion, take, bones_table=truth["table"])
    el = time.perf_counter() - t0
    tm = match.time_map

    def err(tmap):
        k = np.clip(tmap.src_s, truth["src_s"][0], truth["src_s"][-1])
        true = truth["motion_start_s"] + np.interp(k - truth["keys_t0"], truth["src_s"], truth["out_s"])
        return np.abs(tmap.dst_s - true) * 60.0

    e = err(tm)
    # the one-sensor path, as docs/RETIMING.md shows it, on the forearm sensor (s2)
    from processing.cli import main as mocap
    one = work / f"{Path(take).parent.name}_one.bvh"
    span = f"{truth['motion_start_s'] - 0.3:.2f}:{truth['motion_start_s'] + truth['out_s'][-1] + 0.3:.2f}"
    rc = mocap(["retime", str(keys_path), "--object", joint, "--take", str(take), "--sensor", "s2",
                "--span", span, "-o", str(one), "--unit-m", str(_unit(motion))])
    e1 = err(read_csv(one.with_suffix(".timemap.csv"))) if rc == 0 else np.array([np.nan])
    return {"case": f"keyed {name}", "median": round(float(np.median(e)), 2), "p95": round(float(np.percentile(e, 95)), 2),
            "one_sensor_median": round(float(np.median(e1)), 2), "one_sensor_p95": round(float(np.percentile(e1, 95)), 2),
            "sensors": [f"s{k + 1}" for k in used], "r2": round(match.confidence, 3), "retime_s": round(el, 2)}


# The shared takes' own source BVHs retimed onto them (`--only keyed-shared`): the takes come
# from the independent renderer, which samples every input at its cycle's start (measured by
# `mocap calibrate-range` into the board file's slot_timing). Each rig as the take wears it.
KEYED_SHARED = [("raise_natural", "full_body"), ("raise_slow", "full_body"),
                ("walk_natural", "arm_leg"), ("walk_slowwarp", "arm_leg")]


def keyed_shared(work: Path) -> list[dict]:
    """Per shared take, the keyed retime's map error against the truth (frames at 60 fps, over
    the keys after their first 0.05 s) with the board's measured slot timing and with each
    input taken in its own slot (slot_timing = 1, what a board file without it assumes)."""
    import re

    from processing.bvh import read_bvh
    from processing.cli import main as mocap
    from processing.retime.keyed import retime_keyed_bvh
    takes = SHARED / "data" / "takes"
    board = work / "ks_board7.toml"
    mocap(["calibrate-range", str(takes / "board7_range.wav"), "-o", str(board)])
    measured = board.read_text()
    rows = []
    for name, rig in KEYED_SHARED:
        truth = json.loads((takes / f"board7_take_{name}.truth.json").read_text())
        motion = read_bvh(SHARED / "data" / "bvh" / truth["source"])
        k = motion.times
        if "tmap_src_s" in truth:
            perf = truth["motion_start_s"] + np.interp(k, truth["tmap_src_s"], truth["tmap_out_s"])
        else:
            perf = truth["motion_start_s"] + k / truth.get("speed", 1.0)
        row = {"case": f"keyed-shared {name} ({rig})"}
        for label, timing in (("measured", None), ("slot", 1.0)):
            b = work / f"ks_board_{label}.toml"
            b.write_text(measured if timing is None else
                         re.sub(r"^slot_timing = .*$", f"slot_timing = {timing}", measured, flags=re.M))
            d = work / f"ks_{name}_{label}"
            d.mkdir(exist_ok=True)
            (d / "take.toml").write_text(f'segments = ["{takes / f"board7_take_{name}.wav"}"]\n'
                                         f'range = "../{b.name}"\nrig = "{rig}"\n')
            match, _, _ = retime_keyed_bvh(motion, d)
            tm = match.time_map
            rows_in = (tm.src_s > k[0] + 0.05) & (tm.src_s <= k[-1])
            e = (tm.dst_s - np.interp(tm.src_s, k, perf))[rows_in] * 60.0
            row[label] = {"median": round(float(np.median(np.abs(e))), 2), "p95": round(float(np.percentile(np.abs(e), 95)), 2),
                          "signed_median": round(float(np.median(e)), 2), "r2": round(match.confidence, 3)}
        row["slot_timing"] = float(re.search(r"^slot_timing = (.*)$", measured, re.M).group(1))
        rows.append(row)
        print(json.dumps(row), flush=True)
    return rows


def _unit(motion):
    from processing.simulate.scenes import guess_unit_m
    return guess_unit_m(motion)


def speed_case(natural_min=10.0, slow_min=40.0, work: Path = Path("/tmp/bench_twopass")) -> dict:
    """Synthesised readings: a repeated built-in walk, slowed 2x-6x (wandering, 3 pauses),
    5 sensors. Synthesised here and saved; the retime runs in a fresh process (`--speed-run`)
    so that its peak RSS is the retime's own, not the synthesis's."""
    from scipy.spatial.transform import Rotation

    from processing.motions import DEFAULT_BONES, walk
    from processing.simulate.pairs import PairSpec, played, slowdown_map
    from processing.simulate.scenes import motion_limbs
    rate = 60.0
    path = work / f"speed_{natural_min:g}_{slow_min:g}.npz"
    tick = time.perf_counter()
    if not path.exists():
        base = walk(natural_min * 60.0)
        rng = np.random.default_rng(5)
        spec = PairSpec(slow_min=2.0, slow_max=6.0, pauses=3)
        out_s, src_s = slowdown_map(base.duration_s, spec, rng)
        out_s *= (slow_min * 60.0) / out_s[-1]  # overall 4x

        def readings(motion):
            joint, bone, limb, _ = motion_limbs(motion, list(DEFAULT_BONES), 0.01, 0.55)
            pos = joint + 0.55 * bone
            rot = Rotation.from_quat(limb.reshape(-1, 4)).as_matrix().reshape(*limb.shape[:2], 3, 3)
            step = max(1, int(round(motion.fps / rate)))
            pos, rot = pos[::step], rot[::step]
            acc = np.gradient(np.gradient(pos, 1 / rate, axis=0), 1 / rate, axis=0) / 9.80665
            f = np.einsum("nsji,nsj->nsi", rot, acc + [0, 0, 1.0])
            return f, rot, pos

        fs, rs, ps = readings(played(base, out_s, src_s))
        fn, _, _ = readings(base)
        fn = fn + np.random.default_rng(1).normal(0, 0.005, fn.shape)
        np.savez(path, fs=fs, rs=rs, ps=ps, fn=fn, out_s=out_s, src_s=src_s, pace=slow_min / natural_min)
    prep = time.perf_counter() - tick
    r = subprocess.run([sys.executable, __file__, "--speed-run", str(path)], capture_output=True, text=True)
    if r.returncode:
        return {"case": f"speed {natural_min:g} min natural vs {slow_min:g} min slow", "error": r.stderr.strip()[-400:]}
    return {"case": f"speed {natural_min:g} min natural vs {slow_min:g} min slow", **json.loads(r.stdout),
            "synth_s": round(prep, 1)}


def _peak_rss_mb() -> float:
    """This process's peak resident memory (VmHWM: unlike ru_maxrss, not inherited across exec)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def speed_run(path) -> dict:
    """The retime of a saved speed case: the slow model and the two-pass alignment, timed."""
    from processing.retime.predict import slow_model
    from processing.retime.twopass import align_twopass
    d = np.load(path)
    fs, rs, ps, fn, out_s, src_s = (d[k] for k in ("fs", "rs", "ps", "fn", "out_s", "src_s"))
    rate = 60.0
    rss0 = _peak_rss_mb()
    t0 = time.perf_counter()
    model = slow_model(rate, 0.0, fs, rs, ps, pace=float(d["pace"]))
    del fs, rs, ps
    t = np.arange(len(fn)) / rate
    res = align_twopass(model, t, fn, np.ones(fn.shape, bool))
    wall = time.perf_counter() - t0
    true = np.interp(t, src_s, out_s)  # slow time shown at natural time t
    err = np.abs(np.interp(res.time_map.src_s, true, t) - res.time_map.dst_s) * 60
    return {"retime_s": round(wall, 1), "model_mb": round(sum(a.nbytes for a in (
                model.f_g, model.df_g, model.rt, model.dp, model.ddp)) / 2**20),
            "inputs_rss_mb": round(rss0), "process_peak_rss_mb": round(_peak_rss_mb()),
            "median": round(float(np.median(err)), 2), "p95": round(float(np.percentile(err, 95)), 2),
            "low_confidence": bool(res.low_confidence), "misplaced": round(res.misplaced, 3), "r2": round(res.confidence, 3)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--work", default="/tmp/bench_twopass")
    ap.add_argument("--only", default="shared,sim,kinds,keyed,speed")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--seed-offset", type=int, default=0, help="added to the sim pairs' seeds (other renders)")
    ap.add_argument("--speed-run", help=argparse.SUPPRESS)  # internal: one saved speed case, in its own process
    args = ap.parse_args(argv)
    if args.speed_run:
        print(json.dumps(speed_run(args.speed_run)))
        return 0
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    only = set(args.only.split(","))
    rows = []
    if "shared" in only:
        for case in shared_cases(work):
            rows.append(evaluate_pair(*case, work))
            print(json.dumps(rows[-1]), flush=True)
    if "sim" in only:
        for case in sim_cases(work, args.quick, args.seed_offset):
            rows.append(evaluate_pair(*case, work))
            print(json.dumps(rows[-1]), flush=True)
    if "kinds" in only:
        for case in kind_cases(work, args.quick):
            rows.append(evaluate_pair(*case, work))
            print(json.dumps(rows[-1]), flush=True)
    if "kinds-cycle" in only:  # the board file's measured slot timing (0), then forced per slot
        for case in kind_cases(work, args.quick, "cycle"):
            rows.append(evaluate_pair(*case, work))
            print(json.dumps(rows[-1]), flush=True)
            rows.append(evaluate_pair(*_as_per_slot(case), work))
            print(json.dumps(rows[-1]), flush=True)
    if "walk-seeds" in only:
        for case in walk_seed_cases(work, args.seed_offset):
            rows.append(evaluate_pair(*case, work))
            print(json.dumps(rows[-1]), flush=True)
    for group, cases in (("keyed", KEYED), ("keyed-extra", KEYED_EXTRA)):
        if group in only:
            for case in keyed_cases(work, args.quick, cases):
                rows.append(evaluate_keyed(*case, work))
                print(json.dumps(rows[-1]), flush=True)
    if "keyed-shared" in only:
        rows += keyed_shared(work)
    if "speed" in only:
        rows.append(speed_case(2.5, 10.0, work) if args.quick else speed_case(work=work))
        print(json.dumps(rows[-1]), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
