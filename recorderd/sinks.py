"""Where encoded frames go: a serial port (a pyserial URL) and UDP destinations.

Nothing here may stop the recording: a port that vanishes (USB adapter
pulled) is closed and reopened with backoff, a destination that refuses is
counted, and a line slower than the frames drops whole messages rather than
blocking or tearing them (the receiver sees a gap in `seq`).
"""
from __future__ import annotations

import logging
import socket
import time
from dataclasses import dataclass

from .config import OutputConfig
from .errors import SinkError

log = logging.getLogger("recorderd.sinks")

SERIAL_BACKLOG_BYTES = 4096  # queued beyond what the OS took; more than this drops messages
REOPEN_FIRST_S, REOPEN_MAX_S = 0.5, 10.0


@dataclass(frozen=True)
class SinkStats:
    sent: int  # messages handed to the OS
    dropped: int  # messages not sent (line too slow, port absent)
    errors: int
    bytes: int


class SerialSink:
    def __init__(self, url: str, baud: int, *, clock=time.monotonic):
        self.url, self.baud, self._clock = url, baud, clock
        self._port = None
        self._pending = bytearray()
        self._next_open = 0.0
        self._backoff = REOPEN_FIRST_S
        self.sent = self.dropped = self.errors = self.bytes = 0
        self._open()

    def _open(self) -> bool:
        import serial  # pyserial: only when a serial output is configured

        try:
            self._port = serial.serial_for_url(self.url, baudrate=self.baud, timeout=0,
                                               write_timeout=0)
        except (serial.SerialException, OSError, ValueError) as e:
            self._port = None
            self._next_open = self._clock() + self._backoff
            if self._backoff == REOPEN_FIRST_S:
                log.warning("serial %s: %s; retrying", self.url, e)
            self._backoff = min(self._backoff * 2, REOPEN_MAX_S)
            return False
        self._backoff = REOPEN_FIRST_S
        self._pending[:] = b"\0"  # a delimiter first: the receiver's next message is whole
        log.info("serial %s open at %d baud", self.url, self.baud)
        return True

    def send(self, wire: bytes) -> None:
        self.send_many([wire])

    def send_many(self, wires: list[bytes]) -> None:
        """Queue whole messages and write them in one call (one system call per period)."""
        if self._port is None and (self._clock() < self._next_open or not self._open()):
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
            self._next_open = self._clock() + self._backoff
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


def parse_host_port(s: str) -> tuple[str, int]:
    host, _, port = s.rpartition(":")
    return host.strip("[]"), int(port)


class UdpSink:
    def __init__(self, destinations: tuple[str, ...]):
        self._dest = []
        for d in destinations:
            host, port = parse_host_port(d)
            try:
                info = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)[0]
            except socket.gaierror as e:
                raise SinkError(f'output.udp "{d}": cannot resolve ({e.strerror})') from None
            s = socket.socket(info[0], socket.SOCK_DGRAM)
            s.setblocking(False)
            self._dest.append((s, info[4]))
        self.sent = self.dropped = self.errors = self.bytes = 0

    def send(self, wire: bytes) -> None:
        self.send_many([wire])

    def send_many(self, wires: list[bytes]) -> None:
        for s, addr in self._dest:
            for wire in wires:  # one message per datagram
                try:
                    self.bytes += s.sendto(wire, addr)
                    self.sent += 1
                except OSError:  # refused, unreachable, buffer full: count it, carry on
                    self.errors += 1

    def close(self) -> None:
        for s, _ in self._dest:
            s.close()
        self._dest = []

    def stats(self) -> SinkStats:
        return SinkStats(self.sent, self.dropped, self.errors, self.bytes)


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
