"""ALSA capture: the only module that imports `alsaaudio`.

`Capture.read()` returns `(block, lost_frames)`: the bytes of one period and
how many frames were lost just before them (an overrun, or a device that
vanished and was reopened). Losses are data, not exceptions, so the caller
can fill them with silence and keep sample index = time.

How a loss is measured: ALSA does not say how long an overrun lasted. We keep
an anchor, (CLOCK_MONOTONIC time, frames delivered), refreshed whenever a read
had to wait for its period (so the buffer was empty and the period's last
frame was captured just now). After a loss, the first good period ends at
`t`; the stream then ought to have delivered `(t - t_anchor) * rate` frames
since the anchor; what is missing is the loss.
"""
from __future__ import annotations

import errno
import logging
import os
import time
from dataclasses import dataclass
from typing import Callable

from .config import CaptureConfig
from .errors import CaptureError
from .formats import FORMATS

log = logging.getLogger("recorderd.capture")

# A read that took at least this share of a period waited for the hardware:
# the buffer was empty, so its data ends now (see the module docstring).
_BLOCKED_SHARE = 0.5


@dataclass(frozen=True)
class Granted:
    """What ALSA actually gave us after opening (recorded in every sidecar)."""
    device: str
    rate_hz: int
    channels: int
    format: str
    period_frames: int
    buffer_frames: int


def _interrupted(e: Exception) -> bool:
    """pyalsaaudio reports snd_pcm_readi's -EINTR as ALSAAudioError("Interrupted system call
    [device]"), the strerror text and no errno; no frames were read then (cli.py says which
    signals may interrupt a read)."""
    return getattr(e, "errno", None) == errno.EINTR or str(e).startswith(os.strerror(errno.EINTR))


def device_absent(device: str, cards: dict[int, str] | None = None,
                  has_pcm: Callable[[int, int], bool | None] | None = None) -> str | None:
    """Why `device` cannot be there now (`--check-config`), or None if it may be.

    Only what a name says about hardware is checked, without opening anything (the daemon
    may hold the device): a card named by index or id (`hw:1,0`, `plughw:CARD=Device,DEV=0`,
    `sysdefault:1`), its capture PCM, and `default` with no card at all. A PCM the ALSA
    configuration defines (a `file` or `dsnoop` PCM by its own name) is not checked.
    `cards` (index -> id) and `has_pcm(card, dev)` default to this machine's."""
    if cards is None:
        cards = _cards()
        if cards is None:
            return None  # no ALSA here to ask
    if has_pcm is None:
        has_pcm = _has_capture_pcm
    name, _, args = device.partition(":")
    have = ", ".join(f"{i} {cid}" for i, cid in sorted(cards.items())) or "none"
    if not args:
        if name in ("default", "sysdefault") and not cards:
            return "no sound card is present"
        return None
    parts = dict(enumerate(args.split(",")))
    card = parts.get(0, "")
    card = card[len("CARD="):] if card.startswith("CARD=") else card
    dev = parts.get(1, "0")
    dev = dev[len("DEV="):] if dev.startswith("DEV=") else dev
    index = int(card) if card.isdigit() else next((i for i, c in cards.items() if c == card), None)
    if index is None or index not in cards:
        return f"no sound card {card} (cards present: {have})"
    if dev.isdigit() and has_pcm(index, int(dev)) is False:
        return f"card {index} ({cards[index]}) has no capture device {dev}"
    return None


def _cards() -> dict[int, str] | None:
    try:
        import alsaaudio
    except ImportError:
        return None
    return {i: alsaaudio.card_name(i)[0] for i in alsaaudio.card_indexes()}


def _has_capture_pcm(card: int, dev: int) -> bool | None:
    """From /proc/asound (None where it is not mounted: cannot tell)."""
    if not os.path.isdir("/proc/asound"):
        return None
    return os.path.isdir(f"/proc/asound/card{card}/pcm{dev}c")


def _alsa_pcm(cfg: CaptureConfig):
    import alsaaudio  # the one import of the C binding in the daemon

    fmt = getattr(alsaaudio, f"PCM_FORMAT_{cfg.format}")
    try:
        return alsaaudio.PCM(alsaaudio.PCM_CAPTURE, alsaaudio.PCM_NORMAL, device=cfg.device,
                             channels=cfg.channels, rate=cfg.rate_hz, format=fmt,
                             periodsize=cfg.period_frames, periods=cfg.periods)
    except alsaaudio.ALSAAudioError as e:
        raise CaptureError(f'capture device "{cfg.device}": cannot open ({e})') from None


def _check(cfg: CaptureConfig, info: dict) -> Granted:
    """A rate, format or channel count ALSA silently changed is an error, not a surprise."""
    want = {"rate": ("rate_hz", cfg.rate_hz), "channels": ("channels", cfg.channels),
            "format_name": ("format", cfg.format)}
    for k, (key, v) in want.items():
        if info.get(k) != v:
            raise CaptureError(f'capture device "{cfg.device}" granted {key} {info.get(k)}, '
                               f"configured capture.{key} = {v}; use a plughw: device or change it")
    return Granted(cfg.device, info["rate"], info["channels"], info["format_name"],
                   int(info["period_size"]), int(info["buffer_size"]))


class Capture:
    """One long-lived capture stream. `pcm_factory(cfg) -> PCM-like` is for test doubles."""

    def __init__(self, cfg: CaptureConfig, *, pcm_factory: Callable | None = None,
                 clock: Callable[[], float] = time.monotonic):
        self.cfg = cfg
        self._factory = pcm_factory or _alsa_pcm
        self._clock = clock
        self._pcm = None
        self.granted: Granted | None = None
        self.frame_bytes = 0
        self.delivered = 0  # frames handed out, silence included
        self._anchor: tuple[float, int] | None = None  # (time, delivered) when data ended "now"
        self._lost_pending = False
        self.interrupted = 0  # reads a signal interrupted (retried: nothing lost)

    @property
    def is_open(self) -> bool:
        return self._pcm is not None

    def open(self) -> Granted:
        pcm = self._factory(self.cfg)
        try:
            self.granted = _check(self.cfg, pcm.info())
        except CaptureError:
            pcm.close()
            raise
        self._pcm = pcm
        self.frame_bytes = self.granted.channels * FORMATS[self.cfg.format].bytes
        if self._anchor is not None:  # reopened after a loss: measure the gap on the next read
            self._lost_pending = True
        return self.granted

    def close(self) -> None:
        if self._pcm is not None:
            try:
                self._pcm.close()
            finally:
                self._pcm = None

    def read(self) -> tuple[bytes, int]:
        """One period: `(data, lost_frames_before_it)`; `(b"", 0)` if nothing came (or a
        signal interrupted the read before any frame arrived).

        Raises CaptureError when the device failed (vanished, I/O error); the
        stream's clock is kept, so after `open()` again the next read reports
        the time the device was away as lost frames.
        """
        if self._pcm is None:
            raise CaptureError(f'capture device "{self.cfg.device}" is not open')
        t0 = self._clock()
        try:
            n, data = self._pcm.read()
        except Exception as e:  # alsaaudio.ALSAAudioError: device gone, I/O error
            if _interrupted(e):  # nothing was transferred; the caller reads again (or stops)
                self.interrupted += 1
                log.info("read on %s interrupted by a signal (%d so far): no audio lost, "
                         "reading again", self.cfg.device, self.interrupted)
                return b"", 0
            self.close()
            raise CaptureError(f'capture device "{self.cfg.device}": read failed ({e})') from None
        t1 = self._clock()
        if n == -errno.EPIPE:  # overrun: ALSA has already re-prepared the stream
            log.warning("overrun on %s", self.cfg.device)
            self._lost_pending = True
            return b"", 0
        if n < 0:
            self.close()
            raise CaptureError(f'capture device "{self.cfg.device}": read failed '
                               f"({errno.errorcode.get(-n, n)})")
        n = len(data) // self.frame_bytes
        data = data[: n * self.frame_bytes]
        if n == 0:
            return b"", 0
        rate = self.granted.rate_hz
        lost = 0
        if self._lost_pending and self._anchor is not None:
            t_a, k_a = self._anchor
            expected = round((t1 - t_a) * rate)  # frames the stream made since the anchor
            lost = max(0, expected - (self.delivered - k_a) - n)
            self._lost_pending = False
            self._anchor = (t1, self.delivered + lost + n)
        elif self._anchor is None or (t1 - t0) >= _BLOCKED_SHARE * n / rate:
            self._anchor = (t1, self.delivered + n)
        self.delivered += lost + n
        return data, lost

    def time_of(self, frame: int) -> float:
        """CLOCK_MONOTONIC estimate of when stream frame `frame` was captured."""
        if self._anchor is None:
            return self._clock()
        t_a, k_a = self._anchor
        return t_a - (k_a - frame) / self.granted.rate_hz
