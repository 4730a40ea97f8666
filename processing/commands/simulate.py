"""`mocap simulate recording|take|range ... -o DIR/NAME`: render line-in WAVs with their truth.

    mocap simulate recording --fs 44100 --hp 25,20 --cycle-hz 57 -o out/r03
    mocap simulate take --motion reach --speed 0.25 --board-seed 7 -o out/take
    mocap simulate take --motion walk.bvh --bones 'RightArm->RightForeArm,...' -o out/walk
    mocap simulate range --board-seed 7 -o out/range

Writes NAME.wav, NAME.truth.csv, NAME.json (and NAME.truth.json for takes and range
recordings); docs/SIMULATOR.md describes what is modelled. tools/simulate.py is the same.
"""
from __future__ import annotations

import argparse
import os
import sys

from ..errors import InputError


def _floats(text: str, n: int | None, what: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise InputError(f"{what} {text!r}: expected comma-separated numbers") from None
    if n is not None and len(vals) != n:
        raise InputError(f"{what} {text!r}: expected {n} comma-separated numbers")
    return vals


def _corner(text: str) -> tuple:
    """'25,20' -> (25, 20); '10' -> (10, 10); 'dc' -> (None, None); 'dc,10' -> (None, 10)."""
    parts = [p.strip().lower() for p in text.split(",")]
    if len(parts) == 1:
        parts = parts * 2
    if len(parts) != 2:
        raise InputError(f"--hp {text!r}: expected HZ, LEFT,RIGHT or 'dc'")
    try:
        return tuple(None if p in ("dc", "none", "0") else float(p) for p in parts)
    except ValueError:
        raise InputError(f"--hp {text!r}: expected HZ, LEFT,RIGHT or 'dc'") from None


def _recorder_options(p: argparse.ArgumentParser, duration: bool) -> None:
    g = p.add_argument_group("recorder and board (defaults: the nominal case)")
    g.add_argument("--fs", type=int, default=48000, help="sample rate, Hz (default 48000)")
    g.add_argument("--fmt", choices=("int16", "int24", "float32"), default="int16", help="WAV sample format")
    if duration:
        g.add_argument("--duration", type=float, default=10.0, metavar="S", help="length, seconds (default 10)")
    g.add_argument("--seed", type=int, default=0, help="random seed of the render (noise, glitches, jitter)")
    g.add_argument("--hp", default="10", metavar="HZ[,HZ]|dc", help="AC-coupling corner(s), left,right (default 10)")
    g.add_argument("--cycle-hz", type=float, default=60.0, help="multiplexer cycle rate (default 60)")
    g.add_argument("--drift", type=float, default=0.0005, metavar="FRAC/S", help="rate drift per second (default 0.0005)")
    g.add_argument("--wobble", type=float, default=0.01, metavar="FRAC", help="slow rate wobble (default 0.01)")
    g.add_argument("--jitter", type=float, default=0.0005, metavar="FRAC", help="per-slot jitter (default 0.0005)")
    g.add_argument("--gain", type=float, default=0.4, metavar="FS/V", help="recorder gain, full scale per volt (default 0.4)")
    g.add_argument("--invert", action="store_true", help="invert both channels")
    g.add_argument("--swap", action="store_true", help="swap left and right")
    g.add_argument("--hum", type=float, default=0.0, metavar="FS", help="mains hum amplitude, full scale")
    g.add_argument("--hum-hz", type=float, default=50.0, help="mains frequency (default 50)")
    g.add_argument("--hiss", type=float, default=1e-4, metavar="FS", help="hiss, full scale rms (default 1e-4)")
    g.add_argument("--dc-offset", default="0,0", metavar="L,R", help="DC offset, full scale")
    g.add_argument("--clip", type=float, default=1.0, metavar="FS", help="saturation level (default 1.0)")
    g.add_argument("--gap", action="append", default=[], metavar="T,DUR,silence|drop",
                   help="a recorder overrun at T seconds lasting DUR (repeatable)")
    g.add_argument("--sync-loss", action="append", default=[], metavar="T,DUR",
                   help="the sync channel missing from T for DUR seconds (repeatable)")
    g.add_argument("--glitch-prob", type=float, default=0.03, help="chance of a glitch per slot (default 0.03)")


def add_parser(sub) -> None:
    p = sub.add_parser("simulate", help="render simulated line-in recordings with their truth",
                       description=__doc__.split("\n\n")[0],
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    kinds = p.add_subparsers(dest="kind", metavar="KIND", required=True)
    r = kinds.add_parser("recording", help="five sensors tumbling: a plain decoder test recording")
    _recorder_options(r, duration=True)
    t = kinds.add_parser("take", help="pose A, pose B, then a motion")
    t.add_argument("--motion", default="arm-wave", help="arm-wave, reach, walk, or a BVH file (default arm-wave)")
    t.add_argument("--bones", help="five comma-separated 'Joint->Child' names, sensor 1..5 "
                   "(default: the full_body rig's five bones, found by the skeleton's usual names)")
    t.add_argument("--speed", type=float, default=1.0, help="playback speed of the motion (0.25: quarter speed)")
    t.add_argument("--board-seed", type=int, default=7, help="which board (offsets, gains, mounts)")
    t.add_argument("--fraction", type=float, default=0.6, help="sensor position along the bone, 0..1 (default 0.6)")
    t.add_argument("--unit-m", type=float, help="metres per BVH unit (default: guessed from the figure's height)")
    t.add_argument("--facing-deg", type=float, default=0.0, help="actor's facing in the BVH, about +Y from +Z")
    t.add_argument("--root-position", choices=("replace", "add"), default="replace",
                   help="BVH root position channels replace the root OFFSET (default) or add to it")
    _recorder_options(t, duration=False)
    g = kinds.add_parser("range", help="a board's range calibration: each axis up and down in turn")
    g.add_argument("--board-seed", type=int, default=7, help="which board (default 7)")
    g.add_argument("--hold", type=float, default=1.2, metavar="S", help="seconds per orientation (default 1.2)")
    _recorder_options(g, duration=False)
    for q in (r, t, g):
        q.add_argument("-o", "--output", required=True, metavar="DIR/NAME", help="writes NAME.wav, NAME.truth.csv, ...")
        q.add_argument("-q", "--quiet", action="store_true", help="do not list the files written")
        q.set_defaults(func=run)


def settings_from(args, duration: float | None = None):
    from ..simulate import LineInSettings
    gaps = []
    for g in args.gap:
        parts = g.split(",")
        if len(parts) != 3:
            raise InputError(f"--gap {g!r}: expected T,DUR,silence|drop")
        gaps.append((*_floats(",".join(parts[:2]), 2, "--gap"), parts[2].strip()))
    return LineInSettings(
        fs=args.fs, fmt=args.fmt, duration_s=duration if duration is not None else getattr(args, "duration", 10.0),
        seed=args.seed, cycle_hz=args.cycle_hz, drift_per_s=args.drift, wobble=args.wobble, jitter=args.jitter,
        glitch_prob=args.glitch_prob, hp_corner_hz=_corner(args.hp), gain_fs_per_v=args.gain, invert=args.invert,
        swap=args.swap, dc_offset_fs=tuple(_floats(args.dc_offset, 2, "--dc-offset")), hiss_fs=args.hiss,
        hum_fs=args.hum, hum_hz=args.hum_hz, clip_fs=args.clip, gaps=tuple(gaps),
        sync_loss=tuple(tuple(_floats(s, 2, "--sync-loss")) for s in args.sync_loss))


def load_motion(spec: str, root_position: str = "replace"):
    from ..bvh import read_bvh
    from ..motions import MOTIONS, builtin
    if spec in MOTIONS:
        return builtin(spec), spec
    if spec.lower().endswith(".bvh") or os.path.exists(spec):
        return read_bvh(spec, root_position=root_position), os.path.basename(spec)
    raise InputError(f"--motion {spec!r}: expected {', '.join(MOTIONS)} or a BVH file")


def run(args) -> int:
    from ..simulate import RangeSchedule, render_range, render_recording, render_take
    out = args.output[:-4] if args.output.lower().endswith(".wav") else args.output
    directory, name = os.path.split(out)
    if not name:
        raise InputError(f"-o {args.output!r}: expected DIR/NAME")
    if args.kind == "recording":
        rec = render_recording(settings_from(args))
    elif args.kind == "take":
        motion, source = load_motion(args.motion, args.root_position)
        bones = [b.strip() for b in args.bones.split(",")] if args.bones else _full_body_bones(motion)
        if not 0 <= args.fraction <= 1:
            raise InputError(f"--fraction {args.fraction}: expected 0..1")
        rec = render_take(motion, bones, speed=args.speed, board_seed=args.board_seed,
                          settings=settings_from(args, 1.0), fraction=args.fraction, unit_m=args.unit_m,
                          facing_deg=args.facing_deg, source=source)
    else:
        if not args.hold > 0.3:
            raise InputError(f"--hold {args.hold}: expected more than 0.3 s")
        rec = render_range(args.board_seed, settings_from(args, 1.0), RangeSchedule(hold_s=args.hold))
    paths = rec.write(directory or ".", name)
    if not args.quiet:
        t = rec.truth
        print(f"mocap simulate {args.kind}: {len(rec.audio) / rec.fs:.2f} s at {rec.fs} Hz {rec.settings.fmt}, "
              f"{len(t)} cycles ({int(t.lost.sum())} lost, {int(t.sync_lost.sum())} without sync, "
              f"{int(t.clipped.sum())} clipped)", file=sys.stderr)
        for p in paths.values():
            print(p)
    return 0


def _full_body_bones(motion) -> list[str]:
    """The BVH bones of the full_body rig's sensors s1..s5, by the skeleton's usual names."""
    from ..bone_names import guess_bone
    from ..rig import load_rig

    sensed = sorted((b for b in load_rig("full_body").bones if b.sensor), key=lambda b: b.sensor)
    specs = [guess_bone(motion, b.name) for b in sensed]
    missing = [b.name for b, spec in zip(sensed, specs) if spec is None]
    if missing:
        raise InputError(f"the motion's joint names do not say which is its {missing[0]}: "
                         "give the five bones with --bones 'Joint->Child,...'")
    return specs
