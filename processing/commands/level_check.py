"""`mocap level-check IN.wav [--seconds 5] [--json]`: is the capture level right?"""
from __future__ import annotations

import json

from ..levelcheck import format_report, level_check_file, report_dict


def add_parser(sub) -> None:
    p = sub.add_parser(
        "level-check", help="check a few seconds of line-in: levels, clipping, sync, cycle rate",
        description="Read the first seconds of a recording (a test take, or the segment the "
        "recorder is writing) and report each channel's peak and swing, clipping, which "
        "channel carries the sync and whether it is inverted, the cycle rate, the card's "
        "AC-coupling corner and hum, and where sync or signal went missing. Exit status 1 "
        "when there is something to fix.")
    p.add_argument("input", metavar="IN.wav")
    p.add_argument("--seconds", type=float, default=5.0, metavar="S",
                   help="seconds to read from the start (default 5; 0: the whole file)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    r = level_check_file(args.input, args.seconds)
    print(json.dumps(report_dict(r), indent=1) if args.json else format_report(r))
    return 0 if r.ok else 1
