"""Frames from a running recorderd, over UDP or a serial line (docs/PROTOCOL.md).

    rx = Receiver()
    rx.feed(data)            # any chunking; CRC, framing and schema are checked
    d = rx.directions()      # the good directions frames, as `mocap orient` writes them

Lost messages are counted from gaps in `seq` (a frame damaged on the line
and a frame the sender dropped look the same here); corrupt ones are those
that failed the CRC, the framing or the schema.
"""
from __future__ import annotations

import math
import socket
import time
from dataclasses import dataclass

import numpy as np

from .core.address import split_host_port
from .core.frames import Frames
from .core.wire import (CLIPPED, LOCKED, POLARITY_UNCERTAIN, SUSPECT, Frame, FrameDecoder, Hello,
                        is_good)
from .directions import Directions
from .errors import InputError

RCVBUF_BYTES = 4 << 20


@dataclass(frozen=True)
class ReceiveStats:
    messages: int
    frames: int
    hellos: int
    lost: int  # frames missing from seq
    corrupt: int  # messages thrown away (CRC, framing, schema)
    payload: str  # "directions", "raw" or "" (no hello yet)
    polarity_uncertain: int = 0  # frames the device decoded before it was sure of the polarity
    polarity_reversals: int = 0  # from the last hello: decisions the device reversed

    def line(self) -> str:
        out = (f"{self.frames} frames ({self.payload or 'no hello'}), {self.lost} lost, "
               f"{self.corrupt} corrupt, {self.hellos} hellos")
        if self.polarity_uncertain:
            out += (f"; {self.polarity_uncertain} frames of uncertain polarity, not used "
                    "(set decode.inverted on the device)")
        if self.polarity_reversals:
            out += f"; the device reversed its polarity decision {self.polarity_reversals} time(s)"
        return out


class Receiver:
    def __init__(self, datagrams: bool = False):
        self._dec = FrameDecoder(synced=datagrams)
        self._datagrams = datagrams
        self.frames: list[Frame] = []
        self.hellos = 0
        self.lost = 0
        self._last_seq: int | None = None

    @property
    def hello(self) -> Hello | None:
        return self._dec.hello

    def feed(self, data: bytes) -> list[Frame]:
        new = []
        msgs = self._dec.feed_datagram(data) if self._datagrams else self._dec.feed(data)
        for m in msgs:
            if isinstance(m, Hello):
                self.hellos += 1
                continue
            if self._last_seq is not None and m.seq > self._last_seq + 1:
                self.lost += m.seq - self._last_seq - 1
            if self._last_seq is None or m.seq > self._last_seq:
                self._last_seq = m.seq
                new.append(m)
        self.frames += new
        return new

    def stats(self) -> ReceiveStats:
        h = self.hello
        return ReceiveStats(self._dec.messages, len(self.frames), self.hellos, self.lost,
                            self._dec.corrupt, h.payload if h else "",
                            sum(1 for f in self.frames if f.flags & POLARITY_UNCERTAIN),
                            h.polarity_reversals if h else 0)

    def _good(self, kind: str) -> list[Frame]:
        out = []
        for f in self.frames:
            if is_good(f.flags) and (f.direction if kind == "directions" else f.values):
                out.append(f)
        return out

    def directions(self) -> Directions:
        fr = self._good("directions")
        rate = self.hello.sample_rate_hz if self.hello else None
        n = len(fr)
        meta = {"source": "recorderd", "stream": self.hello.stream if self.hello else "",
                "calibration": self.hello.calibration if self.hello else "",
                "dynamic": "none (on-device, causal)",
                "quaternion": "scalar first (w, x, y, z), limb -> world; world z up, x facing at pose A"}
        return Directions(
            seq=np.array([f.seq for f in fr], np.int64),
            time_s=np.array([f.time_s if rate else math.nan for f in fr]),
            direction=np.array([f.direction for f in fr], float).reshape(n, 5, 3),
            dyn=np.array([f.dyn for f in fr], float).reshape(n, 5),
            quat=np.array([f.quat for f in fr], float).reshape(n, 5, 4), meta=meta)

    def raw_frames(self) -> Frames:
        fr = [f for f in self.frames if f.values is not None]
        n = len(fr)
        flags = np.array([f.flags for f in fr], int)
        uncertain = (flags & POLARITY_UNCERTAIN) != 0
        cols = dict(seq=np.array([f.seq for f in fr], np.int64),
                    time_s=np.array([f.time_s for f in fr], float),
                    values=np.array([f.values for f in fr], float).reshape(n, 15),
                    locked=(flags & LOCKED) != 0, clipped=(flags & CLIPPED) != 0,
                    # a live frame of undecided polarity may be half a cycle off: not good
                    suspect=((flags & SUSPECT) != 0) | uncertain, polarity_uncertain=uncertain)
        return Frames(**cols)


def parse_host_port(text: str) -> tuple[str, int]:
    try:
        return split_host_port(text)
    except ValueError:
        raise InputError(f"--udp {text!r}: expected HOST:PORT, e.g. 0.0.0.0:9000") from None


def open_udp(text: str) -> socket.socket:
    host, port = parse_host_port(text)
    try:
        info = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)[0]
        s = socket.socket(info[0], socket.SOCK_DGRAM)
        # Room for bursts (the decoder can emit a second of frames at once after acquiring);
        # the kernel caps this at net.core.rmem_max.
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
        s.bind(info[4])
    except OSError as e:
        raise InputError(f"--udp {text}: cannot listen ({e.strerror or e})") from None
    return s


def open_serial(dev: str, baud: int):
    try:
        import serial
    except ImportError:
        raise InputError("--serial needs pyserial (pip install 'linein-mocap[desktop]')") from None
    try:
        return serial.serial_for_url(dev, baudrate=baud, timeout=0.1)
    except (serial.SerialException, ValueError) as e:
        raise InputError(f"--serial {dev}: cannot open ({e})") from None


def run_receiver(rx: Receiver, read, *, duration_s: float | None = None, count: int | None = None,
                 idle_s: float | None = None, on_frames=None, clock=time.monotonic) -> None:
    """Call `read()` (bytes, b"" on timeout) until duration, count or idle time is reached."""
    t0 = last = clock()
    while True:
        data = read()
        now = clock()
        if data:
            last = now
            new = rx.feed(data)
            if on_frames and new:
                on_frames(new)
        if duration_s is not None and now - t0 >= duration_s:
            return
        if count is not None and len(rx.frames) >= count:
            return
        if idle_s is not None and now - last >= idle_s:
            return


class LiveView:
    """`--plot`: each limb's elevation over the last WINDOW_S seconds, redrawn as frames come."""

    WINDOW_S = 10.0
    REDRAW_S = 0.2

    def __init__(self):
        import matplotlib.pyplot as plt  # only here: the receiver itself needs no plotting

        self.plt = plt
        plt.ion()
        self.fig, self.ax = plt.subplots(figsize=(8, 4))
        self.ax.set(xlabel="time (s)", ylabel="elevation (deg)", ylim=(-95, 95))
        self.lines = [self.ax.plot([], [], label=f"s{k + 1}")[0] for k in range(5)]
        self.ax.legend(loc="upper left")
        self.t, self.el = [], []
        self._drawn = 0.0

    def update(self, frames) -> None:
        for f in frames:
            if f.direction is not None and is_good(f.flags):
                self.t.append(f.time_s)
                self.el.append([math.degrees(math.asin(max(-1.0, min(1.0, d[2])))) for d in f.direction])
        now = time.monotonic()
        if not self.t or now - self._drawn < self.REDRAW_S:
            return
        self._drawn = now
        t = np.array(self.t)
        keep = t >= t[-1] - self.WINDOW_S
        self.t = list(t[keep])
        self.el = [e for e, k in zip(self.el, keep) if k]
        el = np.array(self.el)
        for k, line in enumerate(self.lines):
            line.set_data(self.t, el[:, k])
        self.ax.set_xlim(self.t[0], max(self.t[-1], self.t[0] + 1e-3))
        self.plt.pause(0.001)
