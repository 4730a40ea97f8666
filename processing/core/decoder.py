"""Streaming line-in decoder: stereo samples in, one frame per cycle out (SIGNAL.md).

    d = StreamDecoder(DecoderSettings(sample_rate_hz=48000))
    frames = Frames.concat([d.feed(block) for block in blocks] + [d.flush()])

Batch decoding is the same code: `decode(x, settings)` is `feed(x)` + `flush()`,
and any split of the input gives identical frames, because every decision is
taken on windows fixed in absolute sample positions:

1. Acquire: the first `analysis_s` of audio decide which channel is the sync,
   the polarity, the sync edges' settling, the AC-coupling corner and the hum
   (sync.py, coupling.py). Without a sync the next window is tried.
2. Track: sync edges are found as threshold crossings; consecutive slot-0
   edges with one half-cycle edge between them make a cycle (slots.py).
3. Measure: each cycle's samples, from the previous cycle's reference slot to
   its own end, are integrated locally to undo the coupling; each slot's hold
   mean minus the reference (interpolated in time between the previous and
   this cycle's reference slot) is the value.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from . import coupling as cpl
from . import faults, slots, sync
from .frames import Frames
from .layout import CYCLE_HZ_RANGE, N_SLOTS, N_VALUES, REF_SLOT

RECENT = 8  # periods remembered for the torn-cycle test
# The polarity is called certain when the wrong reference candidate leaves
# this many times the variance the right one does.
POLARITY_MARGIN = 1.5
# How much audio acquisition may take to see the inputs move before it
# settles for "not inverted" (frames start after it).
POLARITY_MAX_S = 20.0
HUM_REFIT_S = 1.0  # audio after a drop used to measure the hum's new phase
PAD = 3  # samples around a cycle's window for fractional indexing


@dataclass(frozen=True)
class DecoderSettings:
    sample_rate_hz: float
    sync_channel: int | None = None  # 0 left, 1 right; None: find it
    inverted: bool | None = None  # None: find it
    corner_hz: float | None = None  # mux channel AC-coupling corner; 0 DC; None: measure
    remove_hum: bool = True
    analysis_s: float = 3.0  # audio used to measure the above before the first frame
    # Short blocks are gathered until this much audio is pending: latency for
    # throughput. 0 decodes on every block (the device's low-latency setting).
    batch_s: float = 0.25


@dataclass(frozen=True)
class DecoderStatus:
    state: str  # "acquiring", "locked", "searching" (lost sync), "no_sync"
    locked: bool
    sync_channel: int | None
    inverted: bool | None
    polarity_certain: bool
    corner_hz: float | None  # multiplexer channel's AC-coupling corner
    sync_corner_hz: float | None
    hum_hz: tuple
    cycle_hz: float | None
    frames: int
    cycles_lost: int
    clipped_cycles: int
    samples_in: int
    peak: float  # largest |sample| seen, full scale 1


@dataclass(frozen=True)
class _Lock:
    """What acquisition measured; fixed for the rest of the stream."""

    sync_col: int
    sign: float  # +1, or -1 when the recording is inverted
    polarity_certain: bool
    threshold: float  # sync crossing level (recording units, before sign)
    min_step: float
    tau: float  # sync edges' settling time constant, samples
    coupling: cpl.Coupling
    period: float  # samples, at the start of the acquisition window
    sync_corner_hz: float
    gap_run: int  # identical samples in a row that make a filled gap


class StreamDecoder:
    def __init__(self, settings: DecoderSettings):
        if not settings.sample_rate_hz > 0:
            raise ValueError(f"sample_rate_hz must be positive, not {settings.sample_rate_hz!r}")
        if settings.sync_channel not in (None, 0, 1):
            raise ValueError(f"sync_channel must be 0, 1 or None, not {settings.sync_channel!r}")
        self.settings = settings
        self.fs = float(settings.sample_rate_hz)
        self._analysis = max(int(round(settings.analysis_s * self.fs)), int(self.fs * 0.25))
        self._win = sync.EdgeWindows(self.fs)
        self._batch = int(round(settings.batch_s * self.fs))
        self._pending: list[np.ndarray] = []
        self._n_pending = 0
        self._buf = np.zeros((0, 2), np.float32)
        self._start = 0  # absolute index of _buf[0]
        self._lock: _Lock | None = None
        self._tried_to = 0  # acquisition windows before this index had no sync
        self._acq_len = self._analysis  # grows while the polarity is undecided
        self._acq_max = max(self._analysis, int(round(POLARITY_MAX_S * self.fs)))
        self._undecided = False
        self._candidate: _Lock | None = None  # measured, its polarity still undecided
        self._edges = np.zeros(0)  # pending edge positions (absolute samples)
        self._rising = np.zeros(0, bool)
        self._clips = np.zeros(0, np.int64)  # absolute positions of clipped samples
        self._hum: cpl.Coupling | None = None  # the coupling in force (hum phase resets at drops)
        self._refit_at = None  # a drop was seen here: measure the hum again from here
        self._after_drop = False
        self._scan = 0  # crossings before this absolute index have been measured
        self._periods = np.zeros(0)  # recent clean periods (samples)
        self._last = None  # (slot-0 position, seq, end) of the last frame's cycle
        self._frames = self._lost = self._clipped = 0
        self._peak = 0.0
        self._n_in = 0
        self._locked = False

    # -- public ---------------------------------------------------------------
    def feed(self, block: np.ndarray) -> Frames:
        """Decode what `block` completes. Float blocks are full scale ±1;
        integer PCM (int16, int32) is scaled to that on the way in. Blocks
        shorter than `batch_s` are held until that much audio is pending."""
        block = np.asarray(block)
        if block.ndim != 2 or block.shape[1] != 2:
            raise ValueError(f"block must have shape (n, 2), not {block.shape}")
        self._pending.append(block)
        self._n_pending += len(block)
        self._n_in += len(block)
        if self._n_pending < self._batch:
            return Frames.empty()
        if self._lock is None:
            # Acquiring: nothing can come out before the window is complete,
            # and merging every block into a growing buffer would copy it
            # again and again.
            have = self._start + len(self._buf) + self._n_pending
            if have < self._tried_to + self._acq_len:
                return Frames.empty()
        self._take_pending()
        return self._run(final=False)

    def _take_pending(self) -> None:
        n = len(self._buf)
        buf = np.empty((n + self._n_pending, 2), np.float32)
        buf[:n] = self._buf
        for block in self._pending:
            new = buf[n: n + len(block)]
            if block.dtype.kind == "i":
                scale = np.float32(1.0 / (1 << (8 * block.dtype.itemsize - 1)))
                np.multiply(block, scale, out=new, casting="unsafe")
            else:
                new[:] = block
            if len(block):
                peak = max(float(new.max()), -float(new.min()))
                self._peak = max(self._peak, peak)
                if peak >= faults.CLIP_LEVEL:
                    self._clips = np.concatenate([self._clips,
                                                  faults.clip_positions(new, self._start + n)])
            n += len(block)
        self._buf = buf
        self._pending, self._n_pending = [], 0

    def feed_gap(self, n_samples: int) -> Frames:
        """`n_samples` known lost (a recorder overrun): decoded as silence,
        which no frame spans and which `seq` counts through."""
        return self.feed(np.zeros((int(n_samples), 2), np.float32))

    def flush(self) -> Frames:
        self._take_pending()
        out = self._run(final=True)
        self._locked = False
        return out

    def status(self) -> DecoderStatus:
        lk = self._lock
        period = np.median(self._periods) if len(self._periods) else (lk.period if lk else None)
        if lk is None:
            state = "no_sync" if self._tried_to > 0 else "acquiring"
        else:
            state = "locked" if self._locked else "searching"
        return DecoderStatus(
            state=state, locked=self._locked and lk is not None,
            sync_channel=lk.sync_col if lk else None,
            inverted=(lk.sign < 0) if lk else None,
            polarity_certain=lk.polarity_certain if lk else False,
            corner_hz=lk.coupling.corner_hz if lk else None,
            sync_corner_hz=lk.sync_corner_hz if lk else None,
            hum_hz=lk.coupling.hum_hz if lk else (),
            cycle_hz=self.fs / period if period else None,
            frames=self._frames, cycles_lost=self._lost, clipped_cycles=self._clipped,
            samples_in=self._n_in, peak=self._peak)

    # -- acquisition ----------------------------------------------------------
    def _run(self, final: bool) -> Frames:
        while self._lock is None:
            have = self._start + len(self._buf) - self._tried_to
            if have < self._acq_len and not final:
                return Frames.empty()
            lo = self._tried_to - self._start
            window = self._buf[lo: lo + self._acq_len]
            if len(window) == 0:
                return Frames.empty()
            last_try = final and have <= self._acq_len or self._acq_len >= self._acq_max
            self._lock = self._acquire(window, self._tried_to, last_try)
            if self._lock is not None:
                self._hum = self._lock.coupling
            elif self._undecided and not last_try:
                # Nothing moved enough to tell the polarity: look at more audio.
                self._acq_len = min(self._acq_len + self._analysis, self._acq_max)
            else:
                self._tried_to += len(window)
                self._acq_len = self._analysis
                self._candidate = None
                self._drop_before(self._tried_to)
                self._scan = self._tried_to
        return self._track(final)

    def _acquire(self, x: np.ndarray, t0: int, last_try: bool = True) -> _Lock | None:
        """Measure the stream's constants on x, whose first sample is absolute t0.
        Unless `last_try`, an undecided polarity returns None with _undecided
        set; the next, longer window then only looks at the polarity again."""
        self._undecided = False
        if self._candidate is None:
            self._candidate = self._measure_lock(x[: self._analysis], t0)
            if self._candidate is None:
                return None
        lock = self._candidate
        if self.settings.inverted is not None:
            sign, certain = (-1.0 if self.settings.inverted else 1.0), True
        else:
            sign, certain = self._polarity_of(x, t0, lock)
            if not certain:
                if not last_try:
                    self._undecided = True
                    return None
                sign = 1.0  # most recorders do not invert: the prior, when the data cannot tell
        self._candidate = None
        return replace(lock, sign=sign, polarity_certain=certain)

    def _measure_lock(self, x: np.ndarray, t0: int) -> _Lock | None:
        """Everything but the polarity, from x (first sample absolute t0)."""
        s = self.settings
        if len(x) < 16 * self._win.margin:
            return None
        x = x.astype(np.float64)
        if s.sync_channel is None:
            scores = [sync.sync_score(x[:, c], self.fs) for c in (0, 1)]
            col = int(np.argmin(scores))
            if not np.isfinite(scores[col]):
                return None
        else:
            col = s.sync_channel
        y = x[:, col]
        thr = float(np.median(y))
        idx = sync.crossings(y, thr)
        idx = idx[(idx >= self._win.margin) & (idx < len(y) - self._win.margin)]
        _, step = sync.measure_edges(y, idx, self._win)
        if len(step) < 8:
            return None
        big = np.abs(step) >= 0.5 * np.median(np.abs(step))
        min_step = sync.MIN_STEP_FRACTION * float(np.median(np.abs(step[big])))
        tau = sync.settle_tau(y, idx[np.abs(step) >= min_step], self._win)
        pos, rising = sync.find_edges(y, thr, min_step, self._win, tau, offset=t0)
        falls = pos[~rising]
        if len(falls) < 4:
            return None
        period = float(np.median(np.diff(falls)))
        # The rate drifts: the first cycles are judged against the first periods.
        first_period = float(np.median(np.diff(falls)[:RECENT]))
        if not self.fs / (CYCLE_HZ_RANGE[1] * 1.05) < period < self.fs / (CYCLE_HZ_RANGE[0] * 0.95):
            return None
        mux = x[:, 1 - col]
        # Cycles taken from falling edges: if the recording is inverted they
        # are half a cycle off, but every hold window is still a hold window.
        f0, h, f1, ok, _ = self._cycles(pos, rising, False, np.full(RECENT, period))
        if len(ok):
            clips = faults.clip_positions(x, t0)
            clipped, gap = faults.cycle_faults(x, t0, clips, f0 - period / N_SLOTS, f1, 1 - col,
                                               faults.gap_run(period / N_SLOTS))
            ok &= ~clipped & ~gap
        # Measure on the longest unbroken run of clean cycles: a drop makes
        # the hum's phase jump, a gap or clipping spoils the flatness fit.
        run = _longest_run(ok)
        if run.stop - run.start < 4:
            return None
        f0, h, f1 = f0[run], h[run], f1[run]
        a, b = slots.hold_windows(f0, h, f1, (f1 - h) / 8)
        est = cpl.estimate(mux, a[:, 1:].ravel() - t0, b[:, 1:].ravel() - t0, self.fs, t0 / self.fs)
        coupling = est if s.corner_hz is None else replace(est, corner_hz=float(s.corner_hz))
        if not s.remove_hum:
            coupling = cpl.Coupling(corner_hz=coupling.corner_hz, ramp_per_s=coupling.ramp_per_s)
        # The sync channel's own corner, for the record (edges are timed
        # from line fits either side, which need no correction): the MSB is
        # flat between edges, so the same flatness fit applies.
        inner = 0.15 * (pos[1:] - pos[:-1])
        sync_corner = cpl.estimate(y, pos[:-1] + inner - t0, pos[1:] - inner - t0, self.fs,
                                   t0 / self.fs).corner_hz
        return _Lock(sync_col=col, sign=1.0, polarity_certain=False, threshold=thr,
                     min_step=min_step, tau=tau, coupling=coupling, period=first_period,
                     sync_corner_hz=sync_corner, gap_run=faults.gap_run(period / N_SLOTS))

    def _polarity_of(self, x: np.ndarray, t0: int, lock: _Lock):
        """The polarity from every clean cycle of x under a measured lock."""
        y = x[:, lock.sync_col]
        pos, rising = sync.find_edges(y, lock.threshold, lock.min_step, self._win, lock.tau, offset=t0)
        f0, h, f1, ok, _ = self._cycles(pos, rising, False, np.full(RECENT, lock.period))
        if ok.sum() < 4:
            return 1.0, False
        clipped, gap = faults.cycle_faults(x, t0, faults.clip_positions(x, t0), f0 - (f1 - f0) / N_SLOTS,
                                           f1, 1 - lock.sync_col, lock.gap_run)
        ok &= ~clipped & ~gap
        if ok.sum() < 4:
            return 1.0, False
        return self._polarity(x[:, 1 - lock.sync_col], t0, f0[ok], h[ok], f1[ok], lock.coupling)

    def _polarity(self, mux, t0, f0, h, f1, coupling):
        """The reference is the one input that never moves. Cycles taken from
        falling edges put it in slot 15 if the recording is not inverted, in
        slot 7 if it is. Measured against the right one, the other inputs
        move only with their limbs; against the wrong one (a sensor axis),
        they all carry its motion as well: pick the candidate that leaves
        the least total variance."""
        lv = self._levels(mux, t0, f0, h, f1, coupling)[0][:, 1:]  # slots 0..15
        cost = [np.var(np.delete(lv - lv[:, [r]], r, axis=1), axis=0).sum()
                for r in (REF_SLOT, REF_SLOT - 8)]
        sign = 1.0 if cost[0] <= cost[1] else -1.0
        return sign, bool(max(cost) > POLARITY_MARGIN * min(cost))

    # -- tracking ---------------------------------------------------------------
    def _drop_before(self, index: int) -> None:
        cut = min(max(index - self._start, 0), len(self._buf))
        if cut:
            self._buf = self._buf[cut:]
            self._start += cut
            if len(self._clips):
                self._clips = self._clips[self._clips >= self._start]

    def _track(self, final: bool) -> Frames:
        lk = self._lock
        end = self._start + len(self._buf)
        lo = max(self._scan - self._win.margin - self._start, 0)
        y = self._buf[lo:, lk.sync_col]
        first = self._scan - (self._start + lo)
        pos, rising = sync.find_edges(y, lk.threshold, lk.min_step, self._win, lk.tau, first,
                                      offset=self._start + lo)
        if len(self._edges) and len(pos):
            keep = pos > self._edges[-1] + self._win.margin
            pos, rising = pos[keep], rising[keep]
        self._edges = np.concatenate([self._edges, pos])
        self._rising = np.concatenate([self._rising, rising])
        self._scan = max(end - self._win.margin, self._scan)
        parts = []
        while True:  # one hum segment per pass (see _emit)
            frames, more = self._emit(end, final)
            parts.append(frames)
            if not more:
                return Frames.concat(parts)

    def _cycles(self, pos, rising, inverted, recent):
        """Candidate cycles between consecutive slot-0 edges (see slots.pair_cycles)."""
        zero_edge = rising == inverted
        zero, half = pos[zero_edge], pos[~zero_edge]
        if len(zero) < 2:
            e = np.zeros(0)
            return e, e, e, np.zeros(0, bool), e
        p = np.concatenate([recent[-RECENT:], zero[1:] - zero[:-1]])
        windows = p[np.arange(len(zero) - 1)[:, None] + np.arange(RECENT)]  # the RECENT before each
        mid = np.sort(windows, axis=1)[:, RECENT // 2 - 1: RECENT // 2 + 1]
        ref = (mid[:, 0] + mid[:, 1]) * 0.5  # their median
        return (*slots.pair_cycles(zero, half, ref), ref)

    def _emit(self, end: int, final: bool):
        """Measure the cycles that are ready. Returns (frames, call again?)."""
        lk = self._lock
        horizon = end - self._win.margin
        if self._refit_at is not None:
            if horizon < self._refit_at + HUM_REFIT_S * self.fs and not final:
                self._forget(end, self._refit_at)  # keep what follows the drop
                return Frames.empty(), False
            self._hum = self._refit_hum(self._refit_at)
            self._refit_at = None
        recent = np.concatenate([np.full(RECENT, lk.period), self._periods])[-RECENT:]
        f0, h, f1, ok, ref = self._cycles(self._edges, self._rising, lk.sign < 0, recent)
        # A cycle is measured once its window and its fault look-ahead are in.
        n = int(np.sum(f1 + PAD + lk.gap_run < horizon))
        if n == 0:
            self._forget(end, None)
            return Frames.empty(), False
        period = f1 - f0
        # A cycle torn short has lost samples: the clock jumped there, and
        # with it the phase of any mains hum, which is measured again on the
        # audio after the jump (HUM_REFIT_S) before the next frames.
        dropped = ~ok & _timeline_break(period, ref)
        # The first cycle's previous reference slot may lie before the stream.
        ok &= f0 - 2 * period / N_SLOTS - PAD >= self._start
        again = False
        if lk.coupling.hum_hz and dropped[:n].any():
            n = int(np.argmax(dropped[:n])) + 1
            self._refit_at = float(f1[n - 1])
            again = True
        f0, h, f1, ok, period, dropped = f0[:n], h[:n], f1[:n], ok[:n], period[:n], dropped[:n]
        # Every interval counts, torn or not, so that a real change of rate is
        # followed after a few cycles and the reference is the same however
        # the stream was cut.
        self._periods = np.concatenate([self._periods, period])[-RECENT:]
        clipped, torn = faults.cycle_faults(self._buf, self._start, self._clips,
                                            f0 - period / N_SLOTS, f1, 1 - lk.sync_col, lk.gap_run)
        usable = ok & ~torn  # a cycle torn by a filled gap is left out: a gap in seq
        first_prev = self._last is not None and self._last[2] == f0[0]
        prev_ok = np.concatenate([[first_prev], usable[:-1]])
        # The cycle after a drop is decoded, but how many cycles the drop
        # swallowed is unknown, so its seq is a guess: suspect.
        after_drop = np.concatenate([[self._after_drop], dropped[:-1]])
        self._after_drop = bool(dropped[-1])
        good = np.flatnonzero(usable)
        out = self._measure(f0[good], h[good], f1[good], prev_ok[good])
        out.clipped = clipped[good]
        out.suspect = after_drop[good]
        if len(good):
            # seq: whole cycles elapsed since the previous frame, lost ones included.
            p = period[good]
            if self._last is None:
                seq0 = int(np.floor(f0[good[0]] / p[0] + 0.25))
            else:
                gap = (f0[good[0]] - self._last[0]) / p[0]
                seq0 = self._last[1] + max(int(round(gap)), 1)
            fg = f0[good]
            steps = np.maximum(np.round((fg[1:] - fg[:-1]) / p[:-1]).astype(np.int64), 1)
            out.seq = seq0 + np.concatenate([[0], np.cumsum(steps)])
            prev_seq = self._last[1] if self._last is not None else -1
            self._lost += int(out.seq[-1] - prev_seq - len(out))
            self._last = (float(f0[good[-1]]), int(out.seq[-1]), float(f1[good[-1]]))
            self._frames += len(out)
            self._clipped += int(out.clipped.sum())
        self._locked = bool(ok[-1])
        self._forget(end, f1[n - 1])
        return out, again

    def _refit_hum(self, start: float) -> cpl.Coupling:
        """The hum's coefficients again, from the clean cycles in the
        HUM_REFIT_S of audio after `start` and before any further drop."""
        lk = self._lock
        recent = np.concatenate([np.full(RECENT, lk.period), self._periods])[-RECENT:]
        f0, h, f1, ok, ref = self._cycles(self._edges, self._rising, lk.sign < 0, recent)
        stop = start + HUM_REFIT_S * self.fs
        dropped = ~ok & _timeline_break(f1 - f0, ref) & (f0 >= start)
        if dropped.any():
            stop = min(stop, f0[np.argmax(dropped)])
        use = ok & (f0 >= start) & (f1 <= min(stop, self._start + len(self._buf) - PAD))
        if use.sum() < 8:
            return self._hum  # too little to measure: keep the old phase
        a, b = slots.hold_windows(f0[use], h[use], f1[use], (f1[use] - h[use]) / 8)
        mux = self._buf[:, 1 - lk.sync_col]
        est = cpl.estimate(mux, a[:, 1:].ravel() - self._start, b[:, 1:].ravel() - self._start,
                           self.fs, self._start / self.fs)
        return replace(est, corner_hz=lk.coupling.corner_hz)

    def _forget(self, end: int, next_f0) -> None:
        """Drop edges and samples no future cycle can use."""
        lk = self._lock
        longest = self.fs / CYCLE_HZ_RANGE[0] * 1.1
        # Edges before the next cycle's start are used up; with no cycle
        # measured, edges too old to start one are dropped.
        horizon = end - self._win.margin - 2 * longest if next_f0 is None else next_f0 - 1.0
        k = np.searchsorted(self._edges, horizon)
        self._edges, self._rising = self._edges[k:], self._rising[k:]
        oldest = self._edges[0] if len(self._edges) else end - self._win.margin
        slot = (self._periods[-1] if len(self._periods) else lk.period) / N_SLOTS
        self._drop_before(int(np.floor(min(oldest, self._scan) - 2 * slot)) - PAD - self._win.margin)

    def _levels(self, mux, t0, f0, h, f1, coupling):
        """Hold means (n, 17) of the reconstructed mux channel: the previous
        cycle's reference slot, then slots 0..15, and the windows' centres
        (absolute samples). mux[0] is absolute sample t0."""
        a, b = slots.hold_windows(f0, h, f1, (f1 - h) / 8)
        a, b = np.ceil(a).astype(np.int64), np.floor(b).astype(np.int64)
        base = a[:, 0] - PAD
        width = int((b[:, -1] - base).max()) + PAD
        mux = np.ascontiguousarray(mux)
        if len(mux) < width:
            mux = np.pad(mux, (0, width - len(mux)))
        rows = np.minimum(np.maximum(base - t0, 0), len(mux) - width)
        y = mux[rows[:, None] + np.arange(width)]  # (n, width): each cycle's samples
        off = (base - t0 - rows)[:, None]  # 0 unless the buffer is short (start-up)
        lv = cpl.window_means(y, a - base[:, None] + off, b - base[:, None] + off, self.fs, coupling)
        centre = 0.5 * (a + b - 1)
        lv += cpl.hum_means(coupling, (a - 0.5) / self.fs, (b - 0.5) / self.fs)
        lv += coupling.ramp_per_s * (centre - base[:, None]) / self.fs
        return lv, centre

    def _measure(self, f0, h, f1, prev_ok) -> Frames:
        lk = self._lock
        n = len(f0)
        if n == 0:
            return Frames.empty()
        lv, c = self._levels(self._buf[:, 1 - lk.sync_col], self._start, f0, h, f1, self._hum)
        # The reference, interpolated in time between the previous cycle's and
        # this cycle's reference slot: this removes any slow drift exactly to
        # first order (the previous one is unusable after a break).
        ref_prev, ref = lv[:, 0], lv[:, 1 + REF_SLOT]
        w = (c[:, 1:1 + N_VALUES] - c[:, [0]]) / (c[:, [1 + REF_SLOT]] - c[:, [0]])
        ref_prev = np.where(prev_ok, ref_prev, ref)
        ref_at = ref_prev[:, None] + (ref - ref_prev)[:, None] * w
        values = lk.sign * (lv[:, 1:1 + N_VALUES] - ref_at)
        return Frames(seq=np.zeros(n, np.int64), time_s=f0 / self.fs, values=values,
                      locked=np.ones(n, bool), clipped=np.zeros(n, bool), suspect=np.zeros(n, bool))


def _timeline_break(interval: np.ndarray, period: np.ndarray) -> np.ndarray:
    """Intervals between slot-0 edges that samples were dropped from.

    A gap the recorder filled, or a lost sync, keeps the time line: the
    interval is a whole number k of periods, give or take the rate's drift
    over them (0.5 %/s at most, SIGNAL.md: about 4e-5 k^2 of a period at
    60 Hz). A single torn period, or a fraction left over, means samples
    are missing."""
    k = np.maximum(np.round(interval / period), 1)
    off = np.abs(interval / period - k)
    return (k == 1) | (off > slots.PERIOD_TOL + 4e-5 * k ** 2)


def _longest_run(mask: np.ndarray) -> slice:
    """The longest stretch of consecutive True values."""
    if not mask.any():
        return slice(0, 0)
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    k = int(np.argmax(stops - starts))
    return slice(int(starts[k]), int(stops[k]))


def decode(x: np.ndarray, settings: DecoderSettings) -> Frames:
    """Decode a whole recording held in memory: feed + flush."""
    d = StreamDecoder(settings)
    return Frames.concat([d.feed(x), d.flush()])
