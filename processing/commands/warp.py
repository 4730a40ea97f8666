"""`mocap warp TAKE/`: add, list or remove the take's motion-warping constraints (docs/WARPING.md).

The constraints are the `[[warp]]` tables of TAKE/edits.toml; nothing else in the take changes,
so the edit is non-destructive and `mocap process`/`mocap export` apply it (heading, warp, chain).
"""
from __future__ import annotations

import argparse
import tomllib
from pathlib import Path

from ..directions import read_directions
from ..edits import load_edits, save_edits
from ..errors import InputError
from ..rig import load_rig
from ..take import EDITS_FILE, OUT_DIR, TAKE_FILE
from ..warp import MODES, WarpConstraint

DEFAULT_RIG = "full_body"  # the rig a take without `rig` in take.toml uses (processing.take.load_take)


def add_parser(sub) -> None:
    p = sub.add_parser("warp", help="add, list or remove pose constraints that warp a take's motion",
                       description="Pose constraints for motion warping (docs/WARPING.md), kept in TAKE/edits.toml. "
                                   "A vector starting with a minus sign needs '=': --dir=-0.2,0.9,0.4.")
    p.add_argument("take", type=Path, metavar="TAKE", help="the take folder")
    p.add_argument("--bone", help="the bone to constrain (a rig bone name)")
    p.add_argument("--at", type=float, metavar="SECONDS", help="the constraint's time on the take's clock")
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
    adding = any(v is not None for v in (args.bone, args.at, args.dir, args.pos, args.radius))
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
    if args.bone is None or args.at is None or (args.dir is None and args.pos is None):
        raise InputError("give --bone, --at and --dir or --pos to add a constraint (or --list, --remove N)")
    c = WarpConstraint(args.bone, args.at, direction=args.dir, position=args.pos, mode=args.mode,
                       radius_s=args.radius)
    check_against_take(args.take, c)
    edits.warp = [*edits.warp, c.to_dict()]
    save_edits(path, edits)
    print(f"added {len(edits.warp)}: {c.describe()}")
    return 0


def check_against_take(take: Path, c: WarpConstraint) -> None:
    """The bone must be in the take's rig (take.toml's `rig`, default as processing.take); the
    time must be inside the take once it has been processed (out/directions.csv). A take not yet
    processed is checked again when the warp is applied."""
    rig_name = DEFAULT_RIG
    if (take / TAKE_FILE).exists():
        try:
            rig_name = tomllib.loads((take / TAKE_FILE).read_text()).get("rig", DEFAULT_RIG)
        except tomllib.TOMLDecodeError as e:
            raise InputError(f"{take / TAKE_FILE}: not valid TOML ({e})") from None
    rig = load_rig(take / rig_name if (take / rig_name).exists() else rig_name)
    rig.index(c.bone)
    done = take / OUT_DIR / "directions.csv"
    if done.exists():
        t = read_directions(done).time_s
        if len(t) and not t[0] <= c.at_s <= t[-1]:
            raise InputError(f"--at {c.at_s:g}: outside the take ({t[0]:.3f}–{t[-1]:.3f} s)")
