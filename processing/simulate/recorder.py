"""What a sound card does to the board's outputs (SIGNAL.md, "What the recorder adds").

In order: gain (volts -> full scale), the ADC's band-limiting (the analog signal,
rendered `adc_oversample` times faster, goes through scipy's polyphase
anti-alias FIR: band-limited steps with ringing, no delay), first-order AC
coupling per channel, hum, DC offset, hiss, polarity, saturation. Overruns,
channel order and the sample format come last (see `finish`).
"""
from __future__ import annotations

import numpy as np
from scipy import signal

from .board import ZERO_G_V

HUM_THIRD_HARMONIC = 0.3  # relative amplitude of 3 x mains in the hum


def coupling_sos(corner_hz: float | None, fs: int) -> np.ndarray | None:
    """A first-order high-pass (bilinear transform of 1 - 1/(1 + s/wc)), or None for DC coupling."""
    if corner_hz is None:
        return None
    return signal.butter(1, corner_hz, "highpass", fs=fs, output="sos")


def preroll_s(s) -> float:
    """How long the board has been running before the first recorded sample: the
    coupling capacitors are charged to their steady state by then (10 time constants)."""
    corners = [fc for fc in s.hp_corner_hz if fc is not None]
    return max(0.2, 10 / (2 * np.pi * min(corners))) if corners else 0.2


def line_level(mux_v: np.ndarray, sync_fs: np.ndarray, s) -> np.ndarray:
    """The board's two outputs as the recorder's input stage sees them, (n, 2) full scale."""
    return np.stack([s.gain_fs_per_v * (mux_v - ZERO_G_V), sync_fs], axis=1)


def record(x_os: np.ndarray, s, rng: np.random.Generator, t0: float) -> tuple[np.ndarray, np.ndarray]:
    """Oversampled line level (n_os, 2) -> (audio (n, 2) at s.fs, clipped bool (n,)) before overruns.

    t0: the time of the first oversampled point (sample j of the output is at t0 + j/fs).
    """
    x = signal.resample_poly(x_os, 1, s.adc_oversample, axis=0) if s.adc_oversample > 1 else x_os.copy()
    for ch, fc in enumerate(s.hp_corner_hz):
        sos = coupling_sos(fc, s.fs)
        if sos is not None:
            x[:, ch] = signal.sosfilt(sos, x[:, ch])
    n = len(x)
    if s.hum_fs:
        t = t0 + np.arange(n) / s.fs
        phase = rng.uniform(0, 2 * np.pi, 2)
        w = 2 * np.pi * s.hum_hz * t[:, None]
        x += s.hum_fs * (np.sin(w + phase) + HUM_THIRD_HARMONIC * np.sin(3 * w + 2 * phase))
    x += np.asarray(s.dc_offset_fs)
    if s.hiss_fs:
        x += rng.normal(0.0, s.hiss_fs, x.shape)
    if s.invert:
        x = -x
    clipped = np.abs(x) >= s.clip_fs
    np.clip(x, -s.clip_fs, s.clip_fs, out=x)
    return x, clipped.any(axis=1)


def gap_samples(s, n: int) -> list[tuple[int, int, str]]:
    """Overruns as sample ranges [i0, i1) of the undropped recording, clipped to it."""
    out = []
    for t, d, mode in s.gaps:
        i0 = min(n, int(round(t * s.fs)))
        i1 = min(n, int(round((t + d) * s.fs)))
        if i1 > i0:
            out.append((i0, i1, mode))
    return out


def finish(x: np.ndarray, s) -> np.ndarray:
    """Apply overruns (silence: zeros; drop: samples removed), channel order and format quantisation."""
    x = x.copy()
    keep = np.ones(len(x), bool)
    for i0, i1, mode in gap_samples(s, len(x)):
        if mode == "silence":
            x[i0:i1] = 0.0
        else:
            keep[i0:i1] = False
    x = x[keep]
    if s.swap:
        x = x[:, ::-1]
    return quantise(x, s.fmt)


def quantise(x: np.ndarray, fmt: str) -> np.ndarray:
    """The values a WAV of this format stores, as float32 (what processing.wav reads back)."""
    if fmt == "float32":
        return x.astype(np.float32)
    scale = {"int16": 32768.0, "int24": 8388608.0}[fmt]
    q = np.clip(np.round(x * scale), -scale, scale - 1)
    return (q / scale).astype(np.float32)
