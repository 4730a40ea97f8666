"""Calibration files (TOML), the format: the board's range calibration and a
session's pose calibration, shared by the desktop and the device. Text in,
text out: reading and writing paths is the caller's (processing/calibfile.py).

board.toml (`mocap calibrate-range`)::

    kind = "linein-mocap board"
    version = 1
    method = "ellipsoid"        # or "minmax" (thesis eq. 4), "ellipsoid-cross"
    residual_g = 0.0004         # rms of |f| - 1 g over the still frames fit
    source = "board7_range.wav"
    created_utc = "..."
    slot_timing = 1.0           # optional: when in its cycle the board samples each input
                                # (1: in its own slot .. 0: all at the cycle's start), measured
    [decode]                    # optional
    inverted = "auto"           # "auto" | "yes" | "no": recordings decoded with this file
    sync_channel = "auto"       # "auto" | "left" | "right"
    recorded_inverted = false   # what this file's own recording showed (written, not set)
    [[sensor]]                  # five of them, s1..s5
    offset = [ox, oy, oz]       # decoded value (WAV full scale, minus reference) at 0 g
    gain = [gx, gy, gz]         # decoded units per g
    cross = [[1,0,0],[0,1,0],[0,0,1]]   # f = cross @ ((v - offset) / gain)

session.toml (`mocap orient`): the same `[range]` table (method, residual_g, source,
`[[range.sensor]]`), the same optional `[decode]` table, and a `[pose]` table: method,
pose_a_s, pose_b_s, and per sensor `mounting` (rows of M, which maps limb-frame vectors
to sensor-frame ones), `angle_deg` and `residual_deg`.
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass

import numpy as np

from .calibration import RangeCalibration
from .layout import N_SENSORS

BOARD_KIND, SESSION_KIND, VERSION = "linein-mocap board", "linein-mocap session", 1
RANGE_METHODS = ("ellipsoid", "minmax", "ellipsoid-cross")
INVERTED_VALUES = {"auto": None, "yes": True, "no": False}
SYNC_VALUES = {"auto": None, "left": 0, "right": 1}
DECODE_KEYS = ("inverted", "sync_channel", "recorded_inverted")


class CalibrationFileError(ValueError):
    """A calibration file or table that does not parse; the message is one line naming the key."""


@dataclass(frozen=True)
class DecodeTable:
    """A `[decode]` table: what the user set, and what the file's own recording showed."""

    inverted: bool | None = None  # None: auto
    sync_channel: int | None = None  # None: auto
    recorded_inverted: bool | None = None  # None: not known

    def to_toml(self) -> dict:
        inv = {v: k for k, v in INVERTED_VALUES.items()}[self.inverted]
        sync = {v: k for k, v in SYNC_VALUES.items()}[self.sync_channel]
        t = {"inverted": inv, "sync_channel": sync}
        if self.recorded_inverted is not None:
            t["recorded_inverted"] = bool(self.recorded_inverted)
        return t


def parse_decode(name: str, t, where: str = "[decode]", keys=DECODE_KEYS) -> DecodeTable:
    """A `[decode]` table (absent: all auto). `keys` are the ones allowed here."""
    if t is None:
        return DecodeTable()
    if not isinstance(t, dict):
        raise CalibrationFileError(f"{name}: {where} must be a table")
    bad = sorted(set(t) - set(keys))
    if bad:
        raise CalibrationFileError(f"{name}: {where}: unknown key {bad[0]!r} (expected {', '.join(keys)})")
    inv, sync = t.get("inverted", "auto"), t.get("sync_channel", "auto")
    if inv not in INVERTED_VALUES:
        raise CalibrationFileError(f'{name}: {where} inverted = {inv!r}; expected "auto", "yes" or "no"')
    if sync not in SYNC_VALUES:
        raise CalibrationFileError(f'{name}: {where} sync_channel = {sync!r}; expected "auto", "left" or "right"')
    rec = t.get("recorded_inverted")
    if rec is not None and not isinstance(rec, bool):
        raise CalibrationFileError(f"{name}: {where} recorded_inverted = {rec!r}; expected true or false")
    return DecodeTable(INVERTED_VALUES[inv], SYNC_VALUES[sync], rec)


def loads(name: str, text) -> dict:
    """TOML text (str or bytes) -> the document."""
    if isinstance(text, bytes):
        try:
            text = text.decode()
        except UnicodeDecodeError:
            raise CalibrationFileError(f"{name}: not a TOML calibration file (binary content)") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise CalibrationFileError(f"{name}: not a valid TOML calibration file ({e})") from None


def dumps(doc: dict) -> bytes:
    import tomli_w  # only to write, which the device does once per pose calibration

    return tomli_w.dumps(doc).encode()


def range_table(cal: RangeCalibration, source: str) -> dict:
    timing = {} if cal.slot_timing is None else {"slot_timing": round(float(cal.slot_timing), 3)}
    return {
        "method": cal.method, "residual_g": float(cal.residual_g), "source": source, **timing,
        "sensor": [{"offset": cal.offset[3 * s:3 * s + 3].tolist(), "gain": cal.gain[3 * s:3 * s + 3].tolist(),
                    "cross": cal.cross[s].tolist()} for s in range(N_SENSORS)],
    }


def board_doc(cal: RangeCalibration, source: str, created_utc: str,
              decode: DecodeTable | None = None) -> dict:
    doc = {"kind": BOARD_KIND, "version": VERSION, "created_utc": created_utc}
    if decode is not None:
        doc["decode"] = decode.to_toml()
    return {**doc, **range_table(cal, source)}


def session_doc(cal: RangeCalibration, range_source: str, pose: dict, created_utc: str,
                decode: DecodeTable | None = None) -> dict:
    doc = {"kind": SESSION_KIND, "version": VERSION, "created_utc": created_utc,
           "range": range_table(cal, range_source), "pose": pose}
    if decode is not None:
        doc["decode"] = decode.to_toml()
    return doc


def _vector(name, where, v, n=3) -> np.ndarray:
    try:
        a = np.asarray(v, float)
    except (TypeError, ValueError):
        a = None
    if a is None or a.shape != (n,):
        raise CalibrationFileError(f"{name}: {where} must be a list of {n} numbers, got {v!r}")
    if not np.all(np.isfinite(a)):
        raise CalibrationFileError(f"{name}: {where} holds a non-finite number")
    return a


def parse_range(name: str, t: dict) -> RangeCalibration:
    method = t.get("method")
    if method not in RANGE_METHODS:
        raise CalibrationFileError(f"{name}: method = {method!r}; expected one of {', '.join(RANGE_METHODS)}")
    sensors = t.get("sensor")
    if not isinstance(sensors, list) or len(sensors) != N_SENSORS:
        got = len(sensors) if isinstance(sensors, list) else "no"
        raise CalibrationFileError(f"{name}: {got} [[sensor]] tables; this board has {N_SENSORS} sensors")
    off, gain, cross = [], [], []
    for i, s in enumerate(sensors, 1):
        if not isinstance(s, dict) or "offset" not in s or "gain" not in s:
            raise CalibrationFileError(f"{name}: sensor {i} lacks offset or gain")
        off.append(_vector(name, f"sensor {i} offset", s["offset"]))
        g = _vector(name, f"sensor {i} gain", s["gain"])
        if np.any(g == 0):
            raise CalibrationFileError(f"{name}: sensor {i} gain has a zero")
        gain.append(g)
        c = np.asarray(s.get("cross", np.eye(3).tolist()), dtype=object)
        try:
            c = np.asarray(c.tolist(), float)
        except (TypeError, ValueError):
            c = None
        if c is None or c.shape != (3, 3) or not np.all(np.isfinite(c)) or abs(np.linalg.det(c)) < 1e-6:
            raise CalibrationFileError(f"{name}: sensor {i} cross must be an invertible 3x3 matrix")
        cross.append(c)
    res = t.get("residual_g", float("nan"))
    timing = t.get("slot_timing")
    if timing is not None and (isinstance(timing, bool) or not isinstance(timing, (int, float))
                               or not 0.0 <= timing <= 1.0):
        raise CalibrationFileError(f"{name}: slot_timing = {timing!r}; expected a number from 0 "
                                   "(every input at the cycle's start) to 1 (each in its own slot)")
    return RangeCalibration(np.concatenate(off), np.concatenate(gain), method,
                            float(res) if isinstance(res, (int, float)) else float("nan"), np.array(cross),
                            None if timing is None else float(timing))


def parse_board_or_session_range(name: str, doc: dict) -> tuple[RangeCalibration, str]:
    """A board document, or a session document's range table -> (calibration, source)."""
    kind = doc.get("kind")
    if kind == SESSION_KIND:
        doc = doc.get("range", {})
    elif kind != BOARD_KIND:
        raise CalibrationFileError(f"{name}: kind = {kind!r}; expected a board calibration "
                                   f"from `mocap calibrate-range` ({BOARD_KIND!r})")
    elif doc.get("version") != VERSION:
        raise CalibrationFileError(f"{name}: version = {doc.get('version')!r}; expected {VERSION}")
    return parse_range(name, doc), str(doc.get("source", ""))


def parse_session(name: str, doc: dict) -> tuple[RangeCalibration, np.ndarray, dict]:
    """A session document -> (range calibration, mountings (5, 3, 3), pose table)."""
    if doc.get("kind") != SESSION_KIND:
        raise CalibrationFileError(f"{name}: kind = {doc.get('kind')!r}; expected {SESSION_KIND!r}")
    cal = parse_range(name, doc.get("range", {}))
    pose = doc.get("pose", {})
    sensors = pose.get("sensor", [])
    if len(sensors) != N_SENSORS:
        raise CalibrationFileError(f"{name}: {len(sensors)} [[pose.sensor]] tables; expected {N_SENSORS}")
    Ms = []
    for i, s in enumerate(sensors, 1):
        try:
            M = np.asarray(s["mounting"], float)
        except (KeyError, TypeError, ValueError):
            M = None
        if M is None or M.shape != (3, 3) or not np.allclose(M @ M.T, np.eye(3), atol=1e-4):
            raise CalibrationFileError(f"{name}: sensor {i} mounting must be a 3x3 rotation matrix")
        Ms.append(M)
    return cal, np.array(Ms), pose


def decode_of(name: str, doc: dict) -> DecodeTable:
    """The document's `[decode]` table (absent: all auto)."""
    return parse_decode(name, doc.get("decode"))
