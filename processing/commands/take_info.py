"""`mocap take-info TAKE/ -o info.json`: what an animation package needs of a take, as JSON.

Processes the take first when needed (cached otherwise, as `mocap process`). The file holds:
- `bvh`, `fps`, `frames`, `bvh_t0_s`: out/take.bvh and its clock: frame k is at
  bvh_t0_s + k/fps seconds on the take's clock (the first captured frame's time); for a
  natural take that names its slow pass (`[retime] slow`), out/retimed.bvh instead, the take's
  animation (`animation`: "retimed", else "take"), its clock starting where the retimed
  animation starts;
- `units_per_m`, `world_to_export`: the BVH's length unit and axes (3×3, world vector -> BVH
  vector; world: x facing, y left, z up);
- `markers`: `pose_a` and `pose_b` (intervals, s; null when the take reuses another session's
  pose calibration) and `motion_start` (s: where the actor leaves pose B);
- `sensors`: per sensor its rig bone (or null), and at every BVH frame the calibrated
  `accel_minus_1g` (|a| - 1 g, the retiming's sensor curve, docs/RETIMING.md) and
  `elevation_deg` (the limb direction's angle above the horizontal, docs/ORIENTATION.md);
- `warp`: the take's warp constraints (edits.toml [[warp]], as `mocap warp --list` numbers them).

The Blender add-on (blender/linein_mocap, docs/BLENDER.md) reads it rather than parsing text.
"""
from __future__ import annotations

import json
from pathlib import Path

FORMAT = "linein-mocap-take-info"
VERSION = 1


def add_parser(sub) -> None:
    p = sub.add_parser("take-info", help="a take's BVH clock, markers and sensor curves as JSON (for add-ons)",
                       description=__doc__, formatter_class=_raw())
    p.add_argument("take", type=Path, metavar="TAKE", help="the take folder")
    p.add_argument("-o", "--output", type=Path, required=True, help="the JSON file to write")
    p.set_defaults(func=run)


def _raw():
    import argparse

    return argparse.RawDescriptionHelpFormatter


def motion_start_s(time_s, acc_g, seq, pose_b_end_s: float) -> float:
    """The first frame after pose B's interval where the sensors are no longer all still
    (the still test that found the poses, processing/orient.py): the actor leaves pose B. The
    test's window is centred, so it stops being still half a window before the move: added back."""
    import numpy as np

    from ..core.still import still_mask
    from ..orient import POSE_STILL

    still = np.all([still_mask(time_s, acc_g[:, k], 1.0, POSE_STILL, seq) for k in range(acc_g.shape[1])], axis=0)
    after = np.flatnonzero((time_s > pose_b_end_s) & ~still)
    return float(min(time_s[after[0]] + POSE_STILL.window_s / 2, time_s[-1]) if after.size else time_s[-1])


def take_info(take: Path) -> dict:
    import numpy as np

    from ..bvh import read_bvh
    from ..calibfile import read_range, read_session
    from ..edits import load_edits
    from ..retime.performance import SENSORS
    from ..take import process_take

    res = process_take(take, progress=None)
    cfg = res.config
    # a natural take with its slow pass: the retimed animation is the take's (export, plots and
    # warp edits act on it), so an animation package imports that one, on its own clock
    retimed = res.retimed_pose is not None and "retimed" in res.outputs
    pose, d = (res.retimed_pose, res.retimed_directions) if retimed else (res.pose, res.directions)
    bvh = res.outputs["retimed" if retimed else "bvh"]
    rig = pose.rig
    motion = read_bvh(bvh)
    t0 = float(pose.times_s[0])
    frame_t = t0 + np.arange(motion.n_frames) / cfg.fps
    cal, _ = read_range(cfg.range)
    frames = res.frames[res.frames.good]
    acc = cal.apply(frames.values)  # (n, 5, 3) g
    keep = np.r_[True, np.diff(frames.time_s) > 0]
    ft, acc, seq = frames.time_s[keep], acc[keep], frames.seq[keep]
    pose_a = pose_b = None
    if cfg.session is None:
        _, _, table = read_session(res.outputs["session"])
        pose_a, pose_b = list(table["pose_a_s"]), list(table["pose_b_s"])
    start = motion_start_s(ft, acc, seq, pose_b[1] if pose_b else float(ft[0]))
    bones = {b.sensor: b.name for b in rig.bones if b.sensor}
    magnitude = np.linalg.norm(acc, axis=2) - 1.0
    elevation = np.degrees(np.arcsin(np.clip(d.direction[..., 2], -1.0, 1.0)))
    sensors = [{"sensor": s, "bone": bones.get(s),
                "accel_minus_1g": np.round(np.interp(frame_t, ft, magnitude[:, k]), 6).tolist(),
                "elevation_deg": np.round(np.interp(frame_t, d.time_s, elevation[:, k]), 5).tolist()}
               for k, s in enumerate(SENSORS)]
    return {"format": FORMAT, "version": VERSION, "take": str(Path(take).resolve()), "bvh": str(Path(bvh).resolve()),
            "animation": "retimed" if retimed else "take", "fps": cfg.fps, "frames": motion.n_frames, "bvh_t0_s": t0,
            "units_per_m": rig.units_per_m, "world_to_export": rig.export_axes.tolist(),
            "markers": {"pose_a": pose_a, "pose_b": pose_b, "motion_start": start},
            "sensors": sensors, "warp": [c.to_dict() for c in load_edits(cfg.edits_path).warp_constraints()]}


def run(args) -> int:
    from ..errors import InputError
    if not args.output.resolve().parent.is_dir():  # before processing; and named, not its .tmp
        raise InputError(f"{args.output}: no folder {args.output.parent} to write it in")
    info = take_info(args.take)
    tmp = args.output.with_name(args.output.name + ".tmp")
    tmp.write_text(json.dumps(info) + "\n")
    tmp.replace(args.output)
    m = info["markers"]
    print(f"take-info: {info['frames']} frames{' (retimed)' if info['animation'] == 'retimed' else ''} at "
          f"{info['fps']} fps from {info['bvh_t0_s']:.4f} s, "
          f"motion start {m['motion_start']:.2f} s -> {args.output}")
    return 0
