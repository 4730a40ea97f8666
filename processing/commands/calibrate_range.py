"""`mocap calibrate-range RANGE -o board.toml`: per-axis offsets and gains of a board.

RANGE is a recording (WAV) or a decoded capture in which each sensor was held still
in all six axis-aligned orientations (docs/CALIBRATION.md).
"""
from __future__ import annotations

import os
from dataclasses import replace

import numpy as np

from .. import slot_timing
from ..calibfile import write_board
from ..core.calibration import CalibrationError, check_coverage, fit_ellipsoid, fit_minmax
from ..core.layout import N_SENSORS
from ..core.runs import runs
from ..core.still import StillSettings, in_intervals, still_intervals, still_mask
from ..errors import InputError
from ._load import load_capture, recorded_polarity

# Range recordings hold each orientation ~1 s between jerks: short windows find the holds.
RANGE_STILL = StillSettings(window_s=0.1, max_std=0.003, min_duration_s=0.1, trim_s=0.03)
METHODS = ("ellipsoid", "minmax", "ellipsoid-cross")


def range_still(time_s, seq, values, s: StillSettings = RANGE_STILL) -> np.ndarray:
    """(n, 5) bool: where each sensor held still, judged against its own swing (~1 g)."""
    dev = np.abs(values - np.median(values, 0))
    scale = np.percentile(dev, 99.5, axis=0).reshape(N_SENSORS, 3).max(1)
    cols = []
    for k in range(N_SENSORS):
        m = still_mask(time_s, values[:, 3 * k:3 * k + 3], max(scale[k], 1e-9), s, seq)
        cols.append(in_intervals(time_s, still_intervals(time_s, m, s)))
    return np.column_stack(cols)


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
