"""The canonical 44-byte WAV header: written by the device's segment writer and by
`processing.wav.write_wav`, parsed back by the start-up repair. Pure `struct`, no numpy, so
that recording alone stays light."""
from __future__ import annotations

import struct

HEADER_BYTES = 44
PCM, IEEE_FLOAT, EXTENSIBLE = 0x0001, 0x0003, 0xFFFE  # WAVE format tags


def wav_header(rate: int, channels: int, bits: int, tag: int, n_frames: int) -> bytes:
    """RIFF/WAVE, one 'fmt ' chunk (16 bytes), then the 'data' chunk of n_frames frames."""
    block = channels * bits // 8
    data = n_frames * block
    return (b"RIFF" + struct.pack("<I", 36 + data) + b"WAVE"
            + b"fmt " + struct.pack("<IHHIIHH", 16, tag, channels, rate, rate * block, block, bits)
            + b"data" + struct.pack("<I", data))


def parse_header(head: bytes) -> tuple[int, int, int, int, int] | None:
    """(tag, channels, rate, bits, data_bytes) of a canonical header, or None if it is not one."""
    if len(head) < HEADER_BYTES or head[:4] != b"RIFF" or head[8:16] != b"WAVEfmt " \
            or head[36:40] != b"data":
        return None
    _, tag, channels, rate, _, _, bits = struct.unpack("<IHHIIHH", head[16:36])
    return tag, channels, rate, bits, struct.unpack("<I", head[40:44])[0]
