"""Per-sensor dynamic compensation against the plain tilt, sensor by sensor (issue 15).

For the shared board7 takes (broad: real BROAD accelerometer trials; raise/walk at
natural and slow speed) and for takes the simulator renders from every BVH in
../shared/data/bvh at natural speed (cases the compensation was not tuned on), prints the
limb elevation rms per sensor (../shared/tools/score_orient.py) for the plain tilt with
smoothing (`--dynamic none --smooth 9,3`), the default compensation with the same
smoothing, and on broad the 2006 method; then the simulator cases of
tests/processing/test_orient_dynamic.py (shaking, translation, clipping at 2 g).

    .venv/bin/python tools/bench_dynamic.py [--quick]
    .venv/bin/python tools/bench_dynamic.py --joint   # `mocap process`, full_body, compensate vs joint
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
from processing.smoothing import Smoothing  # noqa: E402

SMOOTH = Smoothing(9, 3)
VARIANTS = {"plain tilt + smoothing": OrientSettings(dynamic="none", smoothing=SMOOTH),
            "compensated + smoothing": OrientSettings(smoothing=SMOOTH)}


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


def joint(work: Path):
    """The shared natural and slow takes through `mocap process` (full_body rig, the truth's
    pose intervals), [orient] dynamic = compensate and = joint: overall and per-sensor rms."""
    from processing.take import process_take

    t = SHARED / "data/takes"
    rng = work / "board7.toml"
    from processing.calibfile import write_board
    write_board(rng, calibrate(_decode_ours(t / "board7_range.wav")), "board7_range.wav")
    print("| take | dynamic | elevation rms | per sensor | still rms | orient stage s |")
    print("|---|---|---|---|---|---|")
    for n in ("raise_slow", "walk_slowwarp", "raise_natural", "walk_natural"):
        for mode in ("compensate", "joint"):
            folder = work / f"{n}_{mode}"
            folder.mkdir()
            (folder / "take.wav").symlink_to((t / f"board7_take_{n}.wav").resolve())
            (folder / "take.toml").write_text(f'range = "{rng}"\nrig = "full_body"\npose_a = [0.5, 1.8]\n'
                                              f'pose_b = [3.2, 4.8]\n[orient]\ndynamic = "{mode}"\n')
            t0 = time.perf_counter()
            res = process_take(folder, progress=None)
            el = time.perf_counter() - t0
            sc = score(t / f"board7_take_{n}.truth.json", res.outputs["directions"])
            print(f"| {n} | {mode} | {sc['elev_rms_deg']:.3f} | {_fmt(sc['elev_rms_per_sensor'])} | "
                  f"{sc['still_rms_deg']:.3f} | {el:.1f} |", flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two BVH files only")
    ap.add_argument("--joint", action="store_true", help="the joint fit through mocap process")
    a = ap.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="bench_dynamic_"))
    if a.joint:
        joint(work)
        return 0
    t0 = time.time()
    print("| take | " + " | ".join(VARIANTS) + " | 2006 | worst sensor, compensated - plain |")
    print("|---|---|---|---|---|")
    cals = {}
    for name, rng, tk, tj in takes(work, a.quick):
        truth = json.loads(Path(tj).read_text())
        if rng not in cals:
            cals[rng] = calibrate(_decode_ours(rng))
        fr = _decode_ours(tk)
        res = []
        for s in VARIANTS.values():
            d, _ = orient_take(fr, cals[rng], s, truth["pose_a_s"], truth["pose_b_s"])
            csv = work / "d.csv"
            write_directions(csv, d)
            res.append(np.array(score(tj, csv)["elev_rms_per_sensor"]))
        p06 = ""
        if name == "board7 broad":
            paper(rng, tk, truth, work / "p.csv")
            p06 = _fmt(score(tj, work / "p.csv")["elev_rms_per_sensor"])
        print(f"| {name} | {_fmt(res[0])} | {_fmt(res[1])} | {p06} | {np.max(res[1] - res[0]):+.2f} |", flush=True)
    from test_orient_dynamic import _rms, _take
    eye = np.tile(np.eye(3), (5, 1, 1))
    for kind in ("translation", "shaking", "clipping"):
        fr, cal, tru, _ = _take(kind)
        res = [_rms(orient_take(fr, cal, s, mountings=eye)[0].direction, tru) for s in VARIANTS.values()]
        print(f"| simulator: {kind} | {_fmt(res[0])} | {_fmt(res[1])} | | {np.max(res[1] - res[0]):+.2f} |")
    print(f"\n{time.time() - t0:.0f} s; work dir {work}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
