"""Is the line-in set up right? A few seconds of recording in, a short report out.

What a user setting the capture gain needs to know: each channel's swing and
peak (dBFS), clipping, whether the sync channel is there (and which one it is,
and whether the card inverts), the board's cycle rate, the card's AC-coupling
corner and mains hum, and where the sync or all signal went missing.

Built on the decoder (processing.core.decoder: sync channel, polarity, corner,
hum, cycle rate, clipped and lost cycles); the levels and the missing-signal
intervals are measured here directly on the samples, in short windows.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace

import numpy as np

from .core.decoder import DecoderSettings, StreamDecoder
from .core.frames import Frames
from .core.layout import CYCLE_HZ_RANGE
from .core.runs import true_runs
from .errors import InputError
from .wav import iter_blocks, read_info

# A sample this close to full scale is taken as clipped: 3 LSB below it at 16 bit,
# so the largest integer codes (+32767 / -32768) count, and so does a float file
# that a recorder clamped to ±1.
CLIP_LEVEL = 0.9999
# Headroom advice: above -1 dBFS a louder movement or a warmer board clips; below
# -20 dBFS a 16-bit recording spends bits it does not have to.
HOT_DBFS = -1.0
LOW_DBFS = -20.0
# Missing-signal detection works on windows of 20 ms: more than one cycle even at
# 50 Hz, so a present sync channel always shows its full square wave in one.
WINDOW_S = 0.02
SILENCE_RMS = 1e-3  # both channels below -60 dBFS: samples lost (a recorder overrun)
SYNC_GONE_SHARE = 0.1  # sync channel rms below this share of its usual: sync missing


@dataclass(frozen=True)
class ChannelLevels:
    name: str  # "left" / "right"
    role: str  # "multiplexer", "sync" or "unknown"
    peak: float  # largest |sample|, full scale 1
    swing: float  # max - min, full scale 2 = rail to rail
    rms: float
    clipped_samples: int

    @property
    def peak_dbfs(self) -> float:
        return 20 * math.log10(self.peak) if self.peak > 0 else -math.inf


@dataclass(frozen=True)
class Interval:
    start_s: float
    duration_s: float


@dataclass(frozen=True)
class LevelReport:
    path: str
    rate_hz: int
    format: str
    seconds: float  # audio examined
    channels: tuple[ChannelLevels, ChannelLevels]
    sync_channel: int | None  # 0 left, 1 right, None: no sync found
    inverted: bool | None
    polarity_certain: bool
    cycle_hz: float | None  # median over the frames
    cycle_hz_range: tuple[float, float] | None
    corner_hz: float | None  # multiplexer channel (the decoder's); 0 = DC-coupled
    sync_corner_hz: float | None  # sync channel, from its droop
    hum_hz: tuple
    frames: int
    cycles_lost: int
    clipped_cycles: int
    silence: tuple[Interval, ...]
    sync_missing: tuple[Interval, ...]
    problems: tuple[str, ...] = field(default=())

    @property
    def ok(self) -> bool:
        return not self.problems


def channel_levels(x: np.ndarray, names=("left", "right"), roles=("unknown", "unknown")):
    """Per-channel peak, swing, rms and clipped-sample count of x (n, 2)."""
    x = np.asarray(x, np.float64)
    if len(x) == 0:
        return tuple(ChannelLevels(n, r, 0.0, 0.0, 0.0, 0) for n, r in zip(names, roles))
    peak = np.abs(x).max(0)
    swing = x.max(0) - x.min(0)
    rms = np.sqrt((x ** 2).mean(0))
    clipped = (np.abs(x) >= CLIP_LEVEL).sum(0)
    return tuple(ChannelLevels(names[c], roles[c], float(peak[c]), float(swing[c]),
                               float(rms[c]), int(clipped[c])) for c in range(2))


def window_rms(x: np.ndarray, n: int) -> np.ndarray:
    """RMS of each channel over consecutive windows of n samples: (n_windows, 2)."""
    k = len(x) // n
    w = np.asarray(x[: k * n], np.float64).reshape(k, n, -1)
    return np.sqrt((w ** 2).mean(1))


def runs(mask: np.ndarray, window_s: float) -> tuple[Interval, ...]:
    """Runs of True in a per-window mask as time intervals."""
    return tuple(Interval(a * window_s, (b - a) * window_s) for a, b in zip(*true_runs(mask)))


def refine(run: Interval, quiet: np.ndarray, n: int, fs: float) -> Interval:
    """Move a run's ends, found on whole windows, to the samples: grow it by at most one
    window each way over samples that are themselves quiet."""
    a, b = int(round(run.start_s * fs)), int(round((run.start_s + run.duration_s) * fs))
    lo, hi = max(0, a - n), min(len(quiet), b + n)
    before = quiet[lo:a][::-1]
    a -= int(np.argmin(before)) if not before.all() else len(before)
    after = quiet[b:hi]
    b += int(np.argmin(after)) if not after.all() else len(after)
    return Interval(round(a / fs, 4), round((b - a) / fs, 4))


def missing_signal(x: np.ndarray, fs: float, sync_channel: int | None):
    """(silence, sync_missing) intervals: all signal gone, or only the sync channel."""
    n = max(1, int(round(WINDOW_S * fs)))
    r = window_rms(x, n)
    silent = (r < SILENCE_RMS).all(1)
    quiet = (np.abs(x) < SILENCE_RMS).all(1)
    silence = tuple(refine(iv, quiet, n, fs) for iv in runs(silent, n / fs))
    if sync_channel is None or not (~silent).any():
        return silence, ()
    s = r[:, sync_channel]
    floor = SYNC_GONE_SHARE * np.median(s[~silent])
    gone = ~silent & (s < floor)
    flat = np.abs(x[:, sync_channel]) < floor
    return silence, tuple(refine(iv, flat, n, fs) for iv in runs(gone, n / fs))


def sync_corner_hz(sync: np.ndarray, fs: float) -> float | None:
    """The sync channel's AC-coupling corner, from the droop of its plateaus.

    Between two edges the counter's MSB is a constant level; a first-order high-pass
    turns a constant into y(t) = y(0) exp(-t / tau), tau = 1 / (2 pi fc) (SIGNAL.md's
    coupling model). Two points dt apart on one plateau give fc = ln(y1 / y2) / (2 pi dt);
    the median over plateaus is the estimate (0 when DC-coupled). None without plateaus.
    """
    s = np.asarray(sync, np.float64)
    lo, hi = CYCLE_HZ_RANGE
    shortest, longest = fs / (2 * hi * 1.1), fs / (2 * lo * 0.9)  # a half cycle, in samples
    cross = np.flatnonzero(np.diff(np.signbit(s)))
    spans = np.diff(cross)
    keep = (spans >= shortest) & (spans <= longest)
    a, length = cross[:-1][keep], spans[keep]
    if len(a) < 4:
        return None
    # Points 15 % and 85 % into the plateau: clear of the edges' ringing and settling.
    h = max(1, int(fs * 1e-4))
    i1, i2 = a + (0.15 * length).astype(int), a + (0.85 * length).astype(int)
    y1 = np.array([s[i - h: i + h].mean() for i in i1])
    y2 = np.array([s[i - h: i + h].mean() for i in i2])
    big = np.abs(y1) > 0.3 * np.median(np.abs(y1))
    ok = big & (y1 * y2 > 0)
    if ok.sum() < 4:
        return None
    fc = np.log(y1[ok] / y2[ok]) / (2 * np.pi * (i2 - i1)[ok] / fs)
    return max(0.0, float(np.median(fc)))


def cycle_rates(frames: Frames) -> np.ndarray:
    """Cycle rate between consecutive frames (Hz), from cycles with no loss between them."""
    if len(frames) < 2:
        return np.zeros(0)
    dseq, dt = np.diff(frames.seq), np.diff(frames.time_s)
    ok = (dseq == 1) & (dt > 0)  # not across a gap: a torn cycle has no true length
    return 1.0 / dt[ok]


def check_levels(x: np.ndarray, fs: float, *, path: str = "", fmt: str = "",
                 block: int = 4800) -> LevelReport:
    """The report for a stereo recording x (n, 2), full scale ±1, at fs Hz."""
    x = np.asarray(x)
    if x.ndim != 2 or x.shape[1] != 2:
        raise InputError(f"{path or 'input'}: {x.shape[1] if x.ndim == 2 else 1} channel(s); "
                         "expected a stereo line-in recording (multiplexer + sync)")
    dec = StreamDecoder(DecoderSettings(sample_rate_hz=fs, offline=True))  # polarity: the whole file
    frames = Frames.concat([dec.feed(x[i: i + block]) for i in range(0, len(x), block)]
                           + [dec.flush()])
    st = dec.status()
    sc = st.sync_channel
    roles = ("unknown", "unknown") if sc is None else \
        tuple("sync" if c == sc else "multiplexer" for c in range(2))
    chans = channel_levels(x, roles=roles)
    silence, sync_missing = missing_signal(x, fs, sc)
    rates = cycle_rates(frames)
    report = LevelReport(
        path=path, rate_hz=int(fs), format=fmt, seconds=len(x) / fs, channels=chans,
        sync_channel=sc, inverted=st.inverted, polarity_certain=st.polarity_certain,
        cycle_hz=float(np.median(rates)) if len(rates) else st.cycle_hz,
        cycle_hz_range=(float(rates.min()), float(rates.max())) if len(rates) else None,
        corner_hz=st.corner_hz,
        sync_corner_hz=None if sc is None else sync_corner_hz(x[:, sc], fs), hum_hz=tuple(st.hum_hz), frames=len(frames),
        cycles_lost=st.cycles_lost, clipped_cycles=st.clipped_cycles,
        silence=silence, sync_missing=sync_missing)
    return LevelReport(**{**report.__dict__, "problems": problems(report)})


def problems(r: LevelReport) -> tuple[str, ...]:
    """What the user should fix, one line each, most urgent first."""
    out = []
    for c in r.channels:
        if c.clipped_samples:
            cyc = f", {r.clipped_cycles} cycles flagged" if r.clipped_cycles else ""
            out.append(f"clipping: {c.clipped_samples} samples at full scale on the {c.name} "
                       f"({c.role}) channel{cyc}: lower the capture gain")
        elif c.peak_dbfs > HOT_DBFS:
            out.append(f"{c.name} channel peaks at {c.peak_dbfs:.1f} dBFS: under 1 dB of "
                       "headroom; lower the capture gain a few dB")
    if r.sync_channel is None:
        out.append("no sync found on either channel: is the board powered and the cable "
                   "in the line input (not a mic input)?")
    else:
        mux = r.channels[1 - r.sync_channel]
        if mux.peak_dbfs < LOW_DBFS:
            out.append(f"multiplexer channel peaks at only {mux.peak_dbfs:.1f} dBFS: raise "
                       "the capture gain")
    for iv in r.sync_missing:
        out.append(f"sync missing for {iv.duration_s:.2f} s from {iv.start_s:.2f} s: "
                   "a loose jack or cable?")
    for iv in r.silence:
        out.append(f"silence for {iv.duration_s:.2f} s at {iv.start_s:.2f} s: samples lost "
                   "(recorder overrun) or the input muted")
    lo, hi = CYCLE_HZ_RANGE
    if r.cycle_hz is not None and not lo * 0.95 <= r.cycle_hz <= hi * 1.05:
        out.append(f"cycle rate {r.cycle_hz:.1f} Hz is outside the board's {lo:g}-{hi:g} Hz: "
                   "is this the board's signal?")
    return tuple(out)


def level_check_file(path: str | os.PathLike, seconds: float = 5.0) -> LevelReport:
    """Read the first `seconds` of a WAV file (0: all of it) and check it."""
    if seconds < 0 or not math.isfinite(seconds):
        raise InputError(f"--seconds {seconds}: expected a positive number of seconds, or 0 "
                         "for the whole file")
    info = read_info(path, allow_truncated=True)  # a segment still being written is fine
    want = info.n_frames if seconds == 0 else min(info.n_frames, int(round(seconds * info.rate)))
    blocks, have = [], 0
    for b in iter_blocks(info, 1 << 16):
        blocks.append(b[: want - have])
        have += len(blocks[-1])
        if have >= want:
            break
    x = np.concatenate(blocks) if blocks else np.zeros((0, info.channels), np.float32)
    if info.channels != 2:
        raise InputError(f"{path}: {info.channels} channel(s); expected a stereo line-in "
                         "recording (multiplexer + sync)")
    if len(x) < info.rate * 0.5:
        raise InputError(f"{path}: {len(x) / info.rate:.2f} s of audio; expected at least "
                         "0.5 s (better 5)")
    r = check_levels(x, info.rate, path=os.fspath(path), fmt=info.format_name)
    if info.truncation:  # a file shorter than its header says: what was recorded is not all there
        r = replace(r, problems=(*r.problems, f"{info.truncation}: still being written, or cut short (a copy, "
                                              "or a recorder that stopped mid-take); mocap decode decodes "
                                              "only what is there"))
    return r


def _fmt_corner(v: float | None) -> str:
    # Below 0.5 Hz the droop over a half cycle is under 2.5 %: call it DC.
    return "-" if v is None else ("DC-coupled" if v < 0.5 else f"{v:.1f} Hz")


def _fmt_hz(v: float | None) -> str:
    return "-" if v is None else f"{v:.1f} Hz"


def format_report(r: LevelReport) -> str:
    """The human-readable report: levels, sync, timing, then the verdict."""
    lines = [f"{r.path}: {r.seconds:.1f} s, {r.rate_hz} Hz {r.format}"]
    for c in r.channels:
        lines.append(f"  {c.name:<5} ({c.role}): peak {c.peak_dbfs:6.1f} dBFS, swing "
                     f"{100 * c.swing / 2:5.1f} % of full range, clipped samples {c.clipped_samples}")
    if r.sync_channel is None:
        lines.append("  sync: not found")
    else:
        pol = "inverted" if r.inverted else "not inverted"
        if not r.polarity_certain:
            pol += " (uncertain)"
        lines.append(f"  sync: {('left', 'right')[r.sync_channel]} channel, polarity {pol}")
    rng = "" if r.cycle_hz_range is None else \
        f" (range {r.cycle_hz_range[0]:.1f}-{r.cycle_hz_range[1]:.1f})"
    corner = f"{_fmt_corner(r.corner_hz)} (multiplexer), {_fmt_corner(r.sync_corner_hz)} (sync)"
    hum = ", ".join(f"{h:g} Hz" for h in r.hum_hz) or "none"
    lines.append(f"  cycle rate {_fmt_hz(r.cycle_hz)}{rng}; hum {hum}")
    lines.append(f"  coupling corner {corner}")
    lines.append(f"  frames {r.frames}, cycles lost {r.cycles_lost}, clipped cycles "
                 f"{r.clipped_cycles}")
    lines += [f"  problem: {p}" for p in r.problems] or ["  ok: levels and sync look right"]
    return "\n".join(lines)


def report_dict(r: LevelReport) -> dict:
    """The report as plain JSON-able data (`--json`)."""
    d = {k: v for k, v in r.__dict__.items() if k not in ("channels", "silence", "sync_missing")}
    d["channels"] = [{**c.__dict__, "peak_dbfs": c.peak_dbfs if c.peak else None}
                     for c in r.channels]
    d["silence"] = [iv.__dict__ for iv in r.silence]
    d["sync_missing"] = [iv.__dict__ for iv in r.sync_missing]
    d["problems"] = list(r.problems)
    d["ok"] = r.ok
    return d
