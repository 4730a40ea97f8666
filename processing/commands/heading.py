"""`mocap heading TAKE/ --bone B --key T:DEG [--key T:DEG ...] [--interp cubic|linear]`:
key a bone's heading, the rotation about the vertical that gravity cannot show (thesis eq. 17).

The keys are the bone's `[[heading]]` table in TAKE/edits.toml (docs/TAKE.md); a key at a time
that already has one replaces it. `--list` prints every bone's keys, `--clear` removes the
bone's curve. `mocap process TAKE/` then recomputes only the export.
"""
from __future__ import annotations

from pathlib import Path


def add_parser(sub):
    p = sub.add_parser("heading", help="key a bone's heading about the vertical in a take's edits",
                       description=__doc__)
    p.add_argument("take", type=Path, metavar="TAKE", help="the take folder")
    p.add_argument("--bone", help="the rig bone")
    p.add_argument("--key", action="append", default=[], metavar="T:DEG",
                   help="a key: time (s) and heading (degrees, counter-clockwise seen from above); repeatable")
    p.add_argument("--interp", choices=("cubic", "linear"), help="interpolation (default: keep, else cubic)")
    p.add_argument("--list", action="store_true", help="print the take's heading keys")
    p.add_argument("--clear", action="store_true", help="remove the bone's heading curve")
    p.set_defaults(func=run)


def _key(text: str) -> tuple[float, float]:
    from ..errors import InputError
    try:
        t, deg = (float(x) for x in text.split(":"))
    except ValueError:
        raise InputError(f"--key expects TIME:DEGREES (e.g. 3.5:-40), not {text!r}") from None
    return t, deg


def run(args) -> int:
    from ..edits import load_edits, save_edits
    from ..errors import InputError
    from ..rig import load_rig
    from ..take_folder import EDITS_FILE, load_take
    from .warp import TakeContext

    path = args.take / EDITS_FILE
    edits = load_edits(path)
    if args.list:
        for c in edits.headings.values():
            keys = ", ".join(f"{t:g} s: {d:g} deg" for t, d in c.keys)
            print(f"{c.bone} ({c.interp}): {keys}")
        if not edits.headings:
            print(f"{path}: no heading keys")
        return 0
    if not args.bone:
        raise InputError("give --bone (and --key T:DEG, or --clear), or --list")
    rig = load_rig(load_take(args.take).rig)
    rig.index(args.bone)
    if args.clear:
        if edits.headings.pop(args.bone, None) is None:
            raise InputError(f"bone {args.bone!r} has no heading keys in {path}")
    else:
        if not args.key:
            raise InputError("give at least one --key T:DEG (or --clear)")
        given = [_key(k) for k in args.key]
        times = TakeContext.of(args.take).times  # None before the take is processed
        for text, (t, _) in zip(args.key, given):
            if times is not None and not 0.0 <= t <= times[-1]:  # a slip (ms for s), not a key
                raise InputError(f"--key {text}: {t:g} s is outside the take (0–{times[-1]:.3f} s on its clock)")
        old = edits.headings.get(args.bone)
        keys = {} if old is None else {float(t): float(d) for t, d in old.keys}
        keys.update(given)
        interp = args.interp or (old.interp if old is not None else "cubic")
        edits.set_heading(args.bone, sorted(keys.items()), interp)
    save_edits(path, edits)
    c = edits.headings.get(args.bone)
    print(f"{path}: {args.bone}: " + ("heading removed" if c is None else f"{len(c.keys)} keys ({c.interp})"))
    return 0
