"""On-device decoding: captured periods -> frames on the configured outputs.

The daemon's only way into `processing.core`, and imported only when `decode.enabled`
is true (a test proves recording alone loads none of it).

Per frame, causally, as `mocap orient --session S --dynamic none` computes it:
range calibration -> sensor-frame force f (g) -> limb frame with the session's
mountings -> tilt (direction and quaternion) and |f| - 1 g as the dynamic
part. Without a session file the frames carry the raw values instead (the
hello says which). A whole-take method (zero-phase dynamic compensation,
smoothing) cannot run live; the desktop re-derives those from the segments.

Runs in its own thread with a bounded queue: if decoding ever falls behind,
periods are dropped from decoding only (never from the recording), and the
decoder is told they are a gap, so `seq` still counts cycles.

The outputs are live. A frame that is ready later than the latency bound
(one period, or `decode.batch_s`, plus one cycle) after its cycle ended is
not sent, unless `decode.send_late_frames` is set. Age is wall-clock time:
the audio still in the decoder plus the time since the newest period arrived.
Such frames come from the audio held while the decoder acquires lock at the
start (3 s or more), or from periods that waited in the queue because decoding
fell behind. A burst of old frames would only delay the current ones, and a
115200-baud line needs seconds to drain it. The segments keep all of it.
"""
from __future__ import annotations

import hashlib
import logging
import os
import queue
import threading
import time
from dataclasses import dataclass

import numpy as np

from processing.core.decoder import DecoderSettings, DecoderStatus, StreamDecoder
from processing.core.frames import Frames
from processing.core.layout import CYCLE_HZ_RANGE
from processing.core.orientation import limb_force, tilt
from processing.core.poses import PoseError, calibrate_poses, find_poses
from processing.core.samples import to_float32
from processing.core.wire import (CLIPPED, LOCKED, POLARITY_UNCERTAIN, SUSPECT, UNCALIBRATED,
                                  FrameEncoder, Hello)

from processing.core import calibfile as calfile
from processing.core.calibfile import CalibrationFileError, DecodeTable

from . import __version__
from .capture import Granted
from .config import Config
from .errors import ConfigError
from .formats import FORMATS, WAVE_FLOAT
from .sinks import Outputs
from .writer_state import DecodeState

log = logging.getLogger("recorderd.live")

QUEUE_S = 2.0  # audio the decoder may fall behind by before periods are skipped (decode only)
POSE_WINDOW_S = 60.0  # after a calibrate request, poses A then B must be held within this long
POSE_TRY_S = 1.0  # how often the buffered frames are searched for the two poses
RATE_WINDOW_S = 5.0  # decoded-frame rate in the status, over this many seconds
# No locked frame out of this much decoded audio (beyond the decoder's own latency: a period, or
# batch_s) is no sync: the jack out, the board off. The decoder's own state keeps its last
# lock through silence, since nothing in it contradicts the lock.
SYNC_LOST_S = 1.0
STATUS_REFRESH_S = 0.5  # the decoder's status is read at least this often (while it acquires)


@dataclass(frozen=True)
class LiveStatus:
    locked: bool | None  # None while the decoder is still acquiring
    decoded_hz: float
    frames_sent: int
    periods_skipped: int
    payload: str  # "directions" or "raw"
    calibration: str


@dataclass(frozen=True)
class Calibration:
    range: object | None  # processing.core.calibration.RangeCalibration
    mountings: np.ndarray | None  # (5, 3, 3), limb -> sensor
    identity: str  # short hash of the files, "" if none
    decode: DecodeTable = DecodeTable()  # the last file's [decode] table: settings, what it showed

    @property
    def payload(self) -> str:
        return "directions" if self.range is not None and self.mountings is not None else "raw"


def device_session_path(cfg: Config) -> str:
    """Where a calibration made on the device is stored (and found again after a restart)."""
    return os.path.join(cfg.daemon.state_dir, "pose.toml")


def _read_calibration_file(path: str) -> dict:
    """A calibration file's document (the format is processing.core.calibfile's)."""
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError as e:
        raise CalibrationFileError(f"{path}: cannot open ({e.strerror})") from None
    return calfile.loads(path, raw)


def load_calibration(cfg: Config, session: str | None = None) -> Calibration:
    """Session file (range + mountings) if present, else the board file (range only).

    A configured file that cannot be read is a ConfigError naming the key. The session a
    pose calibration on the device left in the state directory is not configured: if it
    is unreadable, that is logged and the board file is used instead."""
    d = cfg.decode
    own = device_session_path(cfg)
    session = session or d.pose_calibration or own
    files, cal, mount, decode = [], None, None, DecodeTable()
    if os.path.isfile(session):
        try:
            doc = _read_calibration_file(session)
            cal, mount, _ = calfile.parse_session(session, doc)
            decode = calfile.decode_of(session, doc)
            files.append(session)
        except CalibrationFileError as e:
            if session != own:
                raise ConfigError(f"decode.pose_calibration: {e}") from None
            log.error("ignoring the device's own pose calibration: %s", e)
    if not files and d.range_calibration:
        try:
            doc = _read_calibration_file(d.range_calibration)
            cal, _ = calfile.parse_board_or_session_range(d.range_calibration, doc)
            decode = calfile.decode_of(d.range_calibration, doc)
        except CalibrationFileError as e:
            raise ConfigError(f"decode.range_calibration: {e}") from None
        files.append(d.range_calibration)
    h = hashlib.sha256()
    for p in files:
        with open(p, "rb") as f:
            h.update(f.read())
    ident = f"{os.path.basename(files[-1])}:{h.hexdigest()[:12]}" if files else ""
    return Calibration(cal, mount, ident, decode)


def decoder_settings(cfg: Config, rate_hz: float, cal: Calibration) -> DecoderSettings:
    """The decoder's settings: decode.inverted / sync_channel when set, else the calibration
    file's own [decode] settings; its range calibration as polarity evidence (|f| = 1 g at
    rest only the right way round), and what its recording showed as the prior where nothing
    tells (a board that keeps still at the start)."""
    pol = cfg.decode.decoder_polarity()
    if pol["inverted"] is None:
        pol["inverted"] = cal.decode.inverted
    if pol["sync_channel"] is None:
        pol["sync_channel"] = cal.decode.sync_channel
    return DecoderSettings(sample_rate_hz=rate_hz, batch_s=cfg.decode.batch_s, calibration=cal.range,
                           prior_inverted=bool(cal.decode.recorded_inverted), **pol)


def to_float(raw: bytes, fmt_name: str, channels: int) -> np.ndarray:
    """Captured bytes -> float32 (n, channels), full scale +-1."""
    fmt = FORMATS[fmt_name]
    return to_float32(raw, fmt.bits, fmt.wav_tag == WAVE_FLOAT, channels)


def frame_payload(fr: Frames, cal: Calibration, rate_hz: int, method: str = "pitch-roll",
                  uncertain: np.ndarray | None = None) -> dict:
    """Decoded frames -> the arrays of their protocol frames (processing.core.wire.pack_frames):
    directions with a session calibration, raw values without. `uncertain` (per frame): the
    polarity was not yet decided (flag POLARITY_UNCERTAIN)."""
    flags = (np.where(fr.locked, LOCKED, 0) | np.where(fr.clipped, CLIPPED, 0)
             | np.where(fr.suspect, SUSPECT, 0))
    if uncertain is not None:
        flags = flags | np.where(uncertain, POLARITY_UNCERTAIN, 0)
    head = {"seq": fr.seq, "sample_index": np.floor(fr.time_s * rate_hz).astype(np.int64),
            "time_s": fr.time_s}
    if cal.payload == "raw":
        return {**head, "flags": flags | UNCALIBRATED, "values": fr.values}
    fl = limb_force(cal.range.apply(fr.values), cal.mountings)
    d, q = tilt(fl, method)
    dyn = np.abs(np.linalg.norm(fl, axis=-1) - 1.0)
    return {**head, "flags": flags, "direction": d, "quat": q, "dyn": dyn}


class LiveDecoder(threading.Thread):
    def __init__(self, cfg: Config, granted: Granted, *, stream: str = "", outputs=None,
                 on_sent=None, on_state=None):
        super().__init__(name="live-decoder", daemon=True)
        self.cfg, self.g = cfg, granted
        self.stream = stream
        self._fb = granted.channels * FORMATS[granted.format].bytes
        self._q: queue.Queue = queue.Queue(
            maxsize=max(4, int(QUEUE_S * granted.rate_hz / granted.period_frames)))
        self._skipped_frames = 0  # audio frames not decoded, not yet reported to the decoder
        self.periods_skipped = 0
        self.cal = load_calibration(cfg)
        self.decoder = StreamDecoder(decoder_settings(cfg, granted.rate_hz, self.cal))
        self.enc = FrameEncoder(granted.rate_hz)
        self.outputs = outputs if outputs is not None else Outputs(cfg.output)
        self._on_sent = on_sent  # tests/benchmarks: called with (wire, t_sent) per message
        # called (from this thread) with a DecodeState when the calibration or the polarity
        # decision changes: the segment writer notes it in the sidecars
        self._on_state = on_state
        self._inbox: queue.SimpleQueue = queue.SimpleQueue()  # messages from other threads
        self._session: str | None = None  # a session calibrated on the device, once there is one
        self._polarity: dict | None = None  # the decision last announced (hello, sidecar)
        self.polarity_reversals = 0  # decisions reversed after frames were sent
        self._pose: dict | None = None  # buffered good frames while a pose calibration runs
        self.pose_result = ""  # outcome of the last pose calibration, for the control port
        self.frames_sent = 0
        self.frames_late = 0  # decoded too late to be live: not sent (see the module docstring)
        self._fed = 0  # stream frames given to the decoder, gaps included
        self._arrived = time.monotonic()  # when the newest period given to the decoder was read
        self._unlocked_s = 0.0  # audio decoded since the newest locked frame came out
        # the decoder's status as this thread last read it: status() is called from other
        # threads, and the decoder is not to be read while it decodes (it is mid-change then:
        # the lock measured but no track yet, a track not yet locked)
        self._decoder_status, self._status_at = self.decoder.status(), time.monotonic()
        self._batch_s = cfg.decode.batch_s  # the decoder's, fixed at start (a reload keeps it)
        self._late_run = False
        self._times: list[float] = []
        self._last_hello = -1e9
        self._abandon_at: float | None = None
        log.info("decoding on the device: %s frames, calibration %s", self.cal.payload,
                 self.cal.identity or "none")
        self._tell_state()
        if cfg.decode.auto_pose_calibration:  # every take starts with the two poses
            self.request_pose_calibration()

    # --- from the capture thread ---------------------------------------------------------
    def put(self, data: bytes) -> None:
        try:
            self._q.put_nowait(("data", data, time.monotonic()))
        except queue.Full:
            self.periods_skipped += 1
            self._skipped_frames += len(data) // self._fb

    def gap(self, frames: int) -> None:
        self._skipped_frames += frames

    def reload(self, cfg: Config) -> None:
        """SIGHUP (from the main thread): outputs and calibration from `cfg`, applied by this
        thread before the next period."""
        self._inbox.put(("reload", cfg))

    def request_pose_calibration(self) -> str:
        """Start looking for pose A then pose B in the frames from now on (any thread)."""
        if self.cal.range is None:
            return "no range calibration: set decode.range_calibration"
        self._inbox.put(("calibrate", None))
        return "waiting for pose A then pose B"

    def close(self, timeout: float = 1.0) -> None:
        """Decode what is queued, flush, send, stop; give up after `timeout` (the daemon must
        stop within 2 s of SIGTERM: frames still queued then are not sent)."""
        self._abandon_at = time.monotonic() + timeout
        try:
            self._q.put(("stop", None, None), timeout=timeout)
        except queue.Full:
            pass
        self.join(max(0.0, self._abandon_at - time.monotonic()))
        if not self.is_alive():
            self.outputs.close()

    def status(self) -> LiveStatus:
        now = time.monotonic()
        recent = [t for t in self._times if now - t < RATE_WINDOW_S]
        span = min(RATE_WINDOW_S, now - recent[0]) if len(recent) > 1 else 0
        st = self._decoder_status
        # While it acquires (the first seconds) the decoder has no verdict on
        # the sync yet: that is not "no sync" for the LED and the status.
        latency_s = max(self.g.period_frames / self.g.rate_hz, self._batch_s)
        locked = None if st.state == "acquiring" else \
            bool(st.locked) and self._unlocked_s <= latency_s + SYNC_LOST_S
        return LiveStatus(locked, len(recent) / span if span else 0.0,
                          self.frames_sent, self.periods_skipped, self.cal.payload, self.cal.identity)

    # --- the thread ------------------------------------------------------------------------
    def run(self) -> None:
        hello_s = self.cfg.decode.hello_interval_s
        while True:
            try:
                kind, data, t_read = self._q.get(timeout=hello_s)
            except queue.Empty:
                kind, data, t_read = None, None, None
            if self._abandon_at is not None and time.monotonic() > self._abandon_at:
                log.warning("stopping with %d periods not decoded", self._q.qsize())
                self.outputs.close()
                return
            self._read_inbox()
            frames = []
            if self._skipped_frames:  # a recorder gap or skipped periods: the decoder counts through
                n, self._skipped_frames = self._skipped_frames, 0
                frames.append(self.decoder.feed_gap(n))
                self._fed += n
            if kind == "data":
                x = to_float(data, self.g.format, self.g.channels)
                frames.append(self.decoder.feed(x))
                self._fed += len(x)
                self._arrived = t_read
            elif kind == "stop":
                frames.append(self.decoder.flush())
            fr = Frames.concat(frames)
            if fr.locked.any():
                self._unlocked_s = 0.0
            elif kind == "data":
                self._unlocked_s += len(x) / self.g.rate_hz
            # the decoder's status costs about 0.15 ms: read once, and only when there is
            # news (frames, or the end) or for status(); the polarity is decided as the first
            # frames come
            now = time.monotonic()
            st = None
            if len(fr) or kind != "data" or now - self._status_at >= STATUS_REFRESH_S:
                st = self.decoder.status()
                self._decoder_status, self._status_at = st, now
                self._follow_polarity(st)
            self._emit(fr, st)
            if self._pose is not None:
                self._pose_step(fr)
            if kind == "stop":
                return

    def _pose_step(self, fr: Frames) -> None:
        p = self._pose
        p["parts"].append(fr[fr.good])
        if not len(fr):
            return
        now = float(fr.time_s[-1])  # audio time: the search runs as fast as the audio comes
        if p["since"] is None:
            p["since"] = now
        if now - p["last_try"] < POSE_TRY_S:
            return
        p["last_try"] = now
        buf = Frames.concat(p["parts"])
        p["parts"] = [buf]
        try:
            f = self.cal.range.apply(buf.values)
            a, b = find_poses(buf.time_s, buf.seq, f)
            mount, rows = calibrate_poses(buf.time_s, f, a, b)
        except PoseError as e:
            if now - p["since"] > POSE_WINDOW_S:
                self._pose = None
                self.pose_result = f"failed: {e}"
                log.error("pose calibration failed: %s", e)
            return
        path = device_session_path(self.cfg)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        pose = {"method": "wahba", "pose_a_s": list(a), "pose_b_s": list(b), "sensor": rows,
                "source": f"recorderd {self.stream}"}
        created = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        with open(path + ".tmp", "wb") as f:
            f.write(calfile.dumps(calfile.session_doc(self.cal.range, self.cal.identity, pose, created)))
        os.replace(path + ".tmp", path)
        self._pose = None
        self._session = path
        self.cal = load_calibration(self.cfg, path)
        self._tell_state()
        self._hello(time.monotonic(), self.decoder.status())  # the new payload before its frames
        worst = max(r["residual_deg"] for r in rows)
        self.pose_result = f"done: poses A {a[0]:.1f}-{a[1]:.1f} s, B {b[0]:.1f}-{b[1]:.1f} s, " \
                           f"worst residual {worst:.2f} deg; {path}"
        log.info("pose calibration %s", self.pose_result)

    def _hello(self, now: float, st: DecoderStatus) -> None:
        names = tuple(self.cfg.decode.sensor_names)
        pol = self._polarity or {}
        self._send(Hello(stream=self.stream, sensors=names, sample_rate_hz=self.g.rate_hz,
                         cycle_hz=st.cycle_hz or 0.0, payload=self.cal.payload,
                         calibration=self.cal.identity, daemon_version=__version__,
                         inverted=pol.get("inverted"), polarity_certain=bool(pol.get("certain")),
                         polarity_reversals=self.polarity_reversals))
        self._last_hello = now

    def _emit(self, fr: Frames, st: DecoderStatus | None) -> None:
        now = time.monotonic()
        if now - self._last_hello >= self.cfg.decode.hello_interval_s:
            self._hello(now, st or self.decoder.status())
        if len(fr) and not self.cfg.decode.send_late_frames:
            fr = self._live_only(fr, st)
        if len(fr):
            wires = self.enc.encode_frames(**frame_payload(
                fr, self.cal, self.g.rate_hz, uncertain=np.asarray(fr.polarity_uncertain, bool)))
            self._send_wires(wires)
            self.frames_sent += len(wires)
            self._times.extend([now] * len(wires))
        if len(self._times) > 1000:
            self._times = [t for t in self._times if now - t < RATE_WINDOW_S]

    def _live_only(self, fr: Frames, st: DecoderStatus) -> Frames:
        """The frames that can still leave within a period (or batch) plus a cycle of their
        cycle's end; counts the others."""
        rate = self.g.rate_hz
        cycle_s = 1.0 / (st.cycle_hz or CYCLE_HZ_RANGE[0])
        bound_s = max(self.g.period_frames / rate, self._batch_s) + cycle_s
        # age of each cycle's end: audio decoded since, and the time since that audio came
        age_s = (self._fed - fr.time_s * rate) / rate - cycle_s + (time.monotonic() - self._arrived)
        late = age_s > bound_s
        if late.any() and not self._late_run:  # once per run of late frames, not per period
            log.info("frames decoded %.1f s late (at %.1f s of audio): not sent live, the "
                     "segments have them", float(age_s.max()), self._fed / rate)
        self._late_run = bool(late[-1])
        self.frames_late += int(late.sum())
        return fr[~late] if late.any() else fr

    def _send(self, msg) -> None:
        self._send_wires([self.enc.encode(msg)])

    def _send_wires(self, wires: list[bytes]) -> None:
        self.outputs.send_many(wires)
        if self._on_sent:
            t = time.monotonic()
            for w in wires:
                self._on_sent(w, t)

    def _read_inbox(self) -> None:
        while True:
            try:
                what, arg = self._inbox.get_nowait()
            except queue.Empty:
                return
            if what == "reload":
                self._do_reload(arg)
            elif what == "calibrate":
                self._pose = {"since": None, "last_try": -1e9, "parts": []}  # audio-clock times
                self.pose_result = "waiting for pose A then pose B"
                log.info("pose calibration: hold pose A, then pose B")

    def _tell_state(self) -> None:
        if self._on_state is not None:
            self._on_state(DecodeState({"identity": self.cal.identity, "payload": self.cal.payload},
                                       self._polarity))

    def _follow_polarity(self, st: DecoderStatus) -> None:
        """The decoder's polarity decision, announced when it changes: a log line, a hello at
        once, a note in the sidecar. A decision that reverses one already announced is
        counted and logged as a warning: frames before it were decoded the other way."""
        if st.inverted is None:
            return  # still acquiring: no decision yet
        reversals = st.polarity_reversals
        now = {"inverted": bool(st.inverted), "certain": bool(st.polarity_certain)}
        last = self._polarity
        if last is not None and {k: last[k] for k in now} == now and \
                reversals == last["reversals"]:
            return
        if last is not None and last["inverted"] != now["inverted"]:
            self.polarity_reversals += 1
            log.warning("polarity reversed at %.1f s of audio: now %s (%s); frames before were "
                        "decoded %s", self._fed / self.g.rate_hz, _inv(now["inverted"]),
                        "certain" if now["certain"] else "uncertain", _inv(last["inverted"]))
        else:
            log.info("polarity: %s (%s)%s", _inv(now["inverted"]),
                     "certain" if now["certain"] else "uncertain: frames flagged",
                     "" if now["certain"] else "; set decode.inverted if it stays so")
        self.polarity_reversals = max(self.polarity_reversals, reversals)
        self._polarity = {"stream_frame": self._fed, **now, "reversals": self.polarity_reversals}
        self._tell_state()
        self._last_hello = -1e9  # a hello with the new decision before the next frames

    def _do_reload(self, cfg: Config) -> None:
        self.cfg = cfg
        try:
            self.cal = load_calibration(self.cfg, self._session)
        except Exception as e:  # a bad file keeps the old calibration, loudly
            log.error("calibration not reloaded: %s", e)
        self.outputs.close()
        self.outputs = Outputs(self.cfg.output)
        self._last_hello = -1e9  # tell receivers at once
        self._tell_state()
        log.info("reloaded: %s frames, calibration %s", self.cal.payload, self.cal.identity or "none")


def _inv(inverted: bool) -> str:
    return "inverted" if inverted else "not inverted"
