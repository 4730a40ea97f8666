"""The 44-byte WAV header the segment writer writes and patches, and its inverse.

The daemon writes bytes exactly as ALSA delivered them, so it needs only the
header, not a sample codec; processing/wav.py reads the result (a test checks
it). Kept here, not imported from processing, so recording needs no numpy.
"""
from __future__ import annotations

import struct

from .formats import SampleFormat

HEADER_BYTES = 44


def wav_header(rate: int, channels: int, fmt: SampleFormat, n_frames: int) -> bytes:
    block = channels * fmt.bytes
    data = n_frames * block
    return (b"RIFF" + struct.pack("<I", 36 + data) + b"WAVE"
            + b"fmt " + struct.pack("<IHHIIHH", 16, fmt.wav_tag, channels, rate, rate * block,
                                    block, fmt.bits)
            + b"data" + struct.pack("<I", data))


def parse_header(head: bytes) -> tuple[int, int, int, int, int] | None:
    """(tag, channels, rate, bits, data_bytes) of a header we wrote, or None if it is not one."""
    if len(head) < HEADER_BYTES or head[:4] != b"RIFF" or head[8:16] != b"WAVEfmt " \
            or head[36:40] != b"data":
        return None
    _, tag, channels, rate, _, _, bits = struct.unpack("<IHHIIHH", head[16:36])
    return tag, channels, rate, bits, struct.unpack("<I", head[40:44])[0]
