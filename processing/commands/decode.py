"""`mocap decode IN.wav [IN2.wav ...] -o capture.csv|capture.npz`"""
from __future__ import annotations

import sys

from ..capture import write_capture
from ..decode import decode_files, summary
from ..errors import InputError


def add_parser(sub) -> None:
    p = sub.add_parser("decode", help="decode line-in recordings to one frame per cycle",
                       description="Decode WAV recordings (several files: consecutive segments "
                       "of one recording) into a capture: CSV, or the binary .npz format.")
    p.add_argument("inputs", nargs="+", metavar="IN.wav")
    p.add_argument("-o", "--output", required=True, metavar="CAPTURE",
                   help="output file: .csv, or .npz for the compact binary format")
    p.add_argument("--sync-channel", choices=("left", "right"),
                   help="force the sync channel (default: found from the signal)")
    p.add_argument("--inverted", choices=("yes", "no"),
                   help="force the polarity (default: found from the signal)")
    p.add_argument("--corner-hz", type=float, metavar="HZ",
                   help="force the AC-coupling corner of the multiplexer channel (0: DC-coupled)")
    p.add_argument("--keep-hum", action="store_true", help="do not remove mains hum")
    p.add_argument("--range", metavar="BOARD.toml",
                   help="the board's range or session calibration: evidence for the polarity "
                        "(|f| = 1 g at rest), and its [decode] settings unless the flags say otherwise")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar or summary")
    p.set_defaults(func=run)


def run(args) -> int:
    settings = {}
    if args.range:
        from ..calibfile import read_decode, read_range
        from ..decode import resolve_settings
        settings = resolve_settings([read_decode(args.range)], read_range(args.range)[0])
    if args.sync_channel:
        settings["sync_channel"] = 0 if args.sync_channel == "left" else 1
    if args.inverted:
        settings["inverted"] = args.inverted == "yes"
    if args.corner_hz is not None:
        if not 0 <= args.corner_hz <= 100:
            raise InputError(f"--corner-hz {args.corner_hz}: expected 0 (DC) to 100 Hz")
        settings["corner_hz"] = args.corner_hz
    if args.keep_hum:
        settings["remove_hum"] = False
    frames, st, meta = decode_files(args.inputs, settings, progress=not args.quiet)
    write_capture(args.output, frames, meta)
    if not args.quiet:
        print(f"mocap decode: {summary(st, frames)} -> {args.output}", file=sys.stderr)
    return 0
