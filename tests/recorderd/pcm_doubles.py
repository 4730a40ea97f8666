"""Test doubles for the capture boundary, shared by the daemon's tests: a clock the test
moves and a PCM that delivers a ramp one period per read, with overruns, errors and
interrupted reads on cue."""
from __future__ import annotations

import errno

from recorderd_helpers import ramp

RATE = 48000


class ALSAAudioError(Exception):
    """Stands in for alsaaudio.ALSAAudioError (message only, no errno, as pyalsaaudio raises it)."""


class FakeClock:
    def __init__(self):
        self.t = 1000.0

    def __call__(self):
        return self.t


class FakePCM:
    """Delivers a ramp one period per read; each read 'waits' one period on the clock.
    `events[k] = ("xrun", lost)` makes read k an overrun that lost `lost` frames;
    `("error", None)` makes it fail like a pulled USB device; `("eintr", None)` makes it
    fail once as a read a signal interrupted (no frames transferred)."""

    def __init__(self, cfg, clock, events, pos, fmt="S16_LE", rate=RATE):
        self.cfg, self.clock, self.events, self.pos = cfg, clock, events, pos
        self.fmt, self.rate = fmt, rate
        self.closed = False

    def info(self):
        return {"rate": self.rate, "channels": 2, "format_name": self.fmt,
                "period_size": self.cfg.period_frames, "buffer_size": 4 * self.cfg.period_frames}

    def read(self):
        k = self.pos["reads"]
        self.pos["reads"] += 1
        ev = self.events.get(k)
        p = self.cfg.period_frames
        if ev and ev[0] == "xrun":  # the buffer filled and `lost` frames were dropped
            self.pos["frame"] += ev[1]
            self.clock.t += ev[1] / RATE
            return -errno.EPIPE, b""
        if ev and ev[0] == "error":
            raise OSError("No such device")
        if ev and ev[0] == "eintr":  # as pyalsaaudio reports snd_pcm_readi's -EINTR
            del self.events[k]
            self.pos["reads"] -= 1  # the same read again returns the period
            raise ALSAAudioError(f"Interrupted system call [{self.cfg.device}]")
        self.clock.t += p / RATE
        data = ramp(p, self.pos["frame"])
        self.pos["frame"] += p
        return p, data

    def close(self):
        self.closed = True


def fake_factory(clock, events, **kw):
    pos = {"reads": 0, "frame": 0}

    def factory(cfg):
        return FakePCM(cfg, clock, events, pos, **kw)
    return factory, pos
