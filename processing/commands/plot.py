"""`mocap plot TARGET -o DIR`: PNG plots of what TARGET holds.

- a directions CSV (`mocap orient`): elevation.png, per sensor, dynamic flag shaded;
- a range recording (WAV) or capture: coverage.png, which orientations were visited;
- a take folder: the take's plots (processing.take.plot_take).
"""
from __future__ import annotations

import os

import numpy as np

from ..errors import InputError


def _kind(path) -> str:
    if os.path.isdir(path):
        return "take"
    try:
        with open(path, "rb") as f:
            head = f.read(65536)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file or folder") from None
    if head[:4] in (b"RIFF", b"RF64", b"PK\x03\x04"):
        return "range"
    lines = [ln for ln in head.decode("utf-8", "replace").splitlines() if ln and not ln.startswith("#")]
    cols = lines[0].split(",") if lines else []
    if "s1_dx" in cols:
        return "directions"
    if "s1_x" in cols:
        return "range"
    raise InputError(f"{path}: not a directions CSV, capture, WAV recording or take folder")


def add_parser(sub):
    p = sub.add_parser("plot", help="PNG plots of a directions CSV, a range recording or a take",
                       description=__doc__)
    p.add_argument("target", help="directions CSV, range recording/capture, or take folder")
    p.add_argument("-o", "--out", required=True, help="folder to write the PNGs into")
    p.add_argument("--range", help="board calibration to use for a coverage plot (default: fit one)")
    p.set_defaults(func=run)


def run(args) -> int:
    kind = _kind(args.target)
    os.makedirs(args.out, exist_ok=True)
    if kind == "take":
        try:
            from ..take import plot_take
        except ImportError:
            raise InputError("take plots need processing.take.plot_take, which this build lacks") from None
        written = plot_take(args.target, args.out)
        for w in written or []:
            print(w)
        return 0
    if kind == "directions":
        from ..directions import read_directions
        from ..plot.orientation import plot_elevation

        out = os.path.join(args.out, "elevation.png")
        plot_elevation(read_directions(args.target), out)
        print(out)
        return 0
    from ..calibfile import read_range
    from ..core.calibration import CalibrationError, fit_ellipsoid, fit_minmax
    from ..plot.orientation import plot_coverage
    from ..core.still import range_still
    from ._load import load_frames

    frames, _ = load_frames(args.target)
    fr = frames[frames.good]
    if len(fr) < 10:
        raise InputError(f"{args.target}: {len(fr)} good frames; nothing to plot")
    still = range_still(fr.time_s, fr.seq, fr.values)
    if args.range:
        cal = read_range(args.range)[0]
    else:
        try:
            cal = fit_ellipsoid(fr.values, still)
        except CalibrationError:  # a recording that misses orientations: show it anyway
            cal = fit_minmax(fr.time_s, fr.values, np.ones_like(still))
    out = os.path.join(args.out, "coverage.png")
    plot_coverage(cal.apply(fr.values), still, out)
    print(out)
    return 0
