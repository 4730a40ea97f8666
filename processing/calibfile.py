"""Calibration files (TOML): the board's range calibration and a session's pose calibration.

board.toml (`mocap calibrate-range`)::

    kind = "linein-mocap board"
    version = 1
    method = "ellipsoid"        # or "minmax" (thesis eq. 4), "ellipsoid-cross"
    residual_g = 0.0004         # rms of |f| - 1 g over the still frames fit
    source = "board7_range.wav"
    created_utc = "..."
    [[sensor]]                  # five of them, s1..s5
    offset = [ox, oy, oz]       # decoded value (WAV full scale, minus reference) at 0 g
    gain = [gx, gy, gz]         # decoded units per g
    cross = [[1,0,0],[0,1,0],[0,0,1]]   # f = cross @ ((v - offset) / gain)

session.toml (`mocap orient`): the same `[range]` table (method, residual_g, source,
`[[range.sensor]]`) and a `[pose]` table: method, pose_a_s, pose_b_s, and per sensor
`mounting` (rows of M, which maps limb-frame vectors to sensor-frame ones),
`angle_deg` and `residual_deg`.
"""
from __future__ import annotations

import datetime as _dt
import os
import tomllib

import numpy as np
import tomli_w

from .core.calibration import RangeCalibration
from .core.layout import N_SENSORS
from .errors import InputError

BOARD_KIND, SESSION_KIND, VERSION = "linein-mocap board", "linein-mocap session", 1
RANGE_METHODS = ("ellipsoid", "minmax", "ellipsoid-cross")


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def range_table(cal: RangeCalibration, source: str) -> dict:
    return {
        "method": cal.method, "residual_g": float(cal.residual_g), "source": source,
        "sensor": [{"offset": cal.offset[3 * s:3 * s + 3].tolist(), "gain": cal.gain[3 * s:3 * s + 3].tolist(),
                    "cross": cal.cross[s].tolist()} for s in range(N_SENSORS)],
    }


def write_board(path, cal: RangeCalibration, source: str) -> None:
    doc = {"kind": BOARD_KIND, "version": VERSION, "created_utc": _now(), **range_table(cal, source)}
    with open(path, "wb") as f:
        tomli_w.dump(doc, f)


def write_session(path, cal: RangeCalibration, range_source: str, pose: dict) -> None:
    doc = {"kind": SESSION_KIND, "version": VERSION, "created_utc": _now(),
           "range": range_table(cal, range_source), "pose": pose}
    with open(path, "wb") as f:
        tomli_w.dump(doc, f)


def _load(path) -> dict:
    path = os.fspath(path)
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{path}: not a valid TOML calibration file ({e})") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a TOML calibration file (binary content)") from None


def _vector(path, where, v, n=3) -> np.ndarray:
    try:
        a = np.asarray(v, float)
    except (TypeError, ValueError):
        a = None
    if a is None or a.shape != (n,):
        raise InputError(f"{path}: {where} must be a list of {n} numbers, got {v!r}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{path}: {where} holds a non-finite number")
    return a


def _parse_range(path, t: dict) -> RangeCalibration:
    method = t.get("method")
    if method not in RANGE_METHODS:
        raise InputError(f"{path}: method = {method!r}; expected one of {', '.join(RANGE_METHODS)}")
    sensors = t.get("sensor")
    if not isinstance(sensors, list) or len(sensors) != N_SENSORS:
        got = len(sensors) if isinstance(sensors, list) else "no"
        raise InputError(f"{path}: {got} [[sensor]] tables; this board has {N_SENSORS} sensors")
    off, gain, cross = [], [], []
    for i, s in enumerate(sensors, 1):
        if not isinstance(s, dict) or "offset" not in s or "gain" not in s:
            raise InputError(f"{path}: sensor {i} lacks offset or gain")
        off.append(_vector(path, f"sensor {i} offset", s["offset"]))
        g = _vector(path, f"sensor {i} gain", s["gain"])
        if np.any(g == 0):
            raise InputError(f"{path}: sensor {i} gain has a zero")
        gain.append(g)
        c = np.asarray(s.get("cross", np.eye(3).tolist()), dtype=object)
        try:
            c = np.asarray(c.tolist(), float)
        except (TypeError, ValueError):
            c = None
        if c is None or c.shape != (3, 3) or not np.all(np.isfinite(c)) or abs(np.linalg.det(c)) < 1e-6:
            raise InputError(f"{path}: sensor {i} cross must be an invertible 3x3 matrix")
        cross.append(c)
    res = t.get("residual_g", float("nan"))
    return RangeCalibration(np.concatenate(off), np.concatenate(gain), method,
                            float(res) if isinstance(res, (int, float)) else float("nan"), np.array(cross))


def read_range(path) -> tuple[RangeCalibration, str]:
    """A board file, or a session file's range table -> (calibration, source)."""
    doc = _load(path)
    kind = doc.get("kind")
    if kind == SESSION_KIND:
        doc = doc.get("range", {})
    elif kind != BOARD_KIND:
        raise InputError(f"{os.fspath(path)}: kind = {kind!r}; expected a board calibration "
                         f"from `mocap calibrate-range` ({BOARD_KIND!r})")
    elif doc.get("version") != VERSION:
        raise InputError(f"{os.fspath(path)}: version = {doc.get('version')!r}; expected {VERSION}")
    return _parse_range(os.fspath(path), doc), str(doc.get("source", ""))


def read_session(path) -> tuple[RangeCalibration, np.ndarray, dict]:
    """A session file -> (range calibration, mountings (5, 3, 3), pose table)."""
    path = os.fspath(path)
    doc = _load(path)
    if doc.get("kind") != SESSION_KIND:
        raise InputError(f"{path}: kind = {doc.get('kind')!r}; expected {SESSION_KIND!r}")
    cal = _parse_range(path, doc.get("range", {}))
    pose = doc.get("pose", {})
    sensors = pose.get("sensor", [])
    if len(sensors) != N_SENSORS:
        raise InputError(f"{path}: {len(sensors)} [[pose.sensor]] tables; expected {N_SENSORS}")
    Ms = []
    for i, s in enumerate(sensors, 1):
        try:
            M = np.asarray(s["mounting"], float)
        except (KeyError, TypeError, ValueError):
            M = None
        if M is None or M.shape != (3, 3) or not np.allclose(M @ M.T, np.eye(3), atol=1e-4):
            raise InputError(f"{path}: sensor {i} mounting must be a 3x3 rotation matrix")
        Ms.append(M)
    return cal, np.array(Ms), pose
