"""A take folder on disk: `take.toml`, the recording's segments and their sidecars
(docs/TAKE.md). `load_take` validates all of it before anything is decoded."""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from .core.calibfile import CalibrationFileError, DecodeTable, parse_decode
from .errors import InputError, read_toml

TAKE_FILE = "take.toml"
EDITS_FILE = "edits.toml"
_TAKE_KEYS = {"segments", "range", "session", "pose_a", "pose_b", "pose_method", "rig", "orient", "export",
              "decode", "retime"}
_DECODE_KEYS = ("inverted", "sync_channel")
_ORIENT_KEYS = {"method", "dynamic", "smooth"}
_EXPORT_KEYS = {"fps"}
_RETIME_KEYS = {"slow"}
# Values a key may take, checked when the take is loaded (a typo would otherwise surface after
# decoding, or as a traceback, without naming the file).
_CHOICES = {"pose_method": ("wahba", "two"), "method": ("pitch-roll", "paper"),
            "dynamic": ("joint", "compensate", "none")}


@dataclass(frozen=True)
class TakeConfig:
    root: Path
    segments: tuple[Path, ...]
    range: Path
    session: Path | None  # a session pose calibration to reuse; None: from this take's poses
    pose_a: tuple[float, float] | None
    pose_b: tuple[float, float] | None
    pose_method: str
    rig: str  # a rig file (relative to the take) or a preset name
    method: str
    dynamic: str
    smooth: tuple[int, int] | None
    fps: int
    decode: DecodeTable = DecodeTable()  # [decode]: inverted, sync_channel ("auto" unless set)
    retime_slow: Path | None = None  # [retime] slow: this take's slow pass, retimed onto it

    @property
    def edits_path(self) -> Path:
        return self.root / EDITS_FILE



def read_take_spec(root: Path) -> dict:
    """take.toml's tables, every key and value checked (one line naming the file); {} without
    the file. Needs no recording (`mocap warp` edits a take folder holding only take.toml)."""
    spec: dict = {}
    if (root / TAKE_FILE).exists():
        spec = read_toml(root / TAKE_FILE, "a take file (TOML)")
    where = root / TAKE_FILE
    extra = sorted(set(spec) - _TAKE_KEYS)
    if extra:
        raise InputError(f"{where}: unknown key {extra[0]!r} (expected {', '.join(sorted(_TAKE_KEYS))})")
    for name in ("orient", "export", "retime", "decode"):
        if not isinstance(spec.get(name, {}), dict):
            raise InputError(f"{where}: {name} must be a table [{name}], got {spec[name]!r}")
    for name in ("range", "session", "rig", "pose_method"):
        if name in spec and not isinstance(spec[name], str):
            raise InputError(f"{where}: {name} must be a string, got {spec[name]!r}")
    if "segments" in spec and not (isinstance(spec["segments"], list)
                                   and all(isinstance(s, str) for s in spec["segments"])):
        raise InputError(f"{where}: segments must be a list of WAV names, e.g. [\"rec-0001.wav\"], "
                         f"got {spec['segments']!r}")
    orient, export, retime = spec.get("orient", {}), spec.get("export", {}), spec.get("retime", {})
    for name, table in (("pose_method", spec), ("method", orient), ("dynamic", orient)):
        if name in table and table[name] not in _CHOICES[name]:
            where_key = name if table is spec else f"[orient] {name}"
            raise InputError(f"{where}: {where_key} = {table[name]!r}; expected "
                             + " or ".join(f'"{c}"' for c in _CHOICES[name]))
    for table, keys, name in ((orient, _ORIENT_KEYS, "[orient]"), (export, _EXPORT_KEYS, "[export]"),
                              (retime, _RETIME_KEYS, "[retime]")):
        bad = sorted(set(table) - keys)
        if bad:
            raise InputError(f"{where}: {name}: unknown key {bad[0]!r} (expected {', '.join(sorted(keys))})")
    from .export import EXPORT_FPS
    if export.get("fps", 30) not in EXPORT_FPS:
        raise InputError(f"{where}: [export] fps must be one of {', '.join(map(str, EXPORT_FPS))}, "
                         f"got {export['fps']!r}")
    return spec


def load_take(path: str | os.PathLike) -> TakeConfig:
    root = Path(path)
    if not root.is_dir():
        raise InputError(f"{root}: not a take folder (expected a directory with the recording's WAVs)")
    spec = read_take_spec(root)
    where = root / TAKE_FILE
    orient, export, retime = spec.get("orient", {}), spec.get("export", {}), spec.get("retime", {})
    if "segments" in spec:
        segments = tuple(root / s for s in spec["segments"])
        for s in segments:
            if s.is_symlink() and not s.exists():  # take-init --link, and the recording moved since
                raise InputError(f"{s}: a link to {os.readlink(s)}, which is not there any more (the "
                                 f"recording moved or was deleted?); link it again or copy it in")
            if not s.exists():
                raise InputError(f"{s}: segment listed in {TAKE_FILE} is missing")
    else:
        segments = tuple(sorted(root.glob("*.wav")))
    if not segments:
        raise InputError(f"{root}: no WAV segments in the take folder")
    check_segments(segments, root)

    if "range" not in spec:
        raise InputError(f"{where}: needs range = \"...\", the board's range calibration "
                         "(from `mocap calibrate-range`)")
    rng = root / spec["range"]
    if not rng.exists():
        raise InputError(f"{rng}: the board's range calibration named in {TAKE_FILE} does not exist")
    session = root / spec["session"] if "session" in spec else None
    if session is not None and not session.exists():
        raise InputError(f"{session}: the session calibration named in {TAKE_FILE} does not exist "
                         "(remove `session` to calibrate from this take's poses)")

    def interval(name):
        v = spec.get(name)
        if v is None:
            return None
        if not (isinstance(v, list) and len(v) == 2 and all(isinstance(x, (int, float)) for x in v)
                and 0 <= v[0] < v[1]):
            raise InputError(f"{where}: {name} must be [t0, t1] in seconds with 0 <= t0 < t1, got {v!r}")
        return float(v[0]), float(v[1])

    pose_a, pose_b = interval("pose_a"), interval("pose_b")
    if (pose_a is None) != (pose_b is None):
        raise InputError(f"{where}: give both pose_a and pose_b, or neither (then they are found)")
    smooth = orient.get("smooth")
    if smooth is not None:
        if not (isinstance(smooth, list) and len(smooth) == 2 and all(isinstance(x, int) for x in smooth)):
            raise InputError(f"{where}: [orient] smooth must be [width, order], got {smooth!r}")
        from .smoothing import Smoothing
        try:
            Smoothing(*smooth)
        except ValueError as e:
            raise InputError(f"{where}: [orient] smooth: {e}") from None
        smooth = tuple(smooth)
    fps = export.get("fps", 30)
    try:
        decode = parse_decode(str(where), spec.get("decode"), keys=_DECODE_KEYS)
    except CalibrationFileError as e:
        raise InputError(str(e)) from None
    slow = retime.get("slow")
    if slow is not None:
        if not isinstance(slow, str) or not (root / slow).is_dir():
            raise InputError(f"{where}: [retime] slow must name the slow take's folder, got {slow!r}"
                             f"{' (no such folder)' if isinstance(slow, str) else ''}")
        slow = (root / slow)
        if slow.resolve() == root.resolve():
            raise InputError(f"{where}: [retime] slow names this take itself")
    rig = spec.get("rig", "full_body")
    rig_path = root / rig
    return TakeConfig(root=root, segments=segments, range=rng, session=session, pose_a=pose_a, pose_b=pose_b,
                      pose_method=spec.get("pose_method", "wahba"),
                      rig=str(rig_path) if rig_path.is_file() else rig,
                      method=orient.get("method", "pitch-roll"), dynamic=orient.get("dynamic", "joint"),
                      smooth=smooth, fps=fps, decode=decode, retime_slow=slow)


def check_segments(segments, root: Path) -> None:
    """Each WAV against its sidecar (recorderd's NAME.json), and the sidecars' continuity."""
    from .wav import read_info

    docs = []
    for wav in segments:
        info = read_info(wav, allow_truncated=True)  # decoded as far as it goes (the take says so)
        side = Path(wav).with_suffix(".json")
        if not side.exists():
            continue
        try:
            doc = json.loads(side.read_text())
        except (OSError, ValueError) as e:
            raise InputError(f"{side}: unreadable sidecar ({e})") from None
        for key, have, unit in (("rate_hz", info.rate, "Hz"), ("channels", info.channels, "channels"),
                                ("frames", info.claimed_frames or info.n_frames, "frames")):
            said = doc.get(key)
            if said is not None and said != have:
                raise InputError(f"{side}: sidecar says {key} = {said} but {Path(wav).name} has {have} {unit}")
        if doc.get("segment") not in (None, Path(wav).name):
            raise InputError(f"{side}: sidecar is for segment {doc['segment']!r}, not {Path(wav).name}")
        docs.append((wav, doc))
    # Sidecars in the folder whose WAV is absent: a missing segment.
    for side in sorted(root.glob("*.json")):
        try:
            doc = json.loads(side.read_text())
        except (OSError, ValueError):
            continue
        seg = doc.get("segment") if isinstance(doc, dict) else None
        if isinstance(seg, str) and seg.endswith(".wav") and not (root / seg).exists():
            raise InputError(f"{root / seg}: segment missing (its sidecar {side.name} is in the take)")
    # Consecutive segments of one stream: indices and first frames must join up.
    docs = [(w, d) for w, d in docs if isinstance(d.get("index"), int)]
    for (w0, d0), (w1, d1) in zip(docs, docs[1:]):  # as listed: decoded in that order
        if d0.get("stream") == d1.get("stream") and d1["index"] < d0["index"]:
            raise InputError(f"{Path(w1).name} (segment {d1['index']}) is listed after {Path(w0).name} "
                             f"(segment {d0['index']}): give the segments in recording order")
    docs.sort(key=lambda wd: (str(wd[1].get("stream")), wd[1]["index"]))
    for (w0, d0), (w1, d1) in zip(docs, docs[1:]):
        if d0.get("stream") != d1.get("stream"):
            continue
        if d1["index"] != d0["index"] + 1:
            raise InputError(f"{Path(w1).name}: segment index {d1['index']} follows {d0['index']} "
                             f"({Path(w0).name}): a segment in between is missing")
        f0, n0, f1 = d0.get("first_frame"), d0.get("frames"), d1.get("first_frame")
        # A later start is a pause (recorderd stops writing on a full disk; the decoder places
        # the gap); an earlier one contradicts the previous segment.
        if None not in (f0, n0, f1) and f1 < f0 + n0:
            raise InputError(f"{Path(w1).name}: starts at stream frame {f1}, inside {Path(w0).name} "
                             f"(frames {f0}..{f0 + n0 - 1}): the sidecars contradict each other")
