"""`mocap calibrate-range RANGE -o board.toml`: per-axis offsets and gains of a board.

RANGE is a recording (WAV) or a decoded capture in which each sensor was held still
in all six axis-aligned orientations (docs/CALIBRATION.md).
"""
from __future__ import annotations

import os
from dataclasses import replace

from .. import slot_timing
from ..calibfile import write_board
from ..core.calibration import CalibrationError, check_coverage, fit_ellipsoid, fit_minmax
from ..core.runs import runs
from ..core.still import range_still
from ..errors import InputError
from ._load import load_capture, recorded_polarity

METHODS = ("ellipsoid", "minmax", "ellipsoid-cross")


def calibrate(frames, method="ellipsoid"):
    fr = frames[frames.good]
    if len(fr) < 10:
        raise InputError(f"the range recording holds {len(fr)} good frames; expected several seconds")
    still = range_still(fr.time_s, fr.seq, fr.values)
    try:
        check_coverage(fr.values, still)
        if method == "ellipsoid":
            cal = fit_ellipsoid(fr.values, still)
        elif method == "ellipsoid-cross":
            cal = fit_ellipsoid(fr.values, still, cross=True)
        else:
            cal = fit_minmax(fr.time_s, fr.values, still)
    except CalibrationError as e:
        raise InputError(str(e)) from None
    # The sensors turn together between the holds: their lags tell when in its cycle the
    # board samples each input (measured over the longest gap-free stretch).
    run = fr[max(runs(fr.seq), key=lambda r: r.stop - r.start)]
    return replace(cal, slot_timing=slot_timing.measure(run.time_s, cal.apply(run.values)))


def add_parser(sub):
    p = sub.add_parser("calibrate-range", help="per-axis offsets and gains from a range recording",
                       description=__doc__)
    p.add_argument("range", help="range recording (WAV) or decoded capture (.csv/.npz)")
    p.add_argument("-o", "--out", required=True, help="board calibration to write (TOML)")
    p.add_argument("--method", choices=METHODS, default="ellipsoid",
                   help="ellipsoid fit over still orientations (default) or the thesis's min/max")
    p.set_defaults(func=run)


def run(args) -> int:
    frames, meta = load_capture(args.range)
    cal = calibrate(frames, args.method)
    write_board(args.out, cal, os.path.basename(args.range), recorded_polarity(frames, meta))
    timing = ("not measured (the sensors did not turn together in step)" if cal.slot_timing is None else
              f"{cal.slot_timing:.2f} (1: each input in its own slot, 0: all at the cycle's start)")
    print(f"{args.out}: {cal.method}, residual {cal.residual_g * 1000:.2f} mg rms over still frames; "
          f"slot timing {timing}")
    return 0
