"""The exported skeleton's bone directions against the truth, with and without the rig's hinges.

    .venv/bin/python tools/bench_hinge.py [--work DIR] [--hinge forearm_r]

Processes the shared takes (../shared/data/takes) with the rig each wears (the walk takes
`arm_leg`, the raise takes `full_body`) and poses each take twice from the same directions:
with its hinges (the knee, docs/RIG.md "Hinges") and without (every bone as its own tilt
has it). Per sensed bone, over the acted part: the median angle between the posed and the
true direction (the capture has no heading, so this counts a bone drawn on the wrong side of
its joint; the walk's true limbs also swing out of the facing plane, which no heading-zero
picture shows), and the frame-to-frame steps above 20 degrees (pops). Prints one JSON line
per take and mode. `--hinge BONE` makes BONE a hinge too (e.g. the elbow), to measure it.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
TAKES = REPO / ".." / "shared" / "data" / "takes"
CASES = (("walk_slowwarp", "arm_leg"), ("walk_natural", "arm_leg"),
         ("raise_slow", "full_body"), ("raise_natural", "full_body"))


def _angle(a, b):
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", a, b), -1, 1)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", default=None)
    ap.add_argument("--hinge", action="append", default=[], help="another bone to pose as a hinge")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(REPO))
    from processing.cli import main as mocap
    from processing.take import pose_from_directions, process_take

    work = Path(args.work or tempfile.mkdtemp(prefix="bench_hinge_"))
    work.mkdir(parents=True, exist_ok=True)
    board = work / "board7.toml"
    if not board.exists():
        mocap(["calibrate-range", str(TAKES / "board7_range.wav"), "-o", str(board)])
    for name, rig_name in CASES:
        take = work / f"{name}_{rig_name}"
        take.mkdir(exist_ok=True)
        (take / "take.toml").write_text(f'segments = ["{TAKES / f"board7_take_{name}.wav"}"]\n'
                                        f'range = "../{board.name}"\nrig = "{rig_name}"\n')
        res = process_take(take)
        rig = res.pose.rig
        rig = dataclasses.replace(rig, bones=tuple(dataclasses.replace(b, joint="hinge") if b.name in args.hinge
                                                   else b for b in rig.bones))
        truth = json.loads((TAKES / f"board7_take_{name}.truth.json").read_text())
        true_dir = np.asarray(truth["direction"])
        for hinges in (True, False):
            pose, _ = pose_from_directions(res.directions, rig, hinges=hinges)
            acted = pose.times_s > truth["motion_start_s"]
            row = {"take": name, "rig": rig.name, "hinges": hinges}
            for b, bone in enumerate(pose.rig.bones):
                if not bone.sensor:
                    continue
                k = int(bone.sensor[1:]) - 1
                want = np.stack([np.interp(pose.times_s, truth["time_s"], true_dir[:, k, j]) for j in range(3)], 1)
                want /= np.linalg.norm(want, axis=1, keepdims=True)
                got = pose.directions[:, b]
                steps = _angle(got[1:], got[:-1])[acted[1:]]
                row[bone.name] = {"median_deg": round(float(np.median(_angle(got, want)[acted])), 1),
                                  "steps_over_20": int(np.count_nonzero(steps > 20))}
            print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
