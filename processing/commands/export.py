"""`mocap export directions.csv --rig RIG -o take.bvh [--fps 30] [--edits edits.toml]`:
the limb directions on a skeleton, as BVH for Blender/Maya/MotionBuilder (docs/RIG.md).

Applies the edits' heading curves and warp constraints (met at the BVH frames they name: frame k
at t0 + k/fps, t0 the first frame's time), builds the chain (thesis eq. 15-17)
and resamples to a uniform frame rate. Optionally also writes the joint positions and the
per-bone directions/rotations with flags as CSV.
"""
from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser("export", help="directions CSV + rig -> BVH (and CSVs)", description=__doc__)
    p.add_argument("directions", help="directions CSV from `mocap orient`")
    p.add_argument("--rig", required=True, help="rig file (TOML) or preset: arm, arm_leg, full_body")
    p.add_argument("-o", "--out", required=True, help="BVH file to write")
    p.add_argument("--fps", type=float, default=30, help="frame rate: 24, 25, 30 or 60 (default 30)")
    p.add_argument("--edits", help="edits file with [[heading]] and [[warp]] tables")
    p.add_argument("--positions", metavar="CSV", help="also write joint world positions per frame")
    p.add_argument("--bones", metavar="CSV", help="also write each bone's direction, rotation and flag")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..directions import read_directions
    from ..edits import load_edits
    from ..errors import InputError
    from ..export import EXPORT_FPS, write_bones_csv, write_pose_bvh, write_positions_csv
    from ..rig import load_rig
    from ..take import export_poses

    if args.fps not in EXPORT_FPS:
        raise InputError(f"--fps must be one of {', '.join(map(str, EXPORT_FPS))}, got {args.fps:g}")
    rig = load_rig(args.rig)
    d = read_directions(args.directions)
    if args.edits:
        import os
        if not os.path.exists(args.edits):
            raise InputError(f"{args.edits}: no such edits file")
    edits = load_edits(args.edits) if args.edits else None
    pose, uniform, flags = export_poses(d, rig, edits, int(args.fps), print)
    write_pose_bvh(args.out, uniform, int(args.fps))
    if args.positions:
        write_positions_csv(args.positions, pose)
    if args.bones:
        write_bones_csv(args.bones, pose, flags)
    print(f"{args.out}: {len(uniform.times_s)} frames at {args.fps:g} fps, {len(rig.bones)} bones "
          f"(rig {rig.name}), {pose.times_s[-1] - pose.times_s[0]:.2f} s")
    return 0
