"""Where encoded frames go: a serial port (a pyserial URL) and UDP destinations.

Nothing here may stop the recording: a port that vanishes (USB adapter
pulled) is closed and reopened with backoff, a destination that refuses is
counted, and a line slower than the frames drops whole messages rather than
blocking or tearing them (the receiver sees a gap in `seq`).
"""
from __future__ import annotations

import errno
import logging
import socket
import time
from dataclasses import dataclass

from processing.core.address import split_host_port

from .backoff import Backoff
from .config import OutputConfig

log = logging.getLogger("recorderd.sinks")

SERIAL_BACKLOG_BYTES = 4096  # queued beyond what the OS took; more than this drops messages
REOPEN_MAX_S = 10.0  # longest wait between attempts to reopen a port or resolve a name
UDP_REPORT_S = 60.0  # a destination whose sends keep failing is logged at most this often
# systemd's IPAddressDeny= refuses a send with EPERM: the destination was added to the config
# without re-running the installer, which writes its IPAddressAllow= (docs/DEPLOY.md)
EPERM_HINT = ": not allowed by the unit's IPAddressAllow=; re-run tools/install-device"


@dataclass(frozen=True)
class SinkStats:
    sent: int  # messages handed to the OS
    dropped: int  # messages not sent (line too slow, port absent)
    errors: int
    bytes: int


class SerialSink:
    def __init__(self, url: str, baud: int, *, clock=time.monotonic):
        self.url, self.baud = url, baud
        self._port = None
        self._pending = bytearray()
        self._retry = Backoff(REOPEN_MAX_S, clock)
        self.sent = self.dropped = self.errors = self.bytes = 0
        self._open()

    def _open(self) -> bool:
        import serial  # pyserial: only when a serial output is configured

        try:
            self._port = serial.serial_for_url(self.url, baudrate=self.baud, timeout=0,
                                               write_timeout=0)
        except (serial.SerialException, OSError, ValueError) as e:
            self._port = None
            if self._retry.failed():
                log.warning("serial %s: %s; retrying", self.url, e)
            return False
        self._retry.succeeded()
        self._pending[:] = b"\0"  # a delimiter first: the receiver's next message is whole
        log.info("serial %s open at %d baud", self.url, self.baud)
        return True

    def send(self, wire: bytes) -> None:
        self.send_many([wire])

    def send_many(self, wires: list[bytes]) -> None:
        """Queue whole messages and write them in one call (one system call per period)."""
        if self._port is None and (not self._retry.due() or not self._open()):
            self.dropped += len(wires)
            return
        for wire in wires:
            if len(self._pending) > SERIAL_BACKLOG_BYTES:
                self.flush()  # a burst (the frames held while the decoder acquired)
                if len(self._pending) > SERIAL_BACKLOG_BYTES or self._port is None:
                    self.dropped += 1
                    continue
            self._pending += wire
            self.sent += 1
        self.flush()

    def flush(self) -> None:
        if self._port is None or not self._pending:
            return
        try:
            n = self._port.write(bytes(self._pending)) or 0
        except Exception as e:  # SerialException, OSError: the adapter went away
            self.errors += 1
            log.warning("serial %s failed (%s); reopening", self.url, e)
            self.close()
            self._retry.pause()
            return
        self.bytes += n
        del self._pending[:n]

    def close(self) -> None:
        if self._port is not None:
            try:
                self._port.close()
            except Exception:
                pass
            self._port = None

    def stats(self) -> SinkStats:
        return SinkStats(self.sent, self.dropped, self.errors, self.bytes)


class UdpSink:
    """One datagram per message to each destination. A name that does not resolve (the
    network is not up yet at boot, a typo in DNS) is retried with backoff, never raised:
    recording must not wait for the network."""

    def __init__(self, destinations: tuple[str, ...], *, clock=time.monotonic):
        self._dest = [_UdpDestination(d, clock) for d in destinations]
        self.sent = self.dropped = self.errors = self.bytes = 0

    def send(self, wire: bytes) -> None:
        self.send_many([wire])

    def send_many(self, wires: list[bytes]) -> None:
        for d in self._dest:
            if d.sock is None and not d.resolve():
                self.dropped += len(wires)
                continue
            for wire in wires:  # one message per datagram
                try:
                    self.bytes += d.sock.sendto(wire, d.addr)
                    self.sent += 1
                except OSError as e:  # refused, unreachable, buffer full: count it, carry on
                    self.errors += 1
                    d.failed(e)

    def close(self) -> None:
        for d in self._dest:
            d.close()

    def stats(self) -> SinkStats:
        return SinkStats(self.sent, self.dropped, self.errors, self.bytes)


class _UdpDestination:
    def __init__(self, spec: str, clock):
        self.spec = spec
        self.host, self.port = split_host_port(spec)  # checked when the config was read
        self.sock, self.addr = None, None
        self._retry = Backoff(REOPEN_MAX_S, clock)
        self._clock = clock
        self._failures, self._reported = 0, None  # failed sends since the last log line

    def failed(self, e: OSError) -> None:
        """A send failed: said at the first failure, then at most every UDP_REPORT_S (a
        receiver not listening fails every other send: one line per frame would flood)."""
        self._failures += 1
        now = self._clock()
        if self._reported is None or now - self._reported >= UDP_REPORT_S:
            hint = EPERM_HINT if e.errno == errno.EPERM else ""
            log.warning('output.udp "%s": %d send(s) failed (%s%s); frames to it are lost while '
                        "it fails", self.spec, self._failures, e.strerror or e, hint)
            self._reported, self._failures = now, 0

    def resolve(self) -> bool:
        if not self._retry.due():
            return False
        try:
            info = socket.getaddrinfo(self.host, self.port, type=socket.SOCK_DGRAM)[0]
        except (socket.gaierror, UnicodeError) as e:
            if self._retry.failed():
                log.warning('output.udp "%s": cannot resolve (%s); retrying', self.spec,
                            getattr(e, "strerror", None) or e)
            return False
        s = socket.socket(info[0], socket.SOCK_DGRAM)
        s.setblocking(False)
        self.sock, self.addr = s, info[4]
        self._retry.succeeded()
        log.info('output.udp "%s": sending to %s', self.spec, info[4][0])
        return True

    def close(self) -> None:
        if self.sock is not None:
            self.sock.close()
        self.sock = None


class Outputs:
    """All configured sinks behind one `send`."""

    def __init__(self, cfg: OutputConfig):
        self.sinks = []
        if cfg.serial:
            self.sinks.append(SerialSink(cfg.serial, cfg.baud))
        if cfg.udp:
            self.sinks.append(UdpSink(cfg.udp))

    def send(self, wire: bytes) -> None:
        self.send_many([wire])

    def send_many(self, wires: list[bytes]) -> None:
        for s in self.sinks:
            s.send_many(wires)

    def close(self) -> None:
        for s in self.sinks:
            s.close()
