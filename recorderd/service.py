"""The main loop: capture, hand periods to the writer (and the live decoder), keep systemd told.

Threads, one job each: this loop reads periods and queues them (its tick is
the blocking read of one period, never a sleep); `SegmentWriter` owns the
files; `LiveDecoder` (only when decode is on) decodes and emits frames;
`ControlPort` answers localhost requests. Signal handlers only set flags.

Health for an LED or a supervisor: pass `on_status=callback` (called with a
frozen `status.Status` about once a second and when `health` changes) or set
`daemon.status_file`.
"""
from __future__ import annotations

import logging
import os
import threading
import time
from dataclasses import replace
from typing import Callable

from .backoff import Backoff
from .capture import Capture
from .config import Config, load_config
from .errors import CaptureError, ConfigError
from .sdnotify import Notifier
from .segments import SegmentWriter, free_bytes, repair_dir
from .status import Health, Status, health_of, write_status_file

log = logging.getLogger("recorderd")

STATUS_INTERVAL_S = 1.0  # STATUS= line, status callback and status file
HEALTH_CHECK_S = 0.1  # how often a change of health is looked for between status updates
# Periods go to the writer in batches of this much audio: a tenth of the thread wake-ups;
# kill -9 can cost this much more than what the kernel already holds (the sync interval
# bounds what power loss can cost, and is unchanged).
WRITE_BATCH_S = 0.1
STOP_BUDGET_S = 1.8  # SIGTERM: the current segment closed and everything stopped within 2 s
LIVE_STOP_S = 0.6  # SIGTERM: the decoder's share of the budget (the writer needs milliseconds)
LIVE_DRAIN_BOUNDED_S = 120.0  # with max_frames: wait this long for the decoder to catch up
# decode keys the running decoder was built with: a reload keeps them (a new decoder would
# restart seq and acquisition)
DECODE_AT_START = ("enabled", "batch_s", "inverted", "sync_channel")


class Service:
    def __init__(self, cfg: Config, *, pcm_factory: Callable | None = None,
                 free: Callable[[str], int] = free_bytes, notifier: Notifier | None = None,
                 on_status: Callable[[Status], None] | None = None, max_frames: int | None = None):
        self.cfg = cfg
        self.capture = Capture(cfg.capture, pcm_factory=pcm_factory)
        self._free = free
        self.notifier = notifier or Notifier()
        self._listeners = [on_status] if on_status else []
        self.max_frames = max_frames  # stop after this many frames (tests, benchmarks)
        self._stop = self._rotate = self._reload = False
        self._wake = threading.Event()
        self.writer: SegmentWriter | None = None
        self.live = None
        self.control = None
        self._t0 = time.monotonic()
        self._last_audio = None
        self._ready_sent = False
        self._last_status = 0.0
        self._last_health_check = 0.0
        self._last_ping = 0.0
        self._batch: list[bytes] = []
        self._batch_frames = 0
        self._batch_t = 0.0
        self._batch_limit = 1
        self._error = ""
        self.status: Status | None = None

    # --- flags (safe from signal handlers and other threads) -------------------------------
    def request_stop(self, *_):
        self._stop = True
        self._wake.set()

    def request_rotate(self, *_):
        self._rotate = True

    def request_reload(self, *_):
        self._reload = True

    def add_status_listener(self, callback: Callable[[Status], None]) -> None:
        self._listeners.append(callback)

    # --- the loop --------------------------------------------------------------------------
    def run(self) -> int:
        for line in repair_dir(self.cfg.segments.dir):
            log.warning("repaired at start-up: %s", line)
        reopen = Backoff(self.cfg.capture.reopen_max_s)  # waits between attempts to (re)open
        while not self._stop and not self._try_open(reopen):  # the first open
            self._tick(time.monotonic())
            self._wake.wait(reopen.wait_s)
        if self._stop:
            return self._shutdown()
        g = self.capture.granted
        self._batch_limit = max(1, round(WRITE_BATCH_S * g.rate_hz))
        self.writer = SegmentWriter(self.cfg.segments, g, calibration=None, free=self._free)
        self._start_live()  # tells the writer the calibration before its first sidecar
        self.writer.start()
        self._start_control()
        total = 0
        while not self._stop:
            if not self.capture.is_open:
                self._tick(time.monotonic())
                self._wake.wait(reopen.wait_s)
                if not self._stop:
                    self._try_open(reopen)
                continue
            try:
                data, lost = self.capture.read()
            except CaptureError as e:
                self._fail(str(e))
                continue
            fb = self.capture.frame_bytes
            n = len(data) // fb
            if self._stop and n:  # SIGTERM/SIGINT arrived during this read (its handler runs
                # as the read returns): an interrupted read may hold stale memory, so it is
                # not recorded. At most one period, at the end; never a wrong sample.
                log.info("stop requested during a read: its %d frames are not recorded", n)
                break
            first_lost = self.capture.delivered - n - lost  # stream index of the gap's first frame
            if self.max_frames is not None:
                room = self.max_frames - total
                lost = min(lost, room)
                n = min(n, room - lost)
                data = data[: n * fb]
            if lost:
                self._hand_over()
                t = self.capture.time_of(first_lost)
                self.writer.gap(lost, t, _wall(t))
                if self.live:
                    self.live.gap(lost)
            if n:
                if not self._batch:
                    self._batch_t = self.capture.time_of(first_lost + lost)
                self._batch.append(data)
                self._batch_frames += n
                if self._batch_frames >= self._batch_limit or not self._ready_sent:
                    self._hand_over()
                if self.live:
                    self.live.put(data)
                self._last_audio = time.monotonic()
                self._error = ""
            total += lost + n
            self._tick(time.monotonic())
            if self.max_frames is not None and total >= self.max_frames:
                break
        return self._shutdown()

    def _hand_over(self) -> None:
        """Queue the batched periods to the writer as one block."""
        if self._batch:
            self.writer.put(b"".join(self._batch), self._batch_t, _wall(self._batch_t))
            self._batch, self._batch_frames = [], 0

    def _try_open(self, reopen: Backoff) -> bool:
        try:
            g = self.capture.open()
        except CaptureError as e:
            self._fail(str(e))
            reopen.failed()
            return False
        reopen.succeeded()
        log.info("capturing %s: %d Hz, %d ch, %s, period %d, buffer %d frames",
                 g.device, g.rate_hz, g.channels, g.format, g.period_frames, g.buffer_frames)
        return True

    def _fail(self, msg: str) -> None:
        if msg != self._error:
            log.error("%s", msg)
        self._error = msg

    def _tick(self, now: float) -> None:
        """Between reads: requests from the signal handlers, then what systemd and the status
        listeners are owed."""
        self._handle_requests()
        self._notify_ready()
        self._ping_watchdog(now)
        self._update_status(now)

    def _handle_requests(self) -> None:
        if self._rotate:
            self._rotate = False
            if self.writer:
                log.info("rotating on request (SIGUSR1)")
                self._hand_over()
                self.writer.rotate()
        if self._reload:
            self._reload = False
            # Before READY (waiting for the sound card) a reload is not announced: READY=1
            # after it would tell systemd the service is up while nothing records.
            if self._ready_sent:
                self.notifier.send("RELOADING=1", f"MONOTONIC_USEC={int(time.monotonic() * 1e6)}")
            self._reload_config()
            if self._ready_sent:
                self.notifier.send("READY=1")

    def _notify_ready(self) -> None:
        """READY=1 once the first period is durable, or audio arrives on a disk that is full
        or failing from the start (up and streaming; STATUS says why)."""
        w = self.writer
        if not self._ready_sent and w is not None and self._last_audio is not None and \
                (w.ready.is_set() or w.status().disk_full or w.status().error):
            self._ready_sent = True
            self.notifier.send("READY=1", f"STATUS={self._make_status().line()}")

    def _ping_watchdog(self, now: float) -> None:
        """WATCHDOG=1 only while fresh audio arrives and the writer lives (else systemd restarts us)."""
        wd, w = self.notifier.watchdog_interval_s, self.writer
        if wd is not None and self._ready_sent and now - self._last_ping >= wd \
                and self._last_audio is not None and now - self._last_audio < wd \
                and (w is None or w.is_alive()):
            self.notifier.send("WATCHDOG=1")
            self._last_ping = now

    def _update_status(self, now: float) -> None:
        """Every STATUS_INTERVAL_S, and as soon as the health changes (looked for every
        HEALTH_CHECK_S)."""
        st = None
        if now - self._last_status >= STATUS_INTERVAL_S:
            st = self._make_status()
        elif now - self._last_health_check >= HEALTH_CHECK_S:
            self._last_health_check = now
            if self.status is not None and self._current_health() != self.status.health:
                st = self._make_status()
        if st is not None:
            self._publish(st, now)

    def _reload_config(self) -> None:
        """SIGHUP: re-read the file; outputs and calibration change, capture and segments do not."""
        if self.cfg.path and os.path.isfile(self.cfg.path):
            try:
                new = load_config(self.cfg.path)
            except ConfigError as e:
                log.error("reload refused, keeping the running configuration: %s", e)
                return
            if (new.capture, new.segments) != (self.cfg.capture, self.cfg.segments):
                log.warning("reload: [capture] and [segments] changes take effect at restart")
            fixed = {k: getattr(self.cfg.decode, k) for k in DECODE_AT_START}
            if {k: getattr(new.decode, k) for k in DECODE_AT_START} != fixed:
                log.warning("reload: %s take effect at restart",
                            ", ".join(f"decode.{k}" for k in DECODE_AT_START))
            self.cfg = replace(self.cfg, decode=replace(new.decode, **fixed), output=new.output)
        if self.live:  # a message: the decoder's thread applies it between periods
            self.live.reload(self.cfg)
        log.info("reloaded outputs and calibration (SIGHUP)")

    def _current_health(self) -> Health:
        wr = self.writer
        w = wr.status() if wr else None
        locked = self.live.status().locked if self.live else None
        fresh = self._last_audio is not None and time.monotonic() - self._last_audio < 1.0
        # the writer failing (an I/O error, being retried) or its thread gone: not recording
        writer_ok = wr is None or (not w.error and (wr.ident is None or wr.is_alive()))
        return health_of(device_ok=self.capture.is_open and (fresh or self._last_audio is None)
                         and not self._error, ready=bool(wr and wr.ready.is_set()),
                         disk_full=bool(w and w.disk_full), locked=locked, writer_ok=writer_ok)

    def _make_status(self) -> Status:
        w = self.writer.status() if self.writer else None
        ls = self.live.status() if self.live else None
        return Status(health=self._current_health(), segment=w.segment if w else "",
                      free_mb=w.free_mb if w else self._free_before_start() / 1e6,
                      overruns=w.overruns if w else 0,
                      overrun_frames=w.overrun_frames if w else 0,
                      frames_written=w.frames_written if w else 0,
                      frames_dropped=w.frames_dropped if w else 0,
                      decoded_hz=ls.decoded_hz if ls else None, locked=ls.locked if ls else None,
                      error=self._error or (w.error if w else ""),
                      uptime_s=time.monotonic() - self._t0)

    def _free_before_start(self) -> float:
        """Free space where the segments will go; before the writer has made the directory,
        on the nearest parent that exists (the same filesystem, or the one it will be on)."""
        d = os.path.abspath(self.cfg.segments.dir)
        while not os.path.isdir(d) and os.path.dirname(d) != d:
            d = os.path.dirname(d)
        try:
            return self._free(d)
        except OSError:
            return float("nan")

    def _publish(self, st: Status, now: float) -> None:
        changed = self.status is None or st.health != self.status.health
        self.status, self._last_status = st, now
        if changed:
            log.info("status: %s", st.line())
        self.notifier.send(f"STATUS={st.line()}")
        if self.cfg.daemon.status_file:
            try:
                write_status_file(self.cfg.daemon.status_file, st)
            except OSError as e:
                log.debug("status file: %s", e)
        for cb in self._listeners:
            try:
                cb(st)
            except Exception:  # a broken LED must never stop the recording
                log.exception("status listener failed")

    def _start_live(self) -> None:
        d = self.cfg.decode
        if not d.enabled:
            if self.cfg.output.serial or self.cfg.output.udp:
                log.warning("output.* set but decode.enabled = false: no frames are sent")
            return
        from .live import LiveDecoder  # the only path to processing.core
        self.live = LiveDecoder(self.cfg, self.capture.granted, stream=self.writer.stream,
                                on_state=self.writer.decode_state)
        self.live.start()

    def _start_control(self) -> None:
        if self.cfg.control.port:
            from .control import ControlPort
            try:
                self.control = ControlPort(self.cfg.control, self)
            except OSError as e:  # an interface not up yet, a port in use: keep recording
                log.error("%s; the control port is off until restart", e)
                return
            self.control.start()

    def _shutdown(self) -> int:
        self.notifier.send("STOPPING=1")
        deadline = time.monotonic() + STOP_BUDGET_S
        if self.live:  # frames still queued get a share of the budget (a bounded run: tests,
            # benchmarks, decodes them all); first, so that what the decoder decides while it
            # drains (the polarity) still reaches the last sidecar
            self.live.close(timeout=LIVE_STOP_S if self.max_frames is None else LIVE_DRAIN_BOUNDED_S)
        if self.writer:  # the segment is finished whatever it takes: never leave a take open
            self._hand_over()
            self.writer.close(timeout=max(STOP_BUDGET_S / 2, deadline - time.monotonic()))
        if self.control:
            self.control.close()
        self.capture.close()
        self._publish(replace(self._make_status(), health=Health.STOPPING), time.monotonic())
        log.info("stopped")
        return 0


def _wall(t_mono: float) -> float:
    return t_mono + (time.time() - time.monotonic())
