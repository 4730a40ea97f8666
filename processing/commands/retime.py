"""`mocap retime`: move an animation's keys to the timing the actor performed (docs/RETIMING.md).

    mocap retime keys.json --object hand --take TAKE/ --sensor s3 -o retimed.json
    mocap retime anim.bvh --object RightHand --capture cap.csv --calibration board.toml \\
        --sensor s3 -o retimed.bvh --plot retime.png
    mocap retime ... --method peaks --peaks peaks.json   # the thesis's method, edited peaks

Writes the retimed animation, the time map (OUT.timemap.csv) and the peaks file
(OUT.peaks.json, or --peaks FILE when it does not exist yet; an existing --peaks
FILE is read and re-applied instead of detecting peaks). With --take, the peaks
the method uses (--method peaks, --anchor-peaks) live in TAKE/edits.toml [retime]
instead: detected once, then edited there; delete the table to detect again.
"""
from __future__ import annotations

from pathlib import Path


def add_parser(sub):
    p = sub.add_parser("retime", help="retime keyframes to the actor's performance (sensor acceleration)",
                       description=__doc__, formatter_class=_raw())
    p.add_argument("keys", help="the keyed animation: a key file (.json) or a BVH; or a slow take folder "
                   "(two passes: every sensor)")
    p.add_argument("--object", help="the keyed object (JSON) or joint (BVH) the sensor rode on "
                   "(without it a BVH or a take is matched on every sensor)")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--take", help="the performance: a take folder")
    src.add_argument("--capture", help="the performance: a capture (.csv/.npz) with --calibration")
    p.add_argument("--calibration", help="board or session calibration for --capture")
    p.add_argument("--sensor", help="s1..s5, or the rig bone it drives (take); one-sensor path")
    p.add_argument("--fps", type=int, help="two passes: output frame rate (default: the natural take's)")
    p.add_argument("--bones", help="keyed BVH, every sensor: a TOML table rig bone = \"BVH joint\" "
                   "(or \"Joint->Child\"); default: the rig's bone names, else the BVH's usual names (CMU, Mixamo, ...)")
    p.add_argument("--span", type=_span, metavar="T0:T1",
                   help="the acted part of the performance, seconds (a take starts with its calibration poses)")
    p.add_argument("-o", "--output", required=True, help="retimed animation (.json for keys, .bvh for a BVH)")
    p.add_argument("--method", choices=("dtw", "peaks"),
                   help="dtw (default) or the thesis's paired peaks")
    p.add_argument("--peaks", help="peaks file: read if it exists (user-edited), else written")
    p.add_argument("--anchor-peaks", action="store_true", help="dtw: pass through the paired peaks")
    p.add_argument("--pairing", choices=("strict", "in-order"),
                   help="peaks: strict = equal counts required (default); in-order = pair the first ones")
    p.add_argument("--threshold", type=float, help="peak threshold, g (default from the curve)")
    p.add_argument("--epsilon", type=float, help="peak slope-change threshold, g/s (default from the curve)")
    p.add_argument("--band", type=float, help="dtw band half-width, fraction of the duration (default 0.3)")
    p.add_argument("--max-slope", type=int, help="dtw slope limit K: speed ratio within [1/K, K] (default 2)")
    p.add_argument("--open", type=float, help="dtw: the action may start/end this many s "
                   "into the performance's start/end (default 0.5)")
    p.add_argument("--unit-m", type=float, help="BVH: metres per file unit (default 0.01, cm; "
                   "every sensor: guessed from the figure's height)")
    p.add_argument("--up", choices=("x", "y", "z"), help="BVH: the up axis (default y; every sensor: y only)")
    p.add_argument("--map", help="time map CSV (default OUT.timemap.csv)")
    p.add_argument("--plot", help="write a PNG of both curves, peaks, pairs and the time map")
    p.set_defaults(func=run)


# The one-sensor path's options with their defaults (None on the command line: given or not, the
# every-sensor paths refuse what they would not use, _retime_twopass.refuse_unused)
ONE_SENSOR_DEFAULTS = {"method": "dtw", "pairing": "strict", "band": 0.3, "max_slope": 2, "open": 0.5, "up": "y"}


def _span(text: str) -> tuple[float, float]:
    import argparse

    try:
        a, b = (float(v) for v in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected T0:T1 in seconds, got {text!r}") from None
    return a, b


def _raw():
    import argparse

    return argparse.RawDescriptionHelpFormatter


def run(args) -> int:
    import numpy as np

    from ..bvh import read_bvh, write_bvh
    from ..errors import InputError, MocapError
    from ..retime import apply, keys, performance, timemap
    from ..retime.dtw import DtwSettings
    from ..retime.peaks import PeakSettings
    from ..retime.peakstore import choose_peaks, peak_store
    from ..retime.pipeline import RetimeSettings, curves_for, retime

    from ._retime_twopass import run as run_twopass, wants_twopass

    # before the match (tens of seconds on a long take), not after it: where the results go
    for opt, given in (("-o", args.output), ("--map", args.map), ("--plot", args.plot), ("--peaks", args.peaks)):
        if given and not Path(given).resolve().parent.is_dir():
            raise InputError(f"{opt} {given}: no folder {Path(given).parent} to write it in")
    if wants_twopass(args):
        return run_twopass(args)
    if args.object is None or args.sensor is None:
        raise InputError("a key file retimes on one sensor: give --object NAME and --sensor s1..s5")
    if args.fps is not None:
        raise InputError("--fps is for a slow take retimed on every sensor; the one-sensor path keeps "
                         "the animation's own frames")
    if args.bones is not None:
        raise InputError("--bones is for a BVH retimed on every sensor (without --object); the one-sensor "
                         "path names its joint with --object")
    for name, default in ONE_SENSOR_DEFAULTS.items():
        if getattr(args, name) is None:
            setattr(args, name, default)
    if args.unit_m is None:
        args.unit_m = 0.01
    src, out = Path(args.keys), Path(args.output)
    is_bvh = src.suffix.lower() == ".bvh"
    if is_bvh != (out.suffix.lower() == ".bvh"):
        raise InputError(f"{out}: a {'BVH' if is_bvh else 'key file'} retimes to a "
                         f"{'.bvh' if is_bvh else '.json'} output")
    if args.capture and not args.calibration:
        raise InputError("--capture needs --calibration (board.toml from `mocap calibrate-range`)")
    settings = RetimeSettings(method=args.method, pairing=args.pairing, anchor_peaks=args.anchor_peaks,
                              open_s=args.open,
                              peaks=PeakSettings(threshold_g=args.threshold, epsilon_g_per_s=args.epsilon),
                              dtw=DtwSettings(band=args.band, max_slope=args.max_slope))
    rate = settings.rate_hz
    if is_bvh:
        motion = read_bvh(src)
        if motion.n_frames == 0:
            raise InputError(f"{src}: the BVH has no frames (Frames: 0); nothing to retime")
        path = keys.object_path_from_bvh(motion, args.object, rate, args.unit_m, args.up)
    else:
        anim = keys.read_keys(src)
        path = keys.object_path_from_keys(anim, args.object, rate)
    perf = (performance.from_take(args.take, args.sensor) if args.take
            else performance.from_capture(args.capture, args.calibration, args.sensor))
    if args.span:
        whole = perf.span
        perf = perf.cut(*args.span)
        if args.span[0] < whole[0] - 1e-6 or args.span[1] > whole[1] + 1e-6:  # said, not clamped unseen
            print(f"retime: --span {args.span[0]:g}:{args.span[1]:g} reaches past the performance "
                  f"({whole[0]:.2f}-{whole[1]:.2f} s); matched over {perf.span[0]:.2f}-{perf.span[1]:.2f} s")
    elif args.take:  # a take begins with its calibration poses, which keys never match: start
        # --open before where the actor leaves pose B (the still test sees a gentle start late;
        # the match may begin up to --open inside the span), and say so
        from .take_info import take_info
        start = max(take_info(Path(args.take))["markers"]["motion_start"] - args.open, perf.span[0])
        perf = perf.cut(start, perf.span[1])
        print(f"retime: no --span: the take from {start:.2f} s ({args.open:g} s before the actor leaves pose B) "
              f"to its end, {perf.span[1]:.2f} s")
    curves = curves_for(path, perf, settings)
    store = peak_store(out, args.take, args.peaks, settings.method == "peaks" or settings.anchor_peaks)
    chosen = choose_peaks(store, curves, settings, args.object, perf.sensor)
    try:
        result = retime(curves, settings, chosen.given)
    except MocapError as e:
        if chosen.wrote:
            raise MocapError(f"{e} (detected peaks are in {store.path})") from None
        raise
    tm = result.time_map
    if is_bvh:
        new, start = apply.retime_bvh(motion, tm, perf.span)
        write_bvh(out, new)
        what = f"{new.n_frames} frames at {motion.fps:.4g} fps from {start:.3f} s of the performance"
    else:
        keys.write_keys(out, apply.retime_keys(anim, tm, perf.span))
        what = f"{anim.key_times().size} key times moved"
    map_path = Path(args.map) if args.map else out.with_suffix(".timemap.csv")
    timemap.write_csv(map_path, tm)
    if args.plot:
        from ..plot.retime import plot_retime

        obj_pk, sen_pk = (result.object_peaks_s, result.sensor_peaks_s) if result.object_peaks_s is not None \
            else ((chosen.detected[0].time_s, chosen.detected[1].time_s) if chosen.detected else (None, None))
        plot_retime(args.plot, curves, result, obj_pk, sen_pk)
    conf = tm.confidence[~np.isnan(tm.confidence)]
    low = f", lowest segment confidence {conf.min():.2f}" if conf.size else ""
    print(f"retime ({result.method}): {what} -> {out}; time map {map_path}"
          f"{'; peaks ' + str(store.path) if chosen.wrote else ''}{low}")
    return 0

