"""`mocap warp TAKE/`: add, list or remove the take's motion-warping constraints (docs/WARPING.md).

The constraints are the `[[warp]]` tables of TAKE/edits.toml; nothing else in the take changes,
so the edit is non-destructive and `mocap process`/`mocap export` apply it (heading, warp, chain).
"""
from __future__ import annotations

import argparse
import os
import tomllib
from pathlib import Path

import tomli_w

from ..errors import InputError
from ..warp import MODES, WarpConstraint, parse_constraints

EDITS_FILE = "edits.toml"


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
    path = edits_path(args.take)
    doc = load_edits(path)
    constraints = parse_constraints(doc.get("warp"))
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
        save_warp(path, doc, constraints)
        print(f"removed {args.remove}: {gone.describe()}")
        return 0
    if args.bone is None or args.at is None or (args.dir is None and args.pos is None):
        raise InputError("give --bone, --at and --dir or --pos to add a constraint (or --list, --remove N)")
    c = WarpConstraint(args.bone, args.at, direction=args.dir, position=args.pos, mode=args.mode,
                       radius_s=args.radius)
    _check_bone(args.take, c.bone)
    constraints.append(c)
    save_warp(path, doc, constraints)
    print(f"added {len(constraints)}: {c.describe()}")
    return 0


def edits_path(take: Path) -> Path:
    if not take.is_dir():
        raise InputError(f"{take}: not a take folder")
    return take / EDITS_FILE


def load_edits(path: Path) -> dict:
    """The whole edits document ({} if the file does not exist yet)."""
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        return {}
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{path}: not valid TOML ({e})") from None


def save_warp(path: Path, doc: dict, constraints: list[WarpConstraint]) -> None:
    """Rewrite the [[warp]] array, keeping every other section of the document; atomic."""
    doc = dict(doc)
    doc.pop("warp", None)
    if constraints:
        doc["warp"] = [c.to_dict() for c in constraints]
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(tomli_w.dumps(doc))
    os.replace(tmp, path)


def _check_bone(take: Path, bone: str) -> None:
    """If the take has its rig (TAKE/rig.toml), the bone must be one of it; the time range is
    checked when the warp is applied (the take's frames are needed)."""
    rig_file = take / "rig.toml"
    if rig_file.exists():
        from ..rig import load_rig

        load_rig(rig_file).index(bone)
