"""Sample formats the daemon records, by their ALSA names, and how each is stored in a WAV.

Kept free of `alsaaudio` so that the config and the segment writer can use it
on a machine without ALSA (capture.py maps the names to ALSA constants).
"""
from __future__ import annotations

from dataclasses import dataclass

WAVE_PCM, WAVE_FLOAT = 0x0001, 0x0003


@dataclass(frozen=True)
class SampleFormat:
    name: str  # ALSA name, as in the config
    bytes: int  # per sample (one channel)
    wav_tag: int
    bits: int
    numpy: str  # dtype for on-device decoding ("i3" = packed 24-bit, converted by hand)
    full_scale: float  # the integer that is 1.0 (1.0 for float)


FORMATS = {f.name: f for f in (
    SampleFormat("S16_LE", 2, WAVE_PCM, 16, "<i2", 32768.0),
    SampleFormat("S24_3LE", 3, WAVE_PCM, 24, "i3", 8388608.0),
    SampleFormat("S32_LE", 4, WAVE_PCM, 32, "<i4", 2147483648.0),
    SampleFormat("FLOAT_LE", 4, WAVE_FLOAT, 32, "<f4", 1.0),
)}
