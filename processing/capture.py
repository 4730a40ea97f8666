"""Decoded captures on disk: the CSV of `mocap decode` and a compact binary form.

CSV: `seq,time_s,s1_x..s5_z,locked,clipped,suspect,polarity_uncertain`, then `#` lines with the
metadata as `# key: value` (csvmeta.py), then the rows. Binary (`.npz`, see docs/CAPTURE_FORMAT.md): the same
columns as typed arrays plus a JSON metadata string; about 8x smaller and
100x faster to load than the CSV.
"""
from __future__ import annotations

import io
import json
import os
import zipfile

import numpy as np

from .core.frames import Frames
from .csvformat import fixed_field, int_field, table_text
from .csvmeta import head_lines, split_meta_csv
from .core.layout import N_VALUES, VALUE_COLUMNS
from .errors import InputError, open_input

FLAGS = ("locked", "clipped", "suspect", "polarity_uncertain")
HEADER = ("seq", "time_s", *VALUE_COLUMNS, *FLAGS)
BINARY_VERSION = 1
CSV_CHUNK = 1 << 15  # rows formatted at once (about 8 MB of text)


def write_csv(path, frames: Frames, meta: dict | None = None) -> None:
    with open(path, "wb") as f:
        f.write(head_lines(HEADER, meta).encode())
        for i in range(0, len(frames), CSV_CHUNK):  # bounded memory: the text of a chunk at a time
            f.write(_csv_rows(frames[i:i + CSV_CHUNK]))


def _csv_rows(frames: Frames) -> bytes:
    """Every row in one vectorised step (csvformat.py): seq, time to 0.1 us,
    values to 1e-7 of full scale (the hiss is 1e-4), flags 0/1."""
    if not np.all(np.isfinite(frames.values)) or not np.all(np.isfinite(frames.time_s)):
        rows = np.column_stack([frames.seq, frames.time_s, frames.values,
                                *(getattr(frames, k) for k in FLAGS)])
        buf = io.StringIO()
        np.savetxt(buf, rows, fmt=["%d", "%.7f"] + ["%.7g"] * N_VALUES + ["%d"] * len(FLAGS), delimiter=",")
        return buf.getvalue().encode()
    fields = [int_field(frames.seq), fixed_field(frames.time_s, 7),
              *(fixed_field(v, 7) for v in frames.values.T),
              *(int_field(getattr(frames, k)) for k in FLAGS)]
    return table_text(fields)


def write_binary(path, frames: Frames, meta: dict | None = None) -> None:
    with open(path, "wb") as f:
        np.savez_compressed(
            f, version=np.int64(BINARY_VERSION), seq=frames.seq, time_s=frames.time_s,
            values=frames.values.astype(np.float32), locked=frames.locked,
            clipped=frames.clipped, suspect=frames.suspect, polarity_uncertain=frames.polarity_uncertain,
            meta=np.array(json.dumps(meta or {})))


def write_capture(path, frames: Frames, meta: dict | None = None) -> None:
    """By extension: `.npz` binary, anything else CSV."""
    (write_binary if os.fspath(path).endswith(".npz") else write_csv)(path, frames, meta)


def read_capture(path) -> tuple[Frames, dict]:
    """Either format, by content; returns the frames and the metadata."""
    path = os.fspath(path)
    with open_input(path, "a capture (CSV or .npz)") as f:
        magic = f.read(4)
    if magic == b"PK\x03\x04":
        return _read_binary(path)
    if magic[:4] == b"RIFF":
        raise InputError(f"{path}: is a WAV recording; decode it first with `mocap decode`")
    return _read_csv(path)


def _read_binary(path):
    try:
        z = np.load(path, allow_pickle=False)
        if int(z["version"]) != BINARY_VERSION:
            raise InputError(f"{path}: capture format version {int(z['version'])}, "
                             f"expected {BINARY_VERSION}")
        frames = Frames(seq=z["seq"].astype(np.int64), time_s=z["time_s"].astype(np.float64),
                        values=z["values"].astype(np.float64), locked=z["locked"].astype(bool),
                        clipped=z["clipped"].astype(bool), suspect=z["suspect"].astype(bool),
                        # older captures have no polarity flags: settled then, as far as they knew
                        polarity_uncertain=(z["polarity_uncertain"].astype(bool)
                                            if "polarity_uncertain" in z.files else None))
        meta = json.loads(str(z["meta"]))
    except (KeyError, ValueError, OSError, EOFError, zipfile.BadZipFile) as e:
        raise InputError(f"{path}: not a linein-mocap binary capture, or truncated ({e})") from None
    _check_shape(path, frames)
    return frames, meta


def _read_csv(path):
    with open_input(path, "a capture (CSV or .npz)", "r") as f:
        meta, header, rows = split_meta_csv(f)
    if header is None:
        raise InputError(f"{path}: empty capture, expected a CSV header {','.join(HEADER[:3])},...")
    missing = [c for c in ("seq", "time_s", *VALUE_COLUMNS) if c not in header]
    if missing:
        extra = [c for c in header if c.startswith("s") and c[1:2].isdigit() and c not in VALUE_COLUMNS]
        what = (f"{len([c for c in header if c in VALUE_COLUMNS or c in extra])} value columns"
                if extra else f"columns {missing[:4]} missing")
        raise InputError(f"{path}: not a 5-sensor capture ({what}); expected columns "
                         f"seq,time_s,{VALUE_COLUMNS[0]}..{VALUE_COLUMNS[-1]}")
    try:
        a = np.loadtxt(rows, delimiter=",", ndmin=2) if rows else np.zeros((0, len(header)))
    except ValueError as e:
        raise InputError(f"{path}: malformed capture row ({e})") from None
    col = {c: i for i, c in enumerate(header)}

    def flag(name, default):
        return a[:, col[name]] != 0 if name in col else np.full(len(a), default)

    frames = Frames(seq=a[:, col["seq"]].astype(np.int64), time_s=a[:, col["time_s"]],
                    values=a[:, [col[c] for c in VALUE_COLUMNS]],
                    locked=flag("locked", True), clipped=flag("clipped", False),
                    suspect=flag("suspect", False), polarity_uncertain=flag("polarity_uncertain", False))
    return frames, meta


def _check_shape(path, frames):
    if frames.values.ndim != 2 or frames.values.shape[1] != N_VALUES:
        raise InputError(f"{path}: capture has {frames.values.shape[-1]} values per frame, "
                         f"expected {N_VALUES} (5 sensors x 3 axes)")
