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
