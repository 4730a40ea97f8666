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
    if magic == b"RIFF" or magic == b"RF64":
        from ..core.decoder import DecoderSettings, decode
        from ..wav import read_wav

        rate, x = read_wav(path)
        if x.shape[1] != 2:
            raise InputError(f"{path}: {x.shape[1]} channels; expected a stereo line-in recording")
        return decode(x, DecoderSettings(sample_rate_hz=rate)), "recording"
    return read_capture(path)[0], "capture"
