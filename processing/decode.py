"""Decoding WAV files: one recording, or consecutive segments of one, as one stream.

The desktop's adapter around processing.core.decoder: it opens files, reads
recorderd's sidecars to place the samples lost between segments, and turns
what the decoder could not do into one-line errors.
"""
from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import asdict
from pathlib import Path

from .core.decoder import DecoderSettings, DecoderStatus, StreamDecoder
from .core.frames import Frames
from .errors import InputError, warn
from .wav import WavInfo, iter_blocks, read_salvaged

BLOCK_FRAMES = 1 << 18  # 5.5 s at 48 kHz: few calls, a few MB


def sidecar_of(path: str | os.PathLike) -> Path:
    return Path(path).with_suffix(".json")


def _first_frame(path) -> int | None:
    """The segment's first sample index in the stream, from recorderd's sidecar."""
    p = sidecar_of(path)
    if not p.is_file():
        return None
    try:
        meta = json.loads(p.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise InputError(f"{p}: unreadable sidecar ({e})") from None
    v = meta.get("first_frame") if isinstance(meta, dict) else None
    if v is None:
        return None
    if not isinstance(v, int) or v < 0:
        raise InputError(f"{p}: first_frame must be a non-negative integer, not {v!r}")
    return v


def open_segments(paths, warn=warn) -> list[WavInfo]:
    """Check that the files can be decoded as one stereo stream; a file cut short is decoded as
    far as it goes, `warn` told (one line per file)."""
    if not paths:
        raise InputError("no input files given")
    infos = [read_salvaged(p, warn) for p in paths]
    for info in infos:
        if info.channels != 2:
            raise InputError(f"{info.path}: {info.channels} channel(s); expected a stereo "
                             "recording (multiplexer on one channel, sync on the other)")
        if info.rate != infos[0].rate:
            raise InputError(f"{info.path}: {info.rate} Hz, but {infos[0].path} is "
                             f"{infos[0].rate} Hz; segments of one recording share a rate")
    return infos


class Progress:
    """A one-line progress bar on a terminal; silent otherwise."""

    def __init__(self, total: int, stream=None):
        self.total, self.stream = max(total, 1), stream or sys.stderr
        self.on = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.last = 0.0

    def update(self, done: int) -> None:
        now = time.monotonic()
        if self.on and now - self.last > 0.2:
            self.last = now
            f = min(done / self.total, 1.0)
            self.stream.write(f"\r[{'#' * int(30 * f):<30}] {100 * f:5.1f}%")
            self.stream.flush()

    def close(self) -> None:
        if self.on:
            self.stream.write("\r" + " " * 40 + "\r")
            self.stream.flush()


def decode_files(paths, settings: dict | None = None, progress: bool = False, warn=warn):
    """Decode WAV segments in order; returns (frames, status, meta).

    Files are decoded offline: the polarity is settled on the whole recording
    (in the same pass) unless the evidence is overwhelming sooner. A file holding fewer samples
    than its header claims is decoded as far as it goes, and `warn` told in one line."""
    infos = open_segments(paths, warn)
    d = StreamDecoder(DecoderSettings(sample_rate_hz=infos[0].rate, **{"offline": True, **(settings or {})}))
    parts: list[Frames] = []
    bar = Progress(sum(i.n_frames for i in infos)) if progress else None
    done = 0
    expected = None  # stream index the next segment should start at
    for info in infos:
        first = _first_frame(info.path)
        if first is not None and expected is not None:
            if first < expected:
                raise InputError(f"{sidecar_of(info.path)}: first_frame {first} overlaps the "
                                 f"previous segment (which ends at {expected})")
            if first > expected:
                parts.append(d.feed_gap(first - expected))
        for block in iter_blocks(info, BLOCK_FRAMES, native=True):
            parts.append(d.feed(block))
            done += len(block)
            if bar:
                bar.update(done)
        expected = (first if first is not None else (expected or 0)) + info.n_frames
    parts.append(d.flush())
    if bar:
        bar.close()
    st = d.status()
    frames = Frames.concat(parts)
    if not len(frames):
        raise InputError(_why_nothing(infos, st))
    meta = dict(sources=[os.path.basename(i.path) for i in infos], sample_rate_hz=infos[0].rate,
                format=infos[0].format_name, duration_s=round(sum(i.duration_s for i in infos), 6),
                decoder={k: _jsonable(v) for k, v in asdict(st).items() if k not in ("state", "locked")},
                polarity=polarity_line(st))
    return frames, st, meta


def _jsonable(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None  # JSON has no inf
    return v


def _why_nothing(infos, st: DecoderStatus) -> str:
    name = infos[0].path if len(infos) == 1 else f"{infos[0].path} (+{len(infos) - 1} more)"
    seconds = sum(i.duration_s for i in infos)
    if st.samples_in == 0:
        return f"{name}: no audio in the file (0 samples)"
    if st.peak == 0.0:
        return f"{name}: silent (every sample is zero); check the cable and the input level"
    if st.sync_channel is None:
        return (f"{name}: no sync signal on either channel in {seconds:.1f} s of audio; "
                "expected a square wave at 50-70 Hz (the counter's MSB) on one channel")
    return f"{name}: sync found but no complete cycle decoded in {seconds:.1f} s of audio"


FIX_POLARITY = ('set [decode] inverted = "yes" or "no" in take.toml or the calibration file '
                '(mocap decode --inverted yes|no)')


def polarity_line(st: DecoderStatus) -> str:
    """The polarity decision and its margin, in words."""
    pol = "inverted" if st.inverted else "not inverted"
    if st.polarity_evidence == "told":
        return pol + " (as told)"
    why = st.polarity_evidence or "no frames to weigh"
    if not st.polarity_certain:
        return f"{pol} (uncertain: nothing told the polarities apart, {why}; {FIX_POLARITY})"
    return f"{pol} ({why})"


def resolve_settings(tables, calibration=None) -> dict:
    """Decoder settings from `[decode]` tables in order of precedence (take.toml,
    a session file, the board file): the first that sets a key wins, the first
    that remembers its recording's polarity gives the prior; the range
    calibration is evidence for the polarity."""
    out: dict = {}
    for key in ("inverted", "sync_channel"):
        v = next((getattr(t, key) for t in tables if getattr(t, key) is not None), None)
        if v is not None:
            out[key] = v
    prior = next((t.recorded_inverted for t in tables if t.recorded_inverted is not None), None)
    if prior is not None:
        out["prior_inverted"] = prior
    if calibration is not None:
        out["calibration"] = calibration
    return out


def polarity_caveat(frames: Frames) -> str | None:
    """When frames were decoded with a guessed polarity: the real cause of
    what fails downstream, and the setting that fixes it."""
    if not len(frames) or not frames.polarity_uncertain.any():
        return None
    return f"the decoder could not tell the recording's polarity and assumed it; {FIX_POLARITY}"


def blame_polarity(frames: Frames, error: Exception) -> Exception:
    """`error` as it should reach the user: led by the polarity caveat if there is one."""
    why = polarity_caveat(frames)
    return InputError(f"{why} (then: {error})") if why else error


def summary(st: DecoderStatus, frames: Frames) -> str:
    side = {0: "left", 1: "right"}.get(st.sync_channel, "?")
    pol = polarity_line(st)
    corner = "DC-coupled" if not st.corner_hz or st.corner_hz < 0.05 else f"AC corner {st.corner_hz:.2f} Hz"
    hum = f", hum {'/'.join(f'{h:g}' for h in st.hum_hz)} Hz removed" if st.hum_hz else ""
    rate = f"{st.cycle_hz:.2f}" if st.cycle_hz else "?"
    span = frames.time_s[-1] - frames.time_s[0] if len(frames) else 0.0
    return (f"{len(frames)} frames over {span:.1f} s, sync on the {side} channel, {pol}, "
            f"{corner}{hum}, cycle {rate} Hz, {st.cycles_lost} cycles lost, "
            f"{int(frames.clipped.sum())} clipped, {int(frames.suspect.sum())} suspect")
