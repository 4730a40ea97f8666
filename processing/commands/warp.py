"""`mocap warp TAKE/`: add, list or remove the take's motion-warping constraints (docs/WARPING.md).

The constraints are the `[[warp]]` tables of TAKE/edits.toml; nothing else in the take changes,
so the edit is non-destructive and `mocap process`/`mocap export` apply it (heading, warp, chain).
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..directions import read_directions
from ..edits import load_edits, save_edits
from ..errors import InputError
from ..rig import load_rig
from ..export import frame_times
from ..take import EDITS_FILE, OUT_DIR, bvh_frame, posed_directions
from ..take_folder import read_take_spec
from ..warp import MODES, WarpConstraint

DEFAULT_RIG = "full_body"  # the rig a take without `rig` in take.toml uses (processing.take.load_take)


def add_parser(sub) -> None:
    p = sub.add_parser("warp", help="add, list or remove pose constraints that warp a take's motion",
                       description="Pose constraints for motion warping (docs/WARPING.md), kept in TAKE/edits.toml. "
                                   "A vector starting with a minus sign needs '=': --dir=-0.2,0.9,0.4.")
    p.add_argument("take", type=Path, metavar="TAKE", help="the take folder")
    p.add_argument("--bone", help="the bone to constrain (a rig bone name)")
    when = p.add_mutually_exclusive_group()
    when.add_argument("--at", type=float, metavar="SECONDS", help="the constraint's time on the take's clock")
    when.add_argument("--frame", type=int, metavar="F",
                      help="or the BVH frame it acts on (frame F sits at t0 + F/fps; needs the processed take)")
    target = p.add_mutually_exclusive_group()
    target.add_argument("--dir", type=_vector, metavar="X,Y,Z", help="direction the bone points at (world frame, z up)")
    target.add_argument("--pos", type=_vector, metavar="X,Y,Z", help="position of the bone's end joint (world, metres)")
    p.add_argument("--mode", choices=MODES, default="offset", help="displacement curve taking the key (default offset)")
    p.add_argument("--radius", type=float, metavar="SECONDS", help="confine the edit to --at ± this (default: whole take)")
    action = p.add_mutually_exclusive_group()
    action.add_argument("--list", action="store_true", help="print the take's constraints, numbered")
    action.add_argument("--remove", type=int, metavar="N", help="remove constraint N (as numbered by --list)")
    p.set_defaults(func=run)


def _vector(text: str) -> tuple[float, float, float]:
    try:
        v = tuple(float(x) for x in text.split(","))
    except ValueError:
        v = ()
    if len(v) != 3:
        raise argparse.ArgumentTypeError(f"expected three comma-separated numbers like 0.2,0.9,-0.4, got {text!r}")
    return v


def run(args) -> int:
    if not args.take.is_dir():
        raise InputError(f"{args.take}: not a take folder")
    path = args.take / EDITS_FILE
    edits = load_edits(path)
    constraints = edits.warp_constraints()
    adding = any(v is not None for v in (args.bone, args.at, args.frame, args.dir, args.pos, args.radius))
    if args.list:
        if adding:
            raise InputError("--list takes no constraint options")
        for i, c in enumerate(constraints, 1):
            print(f"{i}: {c.describe()}")
        if not constraints:
            print(f"{path}: no warp constraints")
        return 0
    if args.remove is not None:
        if adding:
            raise InputError("--remove takes no constraint options")
        if not 1 <= args.remove <= len(constraints):
            raise InputError(f"{path}: no constraint {args.remove} (it has {len(constraints)}; see --list)")
        gone = constraints.pop(args.remove - 1)
        edits.warp = [c.to_dict() for c in constraints]
        save_edits(path, edits)
        print(f"removed {args.remove}: {gone.describe()}")
        return 0
    if args.bone is None or (args.at is None and args.frame is None) or (args.dir is None and args.pos is None):
        raise InputError("give --bone, --at and --dir or --pos to add a constraint "
                         "(--frame F instead of --at; or --list, --remove N)")
    ctx = TakeContext.of(args.take)
    at = args.at if args.frame is None else ctx.frame_time(args.frame)
    c = WarpConstraint(args.bone, at, direction=args.dir, position=args.pos, mode=args.mode, radius_s=args.radius)
    ctx.check(c, constraints)
    edits.warp = [*edits.warp, c.to_dict()]
    save_edits(path, edits)
    print(f"added {len(edits.warp)}: {c.describe()}")
    return 0


class TakeContext:
    """What a new constraint is checked against: the take's rig (take.toml's `rig`, default as
    processing.take), its BVH rate, and once it has been processed (out/directions.csv) its span
    and the BVH's frame 0 (t0, the first posed frame). A take not yet processed is checked again
    when the warp is applied."""

    def __init__(self, take: Path, rig, fps: int, times):
        self.take, self.rig, self.fps, self.times = take, rig, fps, times

    @classmethod
    def of(cls, take: Path) -> "TakeContext":
        spec = read_take_spec(take)  # every key checked, as mocap process will
        rig_name = spec.get("rig", DEFAULT_RIG)
        rig = load_rig(take / rig_name if (take / rig_name).exists() else rig_name)
        fps = spec.get("export", {}).get("fps", 30)
        done = take / OUT_DIR / "directions.csv"
        times = posed_directions(read_directions(done), rig).time_s if done.exists() else None
        return cls(take, rig, fps, times if times is not None and len(times) else None)

    def frame_time(self, frame: int) -> float:
        """The take-clock time of BVH frame `frame`: t0 + frame/fps."""
        if self.times is None:
            raise InputError(f"--frame {frame}: {self.take / OUT_DIR / 'directions.csv'} not found; "
                             f"process the take first (mocap process {self.take}) or give --at SECONDS")
        n = len(frame_times(self.times[0], self.times[-1], self.fps))
        if not 0 <= frame < n:
            raise InputError(f"--frame {frame}: the take's BVH has frames 0–{n - 1} at {self.fps} fps")
        return float(self.times[0] + frame / self.fps)

    def bvh_frame(self, at_s: float) -> int:
        """The BVH frame a time acts on; before processing, counted from 0 s (t0 not known yet)."""
        if self.times is None:
            return int(np.rint(at_s * self.fps))
        n = len(frame_times(self.times[0], self.times[-1], self.fps))
        return bvh_frame(at_s, self.times[0], self.fps, n)

    def check(self, c: WarpConstraint, existing: list[WarpConstraint]) -> None:
        self.rig.index(c.bone)
        if self.times is not None and not self.times[0] <= c.at_s <= self.times[-1]:
            raise InputError(f"--at {c.at_s:g}: outside the take ({self.times[0]:.3f}–{self.times[-1]:.3f} s)")
        if c.radius_s is not None and c.radius_s < 1.0 / self.fps:  # as processing.warp refuses it
            raise InputError(f"--radius {c.radius_s:g}: shorter than one BVH frame ({1.0 / self.fps:.4f} s at "
                             f"{self.fps} fps); give at least that, or leave it out for the whole take")
        frame = self.bvh_frame(c.at_s)
        for i, other in enumerate(existing, 1):
            if other.bone == c.bone and self.bvh_frame(other.at_s) == frame:
                raise InputError(f"constraint {i} ({other.describe()}) already acts on bone {c.bone} at BVH "
                                 f"frame {frame} ({self.fps} fps); keep one of them (--remove {i} first)")
