"""`mocap orient CAPTURE --range board.toml -o directions.csv`: each limb's direction.

CAPTURE (decoded capture or WAV recording) must start with pose A then pose B; their
intervals are found automatically or given as --pose-a T0:T1 --pose-b T0:T1 (seconds).
Writes the directions CSV (processing/directions.py) and the session calibration used
(default: next to it, `<out>.session.toml`).
"""
from __future__ import annotations

import os

from ..calibfile import read_decode, read_range, read_session, write_session
from ..decode import blame_polarity, resolve_settings
from ..core.layout import N_SENSORS
from ..core.orientation import METHODS
from ..directions import only_worn, write_directions
from ..errors import InputError
from ..orient import OrientSettings, RangeRecording, orient_take
from ..smoothing import Smoothing
from ._load import load_capture, recorded_polarity


def _sensors(text: str) -> list[int]:
    """'s1,s2,s3' -> [0, 1, 2]."""
    from ..rig import SENSORS
    names = [x.strip() for x in text.split(",") if x.strip()]
    if not names or len(set(names)) != len(names) or any(x not in SENSORS for x in names):
        raise InputError(f"--sensors {text!r}: expected distinct names from {', '.join(SENSORS)}, comma-separated")
    return sorted(SENSORS.index(x) for x in names)


def _interval(text: str, name: str):
    try:
        a, b = (float(x) for x in text.split(":"))
    except ValueError:
        raise InputError(f"--{name} expects T0:T1 in seconds (e.g. 0.5:1.8), not {text!r}") from None
    if not b > a >= 0:
        raise InputError(f"--{name} {text}: expected 0 <= T0 < T1")
    return a, b


def add_parser(sub):
    p = sub.add_parser("orient", help="limb directions from a capture and a board calibration",
                       description=__doc__)
    p.add_argument("capture", help="decoded capture (.csv/.npz) or WAV recording")
    p.add_argument("--range", required=True, help="board calibration from `mocap calibrate-range`")
    p.add_argument("--pose-a", help="pose A interval T0:T1 (s); default: found")
    p.add_argument("--pose-b", help="pose B interval T0:T1 (s); default: found")
    p.add_argument("--session", help="reuse this session calibration instead of the poses")
    p.add_argument("--sensors", metavar="LIST", help="the sensors worn, e.g. s1,s2,s3 (default: all five); "
                   "the others may lie anywhere and are not calibrated")
    p.add_argument("--method", choices=METHODS, default="pitch-roll")
    p.add_argument("--pose-method", choices=("wahba", "two"), default="wahba")
    p.add_argument("--dynamic", choices=("compensate", "none"), default="compensate",
                   help="reduce the body's own acceleration (default) or assume it away")
    p.add_argument("--smooth", metavar="W,ORDER", help="Savitzky-Golay smoothing, e.g. 9,3")
    p.add_argument("-o", "--out", required=True, help="directions CSV to write")
    p.add_argument("--session-out", help="session calibration to write (default OUT.session.toml)")
    p.set_defaults(func=run)


def run(args) -> int:
    cal, source = read_range(args.range)
    try:
        sm = Smoothing.parse(args.smooth) if args.smooth else None
    except ValueError as e:
        raise InputError(str(e)) from None
    if (args.pose_a is None) != (args.pose_b is None):
        raise InputError("give both --pose-a and --pose-b, or neither")
    worn = _sensors(args.sensors) if args.sensors else list(range(N_SENSORS))
    if args.sensors and args.session:
        raise InputError("--sensors chooses which sensors the poses calibrate; with --session the mountings "
                         "come from that session: give one or the other")
    pa = _interval(args.pose_a, "pose-a") if args.pose_a else None
    pb = _interval(args.pose_b, "pose-b") if args.pose_b else None
    mountings = read_session(args.session)[1] if args.session else None
    tables = ([read_decode(args.session)] if args.session else []) + [read_decode(args.range)]
    frames, meta = load_capture(args.capture, resolve_settings(tables, cal))
    s = OrientSettings(method=args.method, pose_method=args.pose_method, dynamic=args.dynamic, smoothing=sm)
    try:
        d, pose = orient_take(frames, cal, s, pa, pb, mountings, sensors=worn)
    except RangeRecording as e:
        raise InputError(f"{os.path.basename(args.capture)} {e.reason}") from None
    except InputError as e:
        raise blame_polarity(frames, e) from None
    d.meta["source"] = os.path.basename(args.capture)
    write_directions(args.out, d if mountings is not None else only_worn(d, worn))
    sess = args.session_out or os.path.splitext(args.out)[0] + ".session.toml"
    if mountings is None:
        write_session(sess, cal, source or os.path.basename(args.range), pose, recorded_polarity(frames, meta))
        per = " ".join(f"s{k + 1} {r['angle_deg']:.1f}/{r['residual_deg']:.2f}"
                       for k, r in enumerate(pose["sensor"]) if not r.get("unused"))
        print(f"{args.out}: {len(d.seq)} frames; poses A {pose['pose_a_s'][0]:.2f}-{pose['pose_a_s'][1]:.2f} s, "
              f"B {pose['pose_b_s'][0]:.2f}-{pose['pose_b_s'][1]:.2f} s; A-B angle/residual deg: {per}; "
              f"session: {sess}")
    else:
        print(f"{args.out}: {len(d.seq)} frames with the mountings of {args.session}")
    return 0
