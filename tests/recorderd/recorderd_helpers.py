"""Helpers for the daemon's tests (imported by name: this directory is on sys.path)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / "shared" / "data"


def ramp(n_frames: int, start: int = 0) -> bytes:
    """Stereo S16_LE where frame i holds (i mod 2^16, i div 2^16): no two frames alike."""
    i = np.arange(start, start + n_frames, dtype=np.int64)
    return np.column_stack([i & 0xFFFF, (i >> 16) & 0xFFFF]).astype("<u2").tobytes()


def frame_index(raw: bytes) -> np.ndarray:
    a = np.frombuffer(raw, "<u2").reshape(-1, 2).astype(np.int64)
    return a[:, 0] | (a[:, 1] << 16)


def segments(d) -> list[Path]:
    return sorted(Path(d).glob("*.wav"))


def joined(d) -> bytes:
    """All complete segments' data, in order (checked readable by processing.wav)."""
    from processing.wav import read_info
    out = []
    for p in segments(d):
        info = read_info(p)
        with open(p, "rb") as f:
            f.seek(info.data_offset)
            out.append(f.read(info.n_frames * info.frame_bytes))
    return b"".join(out)


def sidecars(d) -> list[dict]:
    return [json.loads(p.with_suffix(".json").read_text()) for p in segments(d)]


