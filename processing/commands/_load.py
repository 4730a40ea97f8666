"""Shared by the calibration commands: a recording (WAV, decoded here) or a capture file."""
from __future__ import annotations

from ..core.frames import Frames
from ..errors import InputError


def load_frames(path) -> tuple[Frames, str]:
    """(frames, what it was) from a WAV recording or a `mocap decode` capture."""
    from ..capture import read_capture

    try:
        with open(path, "rb") as f:
            magic = f.read(4)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder, expected a WAV recording or a capture") from None
    if magic in (b"RIFF", b"RF64"):
        from ..decode import decode_files

        frames, _, _ = decode_files([path])
        return frames, "recording"
    return read_capture(path)[0], "capture"
