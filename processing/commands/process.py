"""`mocap process TAKE/`: decode, calibrate, orient, then heading, warp, chain and export the
take (docs/TAKE.md). Each stage's result is cached in TAKE/.cache under a hash of its inputs
and settings, so a re-run recomputes only what changed (editing TAKE/edits.toml: the export).
"""
from __future__ import annotations

import sys


def add_parser(sub):
    p = sub.add_parser("process", help="run a take folder through decode -> calibrate -> orient -> export",
                       description=__doc__)
    p.add_argument("take", metavar="TAKE", help="the take folder (docs/TAKE.md)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..take import process_take

    res = process_take(args.take, progress=None if args.quiet else _stderr)
    for name, path in res.outputs.items():
        print(f"{name}: {path}")
    for note in res.notes:  # warnings, not progress: said with -q too
        _stderr(note)
    return 0


def _stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)
