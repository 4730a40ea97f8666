"""Calibration files on disk: the format is processing/core/calibfile.py (shared with
the device); this adds the paths, the creation time and the one-line errors."""
from __future__ import annotations

import datetime as _dt
import os

import numpy as np

from .core import calibfile as fmt
from .core.calibfile import (BOARD_KIND, RANGE_METHODS, SESSION_KIND, VERSION, DecodeTable,  # noqa: F401
                             range_table)
from .core.calibration import RangeCalibration
from .errors import InputError


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def _write(path, doc: dict) -> None:
    with open(path, "wb") as f:
        f.write(fmt.dumps(doc))


def write_board(path, cal: RangeCalibration, source: str, decode: DecodeTable | None = None) -> None:
    _write(path, fmt.board_doc(cal, source, _now(), decode))


def write_session(path, cal: RangeCalibration, range_source: str, pose: dict,
                  decode: DecodeTable | None = None, *, keep_same: bool = False) -> None:
    """keep_same: a file already holding this calibration is left as it is, its creation time
    too (a take reusing it fingerprints its content: rewritten, it would decode again)."""
    doc = fmt.session_doc(cal, range_source, pose, _now(), decode)
    if keep_same and os.path.isfile(path):
        try:
            with open(path, "rb") as f:
                raw = f.read()
            old = fmt.loads(os.fspath(path), raw)
        except (OSError, fmt.CalibrationFileError):
            old = None
        if isinstance(old, dict) and fmt.dumps({**doc, "created_utc": old.get("created_utc")}) == raw:
            return
    _write(path, doc)


def _load(path) -> dict:
    path = os.fspath(path)
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except OSError as e:
        raise InputError(f"{path}: cannot open ({e.strerror})") from None
    try:
        return fmt.loads(path, raw)
    except fmt.CalibrationFileError as e:
        raise InputError(str(e)) from None


def _parse(f, *args):
    try:
        return f(*args)
    except fmt.CalibrationFileError as e:
        raise InputError(str(e)) from None


def read_range(path) -> tuple[RangeCalibration, str]:
    """A board file, or a session file's range table -> (calibration, source)."""
    return _parse(fmt.parse_board_or_session_range, os.fspath(path), _load(path))


def read_session(path) -> tuple[RangeCalibration, np.ndarray, dict]:
    """A session file -> (range calibration, mountings (5, 3, 3), pose table)."""
    return _parse(fmt.parse_session, os.fspath(path), _load(path))


def read_decode(path) -> DecodeTable:
    """A board or session file's `[decode]` table (absent: all auto)."""
    return _parse(fmt.decode_of, os.fspath(path), _load(path))
