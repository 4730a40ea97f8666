"""Streaming line-in decoder: stereo samples in, one frame per cycle out (SIGNAL.md).

    d = StreamDecoder(DecoderSettings(sample_rate_hz=48000))
    frames = Frames.concat([d.feed(block) for block in blocks] + [d.flush()])

Batch decoding is the same code: `decode(x, settings)` is `feed(x)` + `flush()`,
and any split of the input gives identical frames, because every decision is
taken on windows fixed in absolute sample positions:

1. Acquire: the first `analysis_s` of audio decide which channel is the sync,
   the sync edges' settling, the AC-coupling corner and the hum (sync.py,
   coupling.py). Without a sync the next window is tried.
2. Track: sync edges are found as threshold crossings; consecutive slot-0
   edges with one half-cycle edge between them make a cycle (slots.py).
   Until the polarity is settled, cycles are tracked under both hypotheses
   (slot 0 at falling edges: as recorded; at rising edges: inverted), each
   a `_Track` of its own over the same edges.
3. Measure: each cycle's samples, from the previous cycle's reference slot to
   its own end, are integrated locally to undo the coupling; each slot's hold
   mean minus the reference (interpolated in time between the previous and
   this cycle's reference slot) is the value.
4. Settle the polarity (polarity.py): both tracks' frames are weighed in
   blocks of `polarity.BLOCK_S` frame time. Streaming, the prior's frames are
   let out flagged `polarity_uncertain` until a block settles it; offline,
   frames are held until the evidence is overwhelming or the stream ends.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from . import coupling as cpl
from . import faults, polarity, samples, slots, sync
from .calibration import RangeCalibration
from .frames import Frames
from .layout import CYCLE_HZ_RANGE, N_SLOTS, N_VALUES, REF_SLOT, SYNC_HIGH_FIRST_SLOT
from .runs import longest_run
from .stretches import stretches

RECENT = 8  # periods remembered for the torn-cycle test
SLOTS_PER_HALF = SYNC_HIGH_FIRST_SLOT  # slots between a slot-0 edge and the half-cycle edge
HUM_REFIT_S = 1.0  # audio after a drop used to measure the hum's new phase
PAD = 3  # samples around a cycle's window for fractional indexing
STORE_SPARE = 4  # the buffer's memory is allocated 1/4 larger than needed: blocks vary a little
# Streaming holds the first frames for this many blocks of evidence (3 s:
# what acquisition used to look at) and settles the polarity as soon as the
# evidence is certain after them; frames of later undecided blocks go out
# flagged. Offline waits for the whole recording unless the evidence is
# overwhelming, or certain the same way for OFFLINE_STEADY_BLOCKS blocks in
# a row (10 s: a moving board's reference evidence alone stays near a margin
# of 2, and tracking both hypotheses to the end would double the cost).
STREAM_MIN_BLOCKS = 3
OFFLINE_EARLY_MARGIN = 20.0
OFFLINE_STEADY_BLOCKS = 10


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
    # Polarity evidence: the board's range calibration (|f| = 1 g at rest),
    # the polarity assumed while nothing tells (a calibration file's memory of
    # its recorder), and whether frames may be held to the end of the stream
    # to decide on all of it (files) rather than let out flagged (live).
    calibration: RangeCalibration | None = field(default=None, compare=False)
    prior_inverted: bool = False
    offline: bool = False


@dataclass(frozen=True)
class DecoderStatus:
    state: str  # "acquiring", "locked", "searching" (lost sync), "no_sync"
    locked: bool
    sync_channel: int | None
    inverted: bool | None  # the polarity in force (the prior while uncertain)
    polarity_certain: bool
    polarity_margin: float | None  # cost of the other polarity over this one's (polarity.py)
    polarity_evidence: str  # the margin and each kind of evidence's ratio, for the record
    polarity_reversals: int  # times the frames let out switched polarity (streaming, uncertain first)
    sync_margin: float | None  # the other channel's sync score over the chosen one's (inf: no sync there)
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
    threshold: float  # sync crossing level (recording units, before sign)
    min_step: float
    tau: float  # sync edges' settling time constant, samples
    coupling: cpl.Coupling
    period: float  # samples, at the start of the acquisition window
    sync_corner_hz: float
    sync_margin: float
    gap_run: int  # identical samples in a row that make a filled gap


@dataclass(frozen=True)
class _Cycles:
    """Candidate cycles between consecutive slot-0 edges (absolute samples)."""

    f0: np.ndarray  # slot-0 edge
    half: np.ndarray  # the half-cycle edge between (slot 8)
    f1: np.ndarray  # the next slot-0 edge
    ok: np.ndarray  # one clean cycle (slots.pair_cycles)
    ref: np.ndarray  # median of the RECENT periods before each

    def __len__(self) -> int:
        return len(self.f0)

    def __getitem__(self, index) -> "_Cycles":
        return _Cycles(self.f0[index], self.half[index], self.f1[index], self.ok[index], self.ref[index])


@dataclass(frozen=True)
class _LastCycle:
    """The cycle of the last frame a track let out."""

    f0: float
    seq: int
    f1: float


@dataclass
class _Input:
    """Audio in: blocks waiting to be merged, the buffer still needed, clipping."""

    pending: list = field(default_factory=list)
    n_pending: int = 0
    # The buffer channel by channel (2, n): every pass over one channel (sync
    # crossings, filled gaps, hold means) then reads contiguous memory, which
    # numpy compares and copies several times faster than a strided column.
    chan: np.ndarray = field(default_factory=lambda: np.zeros((2, 0), np.float32))
    # The memory `chan` lives in, kept from call to call: fresh megabytes
    # every block cost more in page faults than the copying into them.
    store: np.ndarray = field(default_factory=lambda: np.zeros((2, 0), np.float32))
    start: int = 0  # absolute index of buf[0]
    clips: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # absolute positions
    peak: float = 0.0
    n_in: int = 0

    @property
    def buf(self) -> np.ndarray:
        """The buffer as (n, 2) samples (a view)."""
        return self.chan.T


@dataclass
class _Acquisition:
    tried_to: int = 0  # acquisition windows before this index had no sync


@dataclass
class _Edges:
    pos: np.ndarray = field(default_factory=lambda: np.zeros(0))  # pending edges, absolute samples
    rising: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    scan: int = 0  # crossings before this absolute index have been measured


@dataclass
class _HumState:
    """The coupling in force on one track: the hum's phase resets at a drop."""

    coupling: cpl.Coupling
    refit_at: float | None = None  # a drop was seen here: measure the hum again from here


@dataclass
class _Track:
    """Cycles followed under one polarity hypothesis."""

    sign: float  # +1 as recorded, -1 inverted
    hum: _HumState
    from_pos: float = -np.inf  # edges before this are used up for this track
    measured_to: float = -np.inf  # every later frame starts after this sample
    periods: np.ndarray = field(default_factory=lambda: np.zeros(0))  # recent intervals (samples)
    last: _LastCycle | None = None
    after_drop: bool = False
    locked: bool = False
    lost: int = 0
    clipped: int = 0
    held: list = field(default_factory=list)  # frames measured, not yet let out (parts)
    fresh: Frames = field(default_factory=Frames.empty)  # frames not yet weighed as evidence


@dataclass
class _PolarityState:
    evidence: polarity.Evidence
    verdict: polarity.Verdict | None = None
    settled: bool = False  # one track left
    certain: bool = False
    block: int = 0  # the next block to weigh: frame times from block * BLOCK_S
    weighed: int = 0  # blocks with frames weighed so far
    steady: int = 0  # blocks in a row whose verdict was certain the same way
    first_certain: polarity.Verdict | None = None  # the first certain verdict after the held blocks
    let_out_to: float = -np.inf  # frames before this time (s) were let out (or dropped)
    let_out_sign: float | None = None  # the hypothesis of the frames let out so far
    reversals: int = 0
    last_seq: int = -1 << 62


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
        self._in = _Input()
        self._acq = _Acquisition()
        self._edges = _Edges()
        self._lock: _Lock | None = None
        self._tracks: list[_Track] = []
        self._pol = _PolarityState(polarity.Evidence(settings.calibration, settings.prior_inverted))
        self._frames = 0

    # -- public ---------------------------------------------------------------
    def feed(self, block: np.ndarray) -> Frames:
        """Decode what `block` completes. Float blocks are full scale ±1;
        integer PCM (int16, int32) is scaled to that on the way in. Blocks
        shorter than `batch_s` are held until that much audio is pending."""
        block = np.asarray(block)
        if block.ndim != 2 or block.shape[1] != 2:
            raise ValueError(f"block must have shape (n, 2), not {block.shape}")
        inp = self._in
        inp.pending.append(block)
        inp.n_pending += len(block)
        inp.n_in += len(block)
        if inp.n_pending < self._batch:
            return Frames.empty()
        if self._lock is None:
            # Acquiring: nothing can come out before the window is complete,
            # and merging every block into a growing buffer would copy it
            # again and again.
            have = inp.start + len(inp.buf) + inp.n_pending
            if have < self._acq.tried_to + self._analysis:
                return Frames.empty()
        self._take_pending()
        return self._run(final=False)

    def _take_pending(self) -> None:
        inp = self._in
        n = len(inp.buf)
        need = n + inp.n_pending
        if not need <= inp.store.shape[1] <= 2 * need + need // STORE_SPARE:
            # Too small, or far too large: after the acquisition window, the
            # device's buffer holds one period and a cycle, not 3 s.
            inp.store = np.empty((2, need + need // STORE_SPARE), np.float32)
        chan = inp.store[:, :need]
        chan[:, :n] = inp.chan  # the part still needed, to the front (numpy copes with the overlap)
        for block in inp.pending:
            new = chan[:, n: n + len(block)]
            if not len(block):
                continue
            samples.split_channels(block, new)
            if block.dtype.kind == "i":  # the peak from the integers (fewer bytes), scaled the same way
                scale = 1.0 / (1 << (8 * block.dtype.itemsize - 1))
                peak = float(np.float32(max(int(block.max()), -int(block.min())) * scale))
            else:
                peak = max(float(new.max()), -float(new.min()))
            inp.peak = max(inp.peak, peak)
            if peak >= faults.CLIP_LEVEL:
                inp.clips = np.concatenate([inp.clips, faults.clip_positions(new.T, inp.start + n)])
            n += len(block)
        inp.chan = chan
        inp.pending, inp.n_pending = [], 0

    def feed_gap(self, n_samples: int) -> Frames:
        """`n_samples` known lost (a recorder overrun): decoded as silence,
        which no frame spans and which `seq` counts through."""
        return self.feed(np.zeros((int(n_samples), 2), np.float32))

    def flush(self) -> Frames:
        self._take_pending()
        out = self._run(final=True)
        for tr in self._tracks:
            tr.locked = False
        return out

    def status(self) -> DecoderStatus:
        lk, pol = self._lock, self._pol
        tr = self._shown_track()
        periods = tr.periods if tr is not None else np.zeros(0)
        period = np.median(periods) if len(periods) else (lk.period if lk else None)
        if lk is None:
            state = "no_sync" if self._acq.tried_to > 0 else "acquiring"
        else:
            state = "locked" if tr.locked else "searching"
        v = pol.verdict
        return DecoderStatus(
            state=state, locked=lk is not None and tr.locked,
            sync_channel=lk.sync_col if lk else None,
            inverted=(tr.sign < 0) if tr is not None else None,
            polarity_certain=pol.certain,
            polarity_margin=v.margin if v is not None else None,
            polarity_evidence=("told" if self.settings.inverted is not None
                               else v.describe() if v is not None else ""),
            polarity_reversals=pol.reversals,
            sync_margin=lk.sync_margin if lk else None,
            corner_hz=lk.coupling.corner_hz if lk else None,
            sync_corner_hz=lk.sync_corner_hz if lk else None,
            hum_hz=lk.coupling.hum_hz if lk else (),
            cycle_hz=self.fs / period if period else None,
            frames=self._frames, cycles_lost=tr.lost if tr else 0,
            clipped_cycles=tr.clipped if tr else 0,
            samples_in=self._in.n_in, peak=self._in.peak)

    def _shown_track(self) -> _Track | None:
        """The track whose frames are let out: the only one, or the prior's."""
        if not self._tracks:
            return None
        if len(self._tracks) == 1:
            return self._tracks[0]
        return self._track_of(-1.0 if self.settings.prior_inverted else 1.0)

    def _track_of(self, sign: float) -> _Track:
        return next(tr for tr in self._tracks if tr.sign == sign)

    # -- acquisition ----------------------------------------------------------
    def _run(self, final: bool) -> Frames:
        inp, acq = self._in, self._acq
        while self._lock is None:
            have = inp.start + len(inp.buf) - acq.tried_to
            if have < self._analysis and not final:
                return Frames.empty()
            lo = acq.tried_to - inp.start
            window = inp.buf[lo: lo + self._analysis]
            if len(window) == 0:
                return Frames.empty()
            self._lock = self._measure_lock(window, acq.tried_to)
            if self._lock is None:
                acq.tried_to += len(window)
                self._drop_before(acq.tried_to)
                self._edges.scan = acq.tried_to
        if not self._tracks:
            self._start_tracks()
        return self._settle(self._track(final), final)

    def _start_tracks(self) -> None:
        told = self.settings.inverted
        signs = polarity.SIGNS if told is None else ((-1.0 if told else 1.0),)
        self._tracks = [_Track(sign=s, hum=_HumState(self._lock.coupling)) for s in signs]
        if told is not None:
            self._pol.settled = self._pol.certain = True

    def _measure_lock(self, x: np.ndarray, t0: int) -> _Lock | None:
        """Everything but the polarity, from x (first sample absolute t0)."""
        s = self.settings
        if len(x) < 16 * self._win.margin:
            return None
        x = x.astype(np.float64)
        scores = [sync.sync_score(x[:, c], self.fs) for c in (0, 1)]
        if s.sync_channel is None:
            col = int(np.argmin(scores))
            if not np.isfinite(scores[col]):
                return None
        else:
            col = s.sync_channel
        with np.errstate(divide="ignore", invalid="ignore"):
            sync_margin = float(np.divide(scores[1 - col], scores[col]))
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
        cy = _cycles(pos, rising, False, np.full(RECENT, period))
        ok = cy.ok
        if len(ok):
            clips = faults.clip_positions(x, t0)
            clipped, gap = faults.cycle_faults(x, t0, clips, cy.f0 - period / N_SLOTS, cy.f1, 1 - col,
                                               faults.gap_run(period / N_SLOTS))
            ok = ok & ~clipped & ~gap
        # Measure on the longest unbroken run of clean cycles: a drop makes
        # the hum's phase jump, a gap or clipping spoils the flatness fit.
        run = longest_run(ok)
        if run.stop - run.start < 4:
            return None
        cy = cy[run]
        a, b = slots.hold_windows(cy.f0, cy.half, cy.f1, (cy.f1 - cy.half) / SLOTS_PER_HALF)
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
        return _Lock(sync_col=col, threshold=thr, min_step=min_step, tau=tau, coupling=coupling,
                     period=first_period, sync_corner_hz=sync_corner, sync_margin=sync_margin,
                     gap_run=faults.gap_run(period / N_SLOTS))

    # -- polarity ---------------------------------------------------------------
    def _settle(self, new: list, final: bool) -> Frames:
        """Frames to let out, given what each track measured this call (`new`,
        one list of parts per track): weigh whole blocks while the polarity is open."""
        pol = self._pol
        if pol.settled:
            return self._let_out(Frames.concat(new[0]), certain=True)
        for tr, parts in zip(self._tracks, new):
            tr.held.extend(parts)
            tr.fresh = Frames.concat([tr.fresh, *parts])
        off = self.settings.offline
        while True:
            firsts = [tr.fresh.time_s[0] for tr in self._tracks if len(tr.fresh)]
            if firsts:  # blocks without frames are skipped
                pol.block = max(pol.block, int(np.floor(min(firsts) / polarity.BLOCK_S)))
            t0 = pol.block * polarity.BLOCK_S
            t1 = t0 + polarity.BLOCK_S
            complete = all(tr.measured_to >= t1 * self.fs for tr in self._tracks)
            if not firsts or not (complete or final):
                break
            for tr in self._tracks:
                k = int(np.searchsorted(tr.fresh.time_s, t1))
                blk, tr.fresh = tr.fresh[:k], tr.fresh[k:]
                blk = blk[blk.good]
                pol.evidence.add(tr.sign, blk.time_s, blk.values)
            pol.block += 1
            pol.weighed += 1
            last, pol.verdict = pol.verdict, pol.evidence.verdict()
            v = pol.verdict
            if v.certain and pol.first_certain is None and pol.weighed >= STREAM_MIN_BLOCKS:
                pol.first_certain = v
            same = v.certain and last is not None and last.certain and last.inverted == v.inverted
            pol.steady = pol.steady + 1 if same else int(v.certain)
            if off:
                early = v.margin >= OFFLINE_EARLY_MARGIN or pol.steady >= OFFLINE_STEADY_BLOCKS
            else:
                early = pol.weighed >= STREAM_MIN_BLOCKS
            if v.certain and early:
                return self._decide(-1.0 if v.inverted else 1.0, certain=True, since=t0)
        if final:
            v, first = pol.verdict, pol.first_certain
            if v is not None and v.certain:
                return self._decide(-1.0 if v.inverted else 1.0, certain=True)
            if v is not None and first is not None and v.leans_inverted == first.inverted:
                # Certain on part of the recording, and the whole of it leans the
                # same way (a moving board's reference evidence hovers near a
                # margin of 1.5-2): what streaming would have decided.
                return self._decide(-1.0 if first.inverted else 1.0, certain=True)
            return self._decide(-1.0 if self.settings.prior_inverted else 1.0, certain=False)
        if off or pol.weighed < STREAM_MIN_BLOCKS:
            return Frames.empty()
        # Streaming: the prior's frames of the weighed blocks go out, flagged.
        cut = pol.block * polarity.BLOCK_S
        out = Frames.empty()
        for tr in self._tracks:
            fr = Frames.concat(tr.held)
            k = int(np.searchsorted(fr.time_s, cut))
            tr.held = [fr[k:]]
            if tr is self._shown_track():
                out = fr[:k]
        return self._let_out(out, certain=False)

    def _decide(self, sign: float, certain: bool, since: float | None = None) -> Frames:
        """Keep one track; its held frames go out (those after what went out
        already). Streaming, the prior's frames before `since` (the deciding
        block) go out first, flagged, as they would have had the audio come
        in smaller blocks."""
        pol = self._pol
        first = Frames.empty()
        if since is not None and not self.settings.offline and pol.weighed - 1 >= STREAM_MIN_BLOCKS:
            fr = Frames.concat(self._shown_track().held)
            first = self._let_out(fr[:int(np.searchsorted(fr.time_s, since))], certain=False)
        tr = self._track_of(sign)
        self._tracks = [tr]
        pol.settled, pol.certain = True, certain
        fr = Frames.concat(tr.held)
        tr.held = []
        if np.isfinite(pol.let_out_to):
            # After the prior's flagged frames, the kept track's start at the
            # deciding block (its earlier ones were weighed and dropped).
            fr = fr[fr.time_s >= max(pol.let_out_to, since if since is not None else -np.inf)]
        return Frames.concat([first, self._let_out(fr, certain=certain, sign=sign)])

    def _let_out(self, fr: Frames, certain: bool, sign: float | None = None) -> Frames:
        pol = self._pol
        if not len(fr):
            return fr
        sign = self._tracks[0].sign if sign is None and len(self._tracks) == 1 else sign
        if sign is None:
            sign = self._shown_track().sign
        if pol.let_out_sign is not None and sign != pol.let_out_sign:
            pol.reversals += 1
            fr = fr[fr.seq > pol.last_seq]  # half a cycle on: the seam's cycle may repeat
        pol.let_out_sign = sign
        if not certain:
            fr.polarity_uncertain = np.ones(len(fr), bool)
        pol.let_out_to = float(fr.time_s[-1]) + 1e-9 if len(fr) else pol.let_out_to
        pol.last_seq = int(fr.seq[-1]) if len(fr) else pol.last_seq
        self._frames += len(fr)
        return fr

    # -- tracking ---------------------------------------------------------------
    def _drop_before(self, index: int) -> None:
        inp = self._in
        cut = min(max(index - inp.start, 0), len(inp.buf))
        if cut:
            inp.chan = inp.chan[:, cut:]
            inp.start += cut
            if len(inp.clips):
                inp.clips = inp.clips[inp.clips >= inp.start]

    def _track(self, final: bool) -> list:
        """Find the new sync edges and measure every track's ready cycles;
        returns each track's frames (a list of parts per track)."""
        lk, inp, ed = self._lock, self._in, self._edges
        end = inp.start + len(inp.buf)
        lo = max(ed.scan - self._win.margin - inp.start, 0)
        y = inp.buf[lo:, lk.sync_col]
        first = ed.scan - (inp.start + lo)
        pos, rising = sync.find_edges(y, lk.threshold, lk.min_step, self._win, lk.tau, first,
                                      offset=inp.start + lo)
        if len(ed.pos) and len(pos):
            keep = pos > ed.pos[-1] + self._win.margin
            pos, rising = pos[keep], rising[keep]
        ed.pos = np.concatenate([ed.pos, pos])
        ed.rising = np.concatenate([ed.rising, rising])
        ed.scan = max(end - self._win.margin, ed.scan)
        out = []
        for tr in self._tracks:
            parts = []
            while True:  # one hum segment per pass (see _emit)
                frames, more = self._emit(tr, end, final)
                parts.append(frames)
                if not more:
                    break
            out.append(parts)
        self._forget(end)
        return out

    def _track_cycles(self, tr: _Track) -> _Cycles:
        lk, ed = self._lock, self._edges
        k = int(np.searchsorted(ed.pos, tr.from_pos))
        recent = np.concatenate([np.full(RECENT, lk.period), tr.periods])[-RECENT:]
        return _cycles(ed.pos[k:], ed.rising[k:], tr.sign < 0, recent)

    def _emit(self, tr: _Track, end: int, final: bool):
        """Measure the track's cycles that are ready. Returns (frames, call again?)."""
        lk, inp = self._lock, self._in
        horizon = end - self._win.margin
        if tr.hum.refit_at is not None:
            if horizon < tr.hum.refit_at + HUM_REFIT_S * self.fs and not final:
                self._used_up(tr, tr.hum.refit_at - 1.0)  # keep what follows the drop
                return Frames.empty(), False
            tr.hum = _HumState(self._refit_hum(tr, tr.hum.refit_at))
        cy = self._track_cycles(tr)
        # A cycle is measured once its window and its fault look-ahead are in.
        n = int(np.sum(cy.f1 + PAD + lk.gap_run < horizon))
        if n == 0:
            longest = self.fs / CYCLE_HZ_RANGE[0] * 1.1
            # With no cycle measured, edges too old to start one are used up.
            self._used_up(tr, max(tr.from_pos, horizon - 2 * longest))
            return Frames.empty(), False
        period = cy.f1 - cy.f0
        # A cycle torn short has lost samples: the clock jumped there, and
        # with it the phase of any mains hum, which is measured again on the
        # audio after the jump (HUM_REFIT_S) before the next frames.
        dropped = ~cy.ok & _timeline_break(period, cy.ref)
        # The first cycle's previous reference slot may lie before the stream.
        ok = cy.ok & (cy.f0 - 2 * period / N_SLOTS - PAD >= inp.start)
        again = False
        if lk.coupling.hum_hz and dropped[:n].any():
            n = int(np.argmax(dropped[:n])) + 1
            tr.hum = _HumState(tr.hum.coupling, refit_at=float(cy.f1[n - 1]))
            again = True
        cy, ok, period, dropped = cy[:n], ok[:n], period[:n], dropped[:n]
        # Every interval counts, torn or not, so that a real change of rate is
        # followed after a few cycles and the reference is the same however
        # the stream was cut.
        tr.periods = np.concatenate([tr.periods, period])[-RECENT:]
        clipped, torn = faults.cycle_faults(inp.buf, inp.start, inp.clips,
                                            cy.f0 - period / N_SLOTS, cy.f1, 1 - lk.sync_col, lk.gap_run)
        usable = ok & ~torn  # a cycle torn by a filled gap is left out: a gap in seq
        first_prev = tr.last is not None and tr.last.f1 == cy.f0[0]
        prev_ok = np.concatenate([[first_prev], usable[:-1]])
        # The cycle after a drop is decoded, but how many cycles the drop
        # swallowed is unknown, so its seq is a guess: suspect.
        after_drop = np.concatenate([[tr.after_drop], dropped[:-1]])
        tr.after_drop = bool(dropped[-1])
        good = np.flatnonzero(usable)
        out = self._measure(tr, cy[good], prev_ok[good])
        out.clipped = clipped[good]
        out.suspect = after_drop[good]
        if len(good):
            out.seq = self._number(tr, cy.f0[good], period[good])
            prev_seq = tr.last.seq if tr.last is not None else -1
            tr.lost += int(out.seq[-1] - prev_seq - len(out))
            tr.last = _LastCycle(float(cy.f0[good[-1]]), int(out.seq[-1]), float(cy.f1[good[-1]]))
            tr.clipped += int(out.clipped.sum())
        tr.locked = bool(ok[-1])
        self._used_up(tr, cy.f1[n - 1] - 1.0)
        return out, again

    def _number(self, tr: _Track, f0: np.ndarray, period: np.ndarray) -> np.ndarray:
        """seq: whole cycles elapsed since the track's previous frame, lost ones included."""
        if tr.last is None:
            seq0 = int(np.floor(f0[0] / period[0] + 0.25))
        else:
            seq0 = tr.last.seq + max(int(round((f0[0] - tr.last.f0) / period[0])), 1)
        steps = np.maximum(np.round((f0[1:] - f0[:-1]) / period[:-1]).astype(np.int64), 1)
        return seq0 + np.concatenate([[0], np.cumsum(steps)])

    @staticmethod
    def _used_up(tr: _Track, pos: float) -> None:
        """Edges before `pos` are used up for this track; its later frames start after it."""
        tr.from_pos = pos
        tr.measured_to = max(tr.measured_to, pos)

    def _refit_hum(self, tr: _Track, start: float) -> cpl.Coupling:
        """The hum's coefficients again, from the clean cycles in the
        HUM_REFIT_S of audio after `start` and before any further drop."""
        lk, inp = self._lock, self._in
        cy = self._track_cycles(tr)
        f0, h, f1 = cy.f0, cy.half, cy.f1
        stop = start + HUM_REFIT_S * self.fs
        dropped = ~cy.ok & _timeline_break(f1 - f0, cy.ref) & (f0 >= start)
        if dropped.any():
            stop = min(stop, f0[np.argmax(dropped)])
        use = cy.ok & (f0 >= start) & (f1 <= min(stop, inp.start + len(inp.buf) - PAD))
        if use.sum() < 8:
            return tr.hum.coupling  # too little to measure: keep the old phase
        a, b = slots.hold_windows(f0[use], h[use], f1[use], (f1[use] - h[use]) / SLOTS_PER_HALF)
        # Measured from a origin fixed on the stream (the first window), not
        # the buffer's start, which depends on how far the other track got.
        lo = int(np.floor(a[:, 1:].min())) - PAD
        mux = inp.buf[lo - inp.start:, 1 - lk.sync_col]
        est = cpl.estimate(mux, a[:, 1:].ravel() - lo, b[:, 1:].ravel() - lo, self.fs, lo / self.fs)
        return replace(est, corner_hz=lk.coupling.corner_hz)

    def _forget(self, end: int) -> None:
        """Drop edges and samples no track's future cycle can use."""
        lk, ed = self._lock, self._edges
        k = np.searchsorted(ed.pos, min(tr.from_pos for tr in self._tracks))
        ed.pos, ed.rising = ed.pos[k:], ed.rising[k:]
        oldest = ed.pos[0] if len(ed.pos) else end - self._win.margin
        slot = max((tr.periods[-1] if len(tr.periods) else lk.period) for tr in self._tracks) / N_SLOTS
        self._drop_before(int(np.floor(min(oldest, ed.scan) - 2 * slot)) - PAD - self._win.margin)

    def _levels(self, mux, t0, cy: _Cycles, coupling):
        """Hold means (n, 17) of the reconstructed mux channel: the previous
        cycle's reference slot, then slots 0..15, and the windows' centres
        (absolute samples). mux[0] is absolute sample t0."""
        a, b = slots.hold_windows(cy.f0, cy.half, cy.f1, (cy.f1 - cy.half) / SLOTS_PER_HALF)
        a, b = np.ceil(a).astype(np.int64), np.floor(b).astype(np.int64)
        base = a[:, 0] - PAD
        width = int((b[:, -1] - base).max()) + PAD
        if len(mux) < width:
            mux = np.pad(mux, (0, width - len(mux)))
        rows = np.minimum(np.maximum(base - t0, 0), len(mux) - width)
        y = stretches(mux, rows, width)  # (n, width): each cycle's samples
        off = (base - t0 - rows)[:, None]  # 0 unless the buffer is short (start-up)
        lv = cpl.window_means(y, a - base[:, None] + off, b - base[:, None] + off, self.fs, coupling)
        centre = 0.5 * (a + b - 1)
        lv += cpl.hum_means(coupling, a, b, self.fs)
        lv += coupling.ramp_per_s * (centre - base[:, None]) / self.fs
        return lv, centre

    def _measure(self, tr: _Track, cy: _Cycles, prev_ok) -> Frames:
        lk, inp = self._lock, self._in
        n = len(cy)
        if n == 0:
            return Frames.empty()
        lv, c = self._levels(inp.buf[:, 1 - lk.sync_col], inp.start, cy, tr.hum.coupling)
        # The reference, interpolated in time between the previous cycle's and
        # this cycle's reference slot: this removes any slow drift exactly to
        # first order (the previous one is unusable after a break).
        ref_prev, ref = lv[:, 0], lv[:, 1 + REF_SLOT]
        w = (c[:, 1:1 + N_VALUES] - c[:, [0]]) / (c[:, [1 + REF_SLOT]] - c[:, [0]])
        ref_prev = np.where(prev_ok, ref_prev, ref)
        ref_at = ref_prev[:, None] + (ref - ref_prev)[:, None] * w
        values = tr.sign * (lv[:, 1:1 + N_VALUES] - ref_at)
        return Frames(seq=np.zeros(n, np.int64), time_s=cy.f0 / self.fs, values=values,
                      locked=np.ones(n, bool), clipped=np.zeros(n, bool), suspect=np.zeros(n, bool))


def _cycles(pos, rising, inverted, recent) -> _Cycles:
    """Candidate cycles between consecutive slot-0 edges (see slots.pair_cycles)."""
    zero_edge = rising == inverted
    zero, half = pos[zero_edge], pos[~zero_edge]
    if len(zero) < 2:
        e = np.zeros(0)
        return _Cycles(e, e, e, np.zeros(0, bool), e)
    p = np.concatenate([recent[-RECENT:], zero[1:] - zero[:-1]])
    windows = p[np.arange(len(zero) - 1)[:, None] + np.arange(RECENT)]  # the RECENT before each
    mid = np.sort(windows, axis=1)[:, RECENT // 2 - 1: RECENT // 2 + 1]
    ref = (mid[:, 0] + mid[:, 1]) * 0.5  # their median
    return _Cycles(*slots.pair_cycles(zero, half, ref), ref)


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


def decode(x: np.ndarray, settings: DecoderSettings) -> Frames:
    """Decode a whole recording held in memory: feed + flush."""
    d = StreamDecoder(settings)
    return Frames.concat([d.feed(x), d.flush()])
