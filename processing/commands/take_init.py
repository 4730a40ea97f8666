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


def _place(src: Path, root: Path, link: bool, made: list[tuple[Path, Path]]) -> None:
    """Copy (or symlink) a file into the take folder; the same file already there stays."""
    from ..errors import InputError

    dst = root / src.name
    if dst.exists() and dst.samefile(src):
        return  # the recording (or rig) is in the take folder already
    if dst.exists() or dst.is_symlink():
        raise InputError(f"{dst}: another file of that name is in the take folder already; "
                         f"remove it or choose another take folder")
    made.append((dst, src))
    if link:
        dst.symlink_to(src.resolve())
    else:
        shutil.copy2(src, dst)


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
    # before anything is copied: a WAV that is not one (its ".json" would be taken for a sidecar),
    # or a calibration that does not read (the range recording given for its board file)
    from ..calibfile import read_range, read_session
    from ..errors import warn
    from ..wav import read_salvaged
    for w in args.wavs:  # one cut short is taken (decoded as far as it goes), said once here
        read_salvaged(w, warn)
    read_range(args.range)
    if args.session:
        read_session(args.session)
    rig = args.rig
    if Path(rig).is_file():
        rig_name = Path(rig).name
    else:
        load_rig(rig)  # a preset name: fails with the list of presets if unknown
        rig_name = None
    new_root = not root.exists()
    root.mkdir(parents=True, exist_ok=True)
    made: list[tuple[Path, Path]] = []  # (in the take, from): taken away again if the take does not check out
    try:
        for w in map(Path, args.wavs):
            for src in (w, w.with_suffix(".json")):
                if src.exists():
                    _place(src, root, args.link, made)
        names = [Path(w).name for w in args.wavs]
        if rig_name:
            _place(Path(rig), root, False, made)
        spec = {"segments": names, "range": os.path.relpath(Path(args.range).resolve(), root.resolve()),
                "rig": rig_name or rig, "export": {"fps": args.fps}}
        if args.session:
            spec["session"] = os.path.relpath(Path(args.session).resolve(), root.resolve())
        made.append((root / TAKE_FILE, None))
        with open(root / TAKE_FILE, "wb") as f:
            tomli_w.dump(spec, f)
        load_take(root)  # check what we made: sidecars against WAVs, files present
    except BaseException as e:
        # so that a corrected re-run starts from where the user was, not from a half-made take
        for dst, _ in reversed(made):
            dst.unlink(missing_ok=True)
        if new_root and not any(root.iterdir()):
            root.rmdir()
        if isinstance(e, InputError):  # name the user's files, not the copies just taken away
            msg = str(e)
            for dst, src in made:
                msg = msg.replace(str(dst), str(src)) if src is not None else msg
            raise InputError(msg) from None
        raise
    print(f"{root}: take folder with {len(names)} segment(s); next: mocap process {root}")
    return 0
