"""Shared by the calibration commands: a recording (WAV, decoded here) or a capture file."""
from __future__ import annotations

from ..core.calibfile import DecodeTable
from ..core.frames import Frames
from ..errors import open_input


def load_capture(path, settings: dict | None = None) -> tuple[Frames, dict]:
    """(frames, metadata) from a WAV recording (decoded with `settings`) or a
    `mocap decode` capture."""
    from ..capture import read_capture

    with open_input(path, "a WAV recording or a capture") as f:
        magic = f.read(4)
    if magic in (b"RIFF", b"RF64"):
        from ..decode import decode_files

        frames, _, meta = decode_files([path], settings)
        return frames, {**meta, "loaded_from": "recording"}
    frames, meta = read_capture(path)
    return frames, {**meta, "loaded_from": "capture"}


def load_frames(path, settings: dict | None = None) -> tuple[Frames, str]:
    """(frames, what it was) from a WAV recording or a `mocap decode` capture."""
    frames, meta = load_capture(path, settings)
    return frames, meta["loaded_from"]


def recorded_polarity(frames: Frames, meta: dict) -> DecodeTable:
    """The `[decode]` table a calibration file made from this recording keeps: what
    it showed, when the decoder was sure (all else auto)."""
    dec = meta.get("decoder", {}) if isinstance(meta, dict) else {}
    if not len(frames) or frames.polarity_uncertain.any() or not dec.get("polarity_certain"):
        return DecodeTable()
    return DecodeTable(recorded_inverted=bool(dec.get("inverted")))
