"""Sample formats the daemon records, by their ALSA names, and how each is stored in a WAV.

Kept free of `alsaaudio` so that the config and the segment writer can use it
on a machine without ALSA (capture.py maps the names to ALSA constants).
"""
from __future__ import annotations

from dataclasses import dataclass

from processing.core.wavheader import IEEE_FLOAT as WAVE_FLOAT, PCM as WAVE_PCM


@dataclass(frozen=True)
class SampleFormat:
    name: str  # ALSA name, as in the config
    bytes: int  # per sample (one channel)
    wav_tag: int
    bits: int


FORMATS = {f.name: f for f in (
    SampleFormat("S16_LE", 2, WAVE_PCM, 16),
    SampleFormat("S24_3LE", 3, WAVE_PCM, 24),
    SampleFormat("S32_LE", 4, WAVE_PCM, 32),
    SampleFormat("FLOAT_LE", 4, WAVE_FLOAT, 32),
)}
