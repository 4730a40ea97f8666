#!/usr/bin/env python3
"""Skeleton and export figures for docs/BENCHMARKS.md ("Skeleton and export"):

1. BVH round trip through bvhio on the shared takes' true directions (rendered from real
   motion): worst joint position difference, bone length spread, largest Euler step.
2. Simulated slow takes of vertical-plane built-in motions through the whole take workflow:
   sensed joints' rms distance from the source motion's (its own FK, root and scale aligned).
3. Speed: a 10-minute, 60 Hz five-sensor take through `mocap export` at 30 fps, step by step
   (read, pose solve, resampling, Euler angles, BVH writing), the whole command in a fresh
   process, and the BVH read back with forward kinematics.

    .venv/bin/python tools/bench_export.py [--speed] [--repo PATH]
"""
from __future__ import annotations

import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from processing.bvh import bvh_to_world, read_bvh  # noqa: E402
from processing.export import export_bvh  # noqa: E402
from processing.motions import DEFAULT_BONES, builtin  # noqa: E402
from processing.rig import load_rig  # noqa: E402
from processing.skeleton import bone_starts, solve_pose  # noqa: E402

TAKES = REPO.parent / "shared" / "data" / "takes"


def round_trip(truth: Path, tmp: Path) -> dict:
    import bvhio
    d = json.loads(truth.read_text())
    t, D = np.array(d["time_s"]), np.array(d["direction"])
    rig = load_rig("full_body")
    pose = solve_pose(rig, t, {f"s{k + 1}": D[:, k] for k in range(5)})
    out = tmp / "rt.bvh"
    up = export_bvh(out, pose, 30)
    starts = bone_starts(rig, up.joint_positions())
    ref = bvhio.readAsHierarchy(str(out))
    joints = {j.Name: j for j, _, _ in ref.layout()}
    worst = 0.0
    for f in range(len(up.times_s)):
        ref.loadPose(f)
        for b, bone in enumerate(rig.bones):
            p = np.array(joints[bone.name].PositionWorld) / rig.units_per_m
            worst = max(worst, np.abs(p - rig.export_axes @ starts[f, b]).max())
    m = read_bvh(out)
    pos, _ = m.world_transforms()
    spread = max(np.ptp(np.linalg.norm(pos[:, m.index(b.name)] - pos[:, m.index(rig.bones[b.parent].name)], axis=1))
                 / (rig.bones[b.parent].length_m * rig.units_per_m) for b in rig.bones if b.parent >= 0)
    export_bvh(out, pose, 60)
    m = read_bvh(out)
    rc = [k for k, c in enumerate(c for j in m.joints for c in j.channels) if c.endswith("rotation")]
    return {"frames": len(up.times_s), "worst_mm": 1e3 * worst, "length_spread": spread,
            "max_euler_step_deg_60fps": float(np.abs(np.diff(m.frames[:, rc], axis=0)).max())}


def vertical_plane(motion: str, speed: float, tmp: Path, headings: dict | None = None) -> dict:
    """`headings`: bone -> constant heading (deg), the edit a user makes for a motion whose
    plane is not the sagittal one (gravity cannot see which vertical plane it is)."""
    from processing.cli import main
    from processing.simulate import render_range, render_take
    from processing.take import process_take
    render_range().write(tmp, "range")
    main(["calibrate-range", str(tmp / "range.wav"), "-o", str(tmp / "board.toml")])
    take = tmp / motion
    render_take(builtin(motion), speed=speed).write(take, "rec")
    (take / "take.toml").write_text('range = "../board.toml"\nrig = "full_body"\n')
    if headings:
        from processing.edits import Edits, save_edits
        e = Edits()
        for bone, deg in headings.items():
            e.set_heading(bone, [[0.0, deg]], "linear")
        save_edits(take / "edits.toml", e)
    res = process_take(take, progress=None)
    tr = json.loads((take / "rec.truth.json").read_text())
    src = builtin(motion)
    pos, _ = src.world_transforms()
    t = res.directions.time_s
    tau = np.clip((t - tr["motion_start_s"]) * speed, 0, src.times[-1])
    dirs = {}
    for k, spec in enumerate(DEFAULT_BONES):
        a, b = (src.index(n) for n in spec.split("->"))
        v = bvh_to_world(pos[:, b] - pos[:, a])
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        dirs[f"s{k + 1}"] = np.stack([np.interp(tau, src.times, v[:, i]) for i in range(3)], axis=1)
    rig = res.pose.rig
    ref = solve_pose(rig, t, dirs).joint_positions()
    sensed = [1 + b for b, bone in enumerate(rig.bones) if bone.sensor]
    moving = t >= tr["motion_start_s"]
    err = np.linalg.norm(res.pose.joint_positions()[moving][:, sensed] - ref[moving][:, sensed], axis=2)
    return {"motion": motion, "speed": speed, "headings": headings or {}, "rms_cm": 100 * float(np.sqrt(np.mean(err ** 2))),
            "max_cm": 100 * float(err.max())}


def long_directions(n: int = 36000):
    """A 10-minute 60 Hz five-sensor take: uneven frame times, random smooth rotations with tilts."""
    from processing.directions import Directions
    rng = np.random.default_rng(0)
    t = np.cumsum(1 / 60 + rng.uniform(-0.001, 0.001, n))
    direction, quat = np.zeros((n, 5, 3)), np.zeros((n, 5, 4))
    for k in range(5):
        r = Rotation.from_rotvec(np.cumsum(rng.normal(scale=0.02, size=(n, 3)), axis=0))
        direction[:, k], quat[:, k] = r.apply([1, 0, 0]), r.as_quat()[:, [3, 0, 1, 2]]
    return Directions(np.arange(n), t, direction, np.zeros((n, 5)), quat, {"dyn_flag_g": 0.05})


def _timed(fn, *args):
    """(result, wall s, CPU s of this process): the machine is shared, CPU time is the steadier."""
    w, c = time.perf_counter(), time.process_time()
    out = fn(*args)
    return out, time.perf_counter() - w, time.process_time() - c


def speed(tmp: Path) -> dict:
    """The 10-minute take through `mocap export`'s steps, each timed (wall and CPU), then the whole
    command in a fresh process (imports included) and the BVH read back with forward kinematics."""
    import resource
    import subprocess

    from processing import export as ex
    from processing.bvh import write_bvh
    from processing.directions import read_directions, write_directions
    from processing.take import pose_from_directions

    rig = load_rig("full_body")
    d = long_directions()
    csv, bvh = tmp / "long.csv", tmp / "long.bvh"
    write_directions(csv, d)
    out = {}
    d, out["read_csv_wall"], out["read_csv_cpu"] = _timed(read_directions, csv)
    (pose, _), out["solve_wall"], out["solve_cpu"] = _timed(pose_from_directions, d, rig)
    uniform, out["resample_wall"], out["resample_cpu"] = _timed(ex.resample, pose, 30)
    motion, out["euler_wall"], out["euler_cpu"] = _timed(ex.to_motion, uniform)
    motion.frame_time = 1 / 30
    _, out["write_wall"], out["write_cpu"] = _timed(write_bvh, bvh, motion)
    m, out["read_bvh_wall"], out["read_bvh_cpu"] = _timed(read_bvh, bvh)
    _, out["fk_wall"], out["fk_cpu"] = _timed(m.world_transforms)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    w = time.perf_counter()
    subprocess.run([sys.executable, "-m", "processing.cli", "export", str(csv), "--rig", "full_body",
                    "-o", str(bvh)], cwd=REPO, check=True, capture_output=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    out["command_wall"] = time.perf_counter() - w
    out["command_cpu"] = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    w = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import processing.cli as c; c.build_parser()"], cwd=REPO, check=True)
    out["imports_wall"] = time.perf_counter() - w
    return out


def main() -> int:
    tmp = Path(tempfile.mkdtemp())
    try:
        if "--speed" not in sys.argv:
            for truth in sorted(TAKES.glob("board7_take_*.truth.json")):
                print(truth.name, json.dumps(round_trip(truth, tmp)))
            print(json.dumps(vertical_plane("reach", 0.25, tmp)))  # sagittal plane: no heading edit
            print(json.dumps(vertical_plane("reach", 1.0, tmp)))
            # frontal plane: the arm's plane is 90 degrees to the right of the facing
            side = {"upper_arm_r": -90.0, "forearm_r": -90.0}
            print(json.dumps(vertical_plane("arm-wave", 0.25, tmp)))
            print(json.dumps(vertical_plane("arm-wave", 0.25, tmp, side)))
        runs = [speed(tmp) for _ in range(3)]
        print("10-min take, median of 3 (s):", json.dumps({k: round(float(np.median([r[k] for r in runs])), 3)
                                                      for k in runs[0]}))
    finally:
        shutil.rmtree(tmp)
    return 0


if __name__ == "__main__":
    # --repo PATH: time another checkout's `processing` (e.g. main, for a before/after figure).
    if "--repo" in sys.argv:
        REPO = Path(sys.argv[sys.argv.index("--repo") + 1]).resolve()
        sys.path.insert(0, str(REPO))
        for name in [m for m in sys.modules if m == "processing" or m.startswith("processing.")]:
            del sys.modules[name]
        from processing.bvh import bvh_to_world, read_bvh  # noqa: E402,F811
        from processing.export import export_bvh  # noqa: E402,F811
        from processing.motions import DEFAULT_BONES, builtin  # noqa: E402,F811
        from processing.rig import load_rig  # noqa: E402,F811
        from processing.skeleton import bone_starts, solve_pose  # noqa: E402,F811
    sys.exit(main())
