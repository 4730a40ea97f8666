"""PCM sample bytes -> float32 full scale +-1: the decoder's input on the desktop (WAV files)
and on the device (captured periods), so one conversion serves both."""
from __future__ import annotations

import numpy as np


def int24_to_int32(raw: bytes) -> np.ndarray:
    """Packed little-endian 24-bit samples -> int32, sign-extended."""
    b = np.frombuffer(raw, np.uint8).reshape(-1, 3).astype(np.int32)
    return (b[:, 0] | (b[:, 1] << 8) | (b[:, 2] << 16)) << 8 >> 8


def to_float32(raw: bytes, bits: int, is_float: bool, channels: int) -> np.ndarray:
    """Little-endian PCM (16/24/32-bit integer, 32/64-bit float) -> (n, channels) float32."""
    if is_float:
        a = np.frombuffer(raw, "<f4" if bits == 32 else "<f8").astype(np.float32, copy=False)
    elif bits == 24:
        a = int24_to_int32(raw).astype(np.float32)
        a *= np.float32(1 / 8388608)
    elif bits in (16, 32):
        a = np.frombuffer(raw, f"<i{bits // 8}").astype(np.float32)
        a *= np.float32(1 / 2 ** (bits - 1))
    else:
        raise ValueError(f"{bits}-bit integer samples; expected 16, 24 or 32")
    return a.reshape(-1, channels)


def split_channels(block: np.ndarray, out: np.ndarray) -> None:
    """Stereo samples (n, 2) -> out (2, n) float32 full scale ±1, channel by
    channel: integer PCM scaled by 2^-(bits - 1), floats as they are.

    Contiguous int16 frames are split as one int32 per frame by shifts, a few
    contiguous passes; a strided column copy or cast costs about twice that."""
    if block.dtype.kind != "i":
        out[0], out[1] = block[:, 0], block[:, 1]
        return
    scale = np.float32(1.0 / (1 << (8 * block.dtype.itemsize - 1)))
    if block.dtype == np.int16 and block.flags.c_contiguous:
        frame = block.view(np.int32).reshape(-1)
        first, second = np.left_shift(frame, 16), frame >> 16  # little-endian: channel 0 in the low half
        np.right_shift(first, 16, out=first)
        out[0], out[1] = (first, second) if np.little_endian else (second, first)
        np.multiply(out, scale, out=out)
    else:
        np.multiply(block.T, scale, out=out, casting="unsafe")
