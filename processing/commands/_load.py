"""Shared by the calibration commands: a recording (WAV, decoded here) or a capture file."""
from __future__ import annotations

from ..core.frames import Frames
from ..errors import open_input


def load_frames(path) -> tuple[Frames, str]:
    """(frames, what it was) from a WAV recording or a `mocap decode` capture."""
    from ..capture import read_capture

    with open_input(path, "a WAV recording or a capture") as f:
        magic = f.read(4)
    if magic in (b"RIFF", b"RF64"):
        from ..decode import decode_files

        frames, _, _ = decode_files([path])
        return frames, "recording"
    return read_capture(path)[0], "capture"
