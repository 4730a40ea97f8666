"""`mocap take-init TAKE --range board.toml [--rig RIG] REC.wav [REC2.wav ...]`: make a take folder.

Copies (or with --link, symlinks) the recording's WAV segments and their recorderd sidecars into
TAKE/ and writes TAKE/take.toml (docs/TAKE.md) naming the board's range calibration, the rig,
and optionally a session calibration to reuse and the export rate. Then: `mocap process TAKE/`.
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path


def add_parser(sub):
    p = sub.add_parser("take-init", help="make a take folder from a recording's WAVs", description=__doc__)
    p.add_argument("take", metavar="TAKE", help="the take folder to create")
    p.add_argument("wavs", nargs="+", metavar="WAV", help="the recording's segments, in order")
    p.add_argument("--range", required=True, help="board calibration from `mocap calibrate-range`")
    p.add_argument("--rig", default="full_body", help="rig file or preset (default full_body)")
    p.add_argument("--session", help="a session calibration to reuse instead of this take's poses")
    p.add_argument("--fps", type=int, default=30, help="export frame rate: 24, 25, 30 or 60")
    p.add_argument("--link", action="store_true", help="symlink the WAVs instead of copying them")
    p.set_defaults(func=run)


def run(args) -> int:
    import tomli_w

    from ..errors import InputError
    from ..export import EXPORT_FPS
    from ..rig import load_rig
    from ..take import TAKE_FILE, load_take

    root = Path(args.take)
    if (root / TAKE_FILE).exists():
        raise InputError(f"{root / TAKE_FILE}: already exists; edit it instead")
    if args.fps not in EXPORT_FPS:
        raise InputError(f"--fps must be one of {', '.join(map(str, EXPORT_FPS))}, got {args.fps}")
    for w in args.wavs:
        if not Path(w).is_file():
            raise InputError(f"{w}: no such WAV file")
    for name, path in (("range", args.range), ("session", args.session)):
        if path and not Path(path).is_file():
            raise InputError(f"{path}: no such {name} calibration file")
    rig = args.rig
    if Path(rig).is_file():
        rig_name = Path(rig).name
    else:
        load_rig(rig)  # a preset name: fails with the list of presets if unknown
        rig_name = None
    root.mkdir(parents=True, exist_ok=True)
    names = []
    for w in map(Path, args.wavs):
        for src in (w, w.with_suffix(".json")):
            if src.exists():
                dst = root / src.name
                if args.link:
                    dst.symlink_to(src.resolve())
                else:
                    shutil.copy2(src, dst)
        names.append(w.name)
    if rig_name:
        shutil.copy2(rig, root / rig_name)
    spec = {"segments": names, "range": os.path.relpath(Path(args.range).resolve(), root.resolve()),
            "rig": rig_name or rig, "export": {"fps": args.fps}}
    if args.session:
        spec["session"] = os.path.relpath(Path(args.session).resolve(), root.resolve())
    with open(root / TAKE_FILE, "wb") as f:
        tomli_w.dump(spec, f)
    try:
        load_take(root)  # check what we made: sidecars against WAVs, files present
    except InputError:
        (root / TAKE_FILE).unlink()  # so that a corrected re-run is not refused
        raise
    print(f"{root}: take folder with {len(names)} segment(s); next: mocap process {root}")
    return 0
