"""Orientation benchmark: our pipeline next to the 2006 method, on rendered and given takes.

For every BVH in ../shared/data/bvh at 0.25x and 1x speed, the project's simulator
(processing.simulate) renders a range recording and a take on a board it chooses
(seeds 11.. : not board 7); both pipelines decode, calibrate and orient them, and
../shared/tools/score_orient.py scores the limb elevation. The two board7 takes of
../shared/data/takes are scored the same way. Prints a Markdown table and medians.

    .venv/bin/python tools/bench_orient.py [--out DIR] [--quick]
    .venv/bin/python tools/bench_orient.py --ranges   # range calibration vs each board's truth
    .venv/bin/python tools/bench_orient.py --ablation # dynamic-acceleration variants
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
SHARED = ROOT / "../shared"

from baseline2006 import decode_2006, orient_2006  # noqa: E402
from processing.commands.calibrate_range import calibrate  # noqa: E402
from processing.core.decoder import DecoderSettings, decode  # noqa: E402
from processing.directions import write_directions  # noqa: E402
from processing.orient import OrientSettings, orient_take  # noqa: E402
from processing.wav import read_wav  # noqa: E402

BONES = {  # five bones per skeleton: two arm segments, the other arm, thigh, shank
    "bandai2": ["UpperArm_R->LowerArm_R", "LowerArm_R->Hand_R", "UpperArm_L->LowerArm_L",
                "UpperLeg_R->LowerLeg_R", "LowerLeg_R->Foot_R"],
    "cmu": ["RightShoulder->RightElbow", "RightElbow->RightWrist", "rhand->RFingers",
            "RightHip->RightKnee", "RightKnee->RightAnkle"],
    "cmuiclone": ["CC_Base_R_Upperarm->CC_Base_R_Forearm", "CC_Base_R_Forearm->CC_Base_R_Hand",
                  "CC_Base_L_Upperarm->CC_Base_L_Forearm", "CC_Base_R_Thigh->CC_Base_R_Calf",
                  "CC_Base_R_Calf->CC_Base_R_Foot"],
}


def score(truth_json, dirs_csv):
    sys.path.insert(0, str(SHARED / "tools"))
    from score_orient import score as _score
    return _score(str(truth_json), str(dirs_csv))


def _decode_ours(path):
    fs, x = read_wav(path)
    return decode(x, DecoderSettings(sample_rate_hz=fs))


def _decode_2006(path):
    return decode_2006(*read_wav(path)[::-1])


def ours(range_wav, take_wav, truth, out_csv, dec=_decode_ours):
    cal = calibrate(dec(range_wav))
    d, _ = orient_take(dec(take_wav), cal, OrientSettings(), truth["pose_a_s"], truth["pose_b_s"])
    write_directions(out_csv, d)


def ours_on_2006_decoder(range_wav, take_wav, truth, out_csv):
    """Our calibration and orientation fed by the 2006 decoder: isolates their part."""
    ours(range_wav, take_wav, truth, out_csv, _decode_2006)


def paper(range_wav, take_wav, truth, out_csv):
    sys.path.insert(0, str(ROOT / "tools"))
    from baseline2006 import write_directions as w06
    rf = decode_2006(*read_wav(range_wav)[::-1])
    tk = decode_2006(*read_wav(take_wav)[::-1])
    w06(out_csv, tk.time_s, tk.seq, orient_2006(rf, tk, truth["pose_a_s"], truth["pose_b_s"]))


def cases(work: Path, quick: bool):
    """(name, range wav, take wav, truth json) for every benchmark take."""
    from processing.bvh import read_bvh
    from processing.simulate import render_range, render_take

    takes = SHARED / "data/takes"
    for t in ("raise_slow", "walk_natural"):
        yield f"board7 {t}", takes / "board7_range.wav", takes / f"board7_take_{t}.wav", \
            takes / f"board7_take_{t}.truth.json"
    bvhs = sorted((SHARED / "data/bvh").glob("*.bvh"))
    for i, path in enumerate(bvhs[:2] if quick else bvhs):
        seed = 11 + i
        r = render_range(board_seed=seed).write(work, f"range{seed}")
        motion = read_bvh(path)
        kind = path.name.split("_")[0]
        for speed in (0.25, 1.0):
            name = f"{path.stem}@{speed:g}"
            tk = render_take(motion, BONES[kind], speed=speed, board_seed=seed, source=path.name)
            p = tk.write(work, f"take{seed}_{speed:g}")
            yield name, r["wav"], p["wav"], p["truth_json"]


def range_table(work: Path):
    """Range calibration error against each board's truth, worst axis, % of the gain."""
    from processing.simulate import render_range

    paths = [SHARED / "data/takes/board7_range"]
    for seed in range(11, 16):
        if not (work / f"range{seed}.wav").exists():
            render_range(board_seed=seed).write(work, f"range{seed}")
        paths.append(work / f"range{seed}")
    print("| range recording | method | decoder | gain error % | offset error % of 1 g | residual mg |")
    print("|---|---|---|---|---|---|")
    for p in paths:
        tr = json.loads(Path(f"{p}.truth.json").read_text())
        gain = np.array(tr["sens_v_per_g"]) * tr["gain_fs_per_v"]
        offset = (np.array(tr["zero_v"]) - tr["ref_v"]) * tr["gain_fs_per_v"]
        for dname, dec in (("ours", _decode_ours), ("2006", _decode_2006)):
            fr = dec(f"{p}.wav")
            for method in ("ellipsoid", "minmax"):
                c = calibrate(fr, method)
                print(f"| {p.name} | {method} | {dname} | {100 * np.abs(c.gain / gain - 1).max():.3f} | "
                      f"{100 * np.abs((c.offset - offset) / gain).max():.3f} | {1000 * c.residual_g:.2f} |")


def ablation(work: Path, quick: bool):
    """Elevation rms over the motion for each dynamic-acceleration variant, every take."""
    from dataclasses import replace

    from processing.core.dynamic import CompensationSettings

    base = CompensationSettings()
    variants = {
        "none (gravity only)": OrientSettings(dynamic="none"),
        "low-pass only (1 Hz)": OrientSettings(compensation=replace(base, median_s=0.0, trust_g=1e-9,
                                                                    joint_distance_m=0.0)),
        "blend": OrientSettings(compensation=replace(base, median_s=0.0, joint_distance_m=0.0)),
        "median only": OrientSettings(compensation=replace(base, trust_g=1e9, joint_distance_m=0.0)),
        "median + blend": OrientSettings(compensation=replace(base, joint_distance_m=0.0)),
        "median + blend + swing (default)": OrientSettings(),
    }
    names = list(variants)
    print("| take | " + " | ".join(names) + " |")
    print("|---|" + "---|" * len(names))
    cal_cache = {}
    table = []
    worst_still = np.zeros(len(names))
    for name, rng, tk, tj in cases(work, quick):
        truth = json.loads(Path(tj).read_text())
        if rng not in cal_cache:
            cal_cache[rng] = calibrate(_decode_ours(rng))
        frames = _decode_ours(tk)
        row, still = [], []
        for label, st in variants.items():
            try:
                d, _ = orient_take(frames, cal_cache[rng], st, truth["pose_a_s"], truth["pose_b_s"])
                csv = work / f"{Path(tk).stem}.ablation.csv"
                write_directions(csv, d)
                sc = score(tj, csv)
                v = (sc["elev_rms_deg"], sc["still_rms_deg"])
            except Exception:
                v = (None, None)
            row.append(np.nan if v[0] is None else v[0])
            still.append(np.nan if v[1] is None else v[1])
        table.append((name, row))
        worst_still = np.fmax(worst_still, np.array(still))
        print(f"| {name} | " + " | ".join(f"{v:.2f}" for v in row) + " |", flush=True)
    for speed in ("0.25", "1"):
        sel = [r for n, r in table if n.endswith("@" + speed)]
        if sel:
            print(f"| **median, rendered @{speed}x** | " + " | ".join(
                f"{v:.2f}" for v in np.nanmedian(np.array(sel), axis=0)) + " |")
    print("| worst still-pose rms, any take | " + " | ".join(f"{v:.3f}" for v in worst_still) + " |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="keep the rendered takes and directions here")
    ap.add_argument("--quick", action="store_true", help="two BVH files only")
    ap.add_argument("--ranges", action="store_true", help="range calibration accuracy only")
    ap.add_argument("--ablation", action="store_true", help="dynamic-acceleration variants only")
    a = ap.parse_args(argv)
    work = Path(a.out) if a.out else Path(tempfile.mkdtemp(prefix="bench_orient_"))
    work.mkdir(parents=True, exist_ok=True)
    if a.ranges:
        range_table(work)
        return 0
    if a.ablation:
        ablation(work, a.quick)
        return 0
    rows = []
    print("| take | ours: motion rms (deg) | ours: still rms | ours on 2006 decoder: motion | still "
          "| 2006: motion rms | 2006: still rms |")
    print("|---|---|---|---|---|---|---|")
    t0 = time.time()
    for name, rng, tk, tj in cases(work, a.quick):
        truth = json.loads(Path(tj).read_text())
        res = []
        for label, fn in (("ours", ours), ("ours06", ours_on_2006_decoder), ("2006", paper)):
            csv = work / f"{Path(tk).stem}.{label}.csv"
            try:
                fn(rng, tk, truth, csv)
                s = score(tj, csv)
                res += [s["elev_rms_deg"], s["still_rms_deg"]]
            except Exception as e:  # a failing pipeline is a row of NaN and a note, not a stop
                print(f"<!-- {name} {label}: {type(e).__name__}: {e} -->", flush=True)
                res += [None, None]
        rows.append((name, *res))
        res = [np.nan if v is None else v for v in res]
        print(f"| {name} | " + " | ".join(f"{v:.2f}" if i % 2 == 0 else f"{v:.3f}" for i, v in enumerate(res))
              + " |", flush=True)
    rendered = [r for r in rows if not r[0].startswith("board7")]
    for speed in ("0.25", "1"):
        sel = [r for r in rendered if r[0].endswith("@" + speed)]
        if sel:
            m = np.nanmedian(np.array([r[1:] for r in sel], float), axis=0)
            print(f"| **median, rendered @{speed}x** | " + " | ".join(
                f"{v:.2f}" if i % 2 == 0 else f"{v:.3f}" for i, v in enumerate(m)) + " |")
    print(f"\n{len(rows)} takes in {time.time() - t0:.0f} s; work dir {work}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
