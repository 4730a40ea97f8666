"""sd_notify, hand-rolled: the protocol is one datagram of `KEY=value` lines to the AF_UNIX
socket named by $NOTIFY_SOCKET (a leading '@' means the abstract namespace). A
dependency would buy nothing but another package on the device.

Without $NOTIFY_SOCKET every call is a no-op, so the daemon runs the same way
under systemd, by hand and in tests.
"""
from __future__ import annotations

import logging
import os
import socket

log = logging.getLogger("recorderd.sdnotify")


class Notifier:
    def __init__(self, env: dict | None = None):
        env = os.environ if env is None else env
        addr = env.get("NOTIFY_SOCKET", "")
        self._addr = ("\0" + addr[1:]) if addr.startswith("@") else addr
        self._sock = None
        if self._addr:
            self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
            # Never block the capture loop: a datagram socket whose reader is slow (its queue
            # holds only ~10 messages) would otherwise stall sendto and lose audio.
            self._sock.setblocking(False)
        usec = env.get("WATCHDOG_USEC", "")
        pid = env.get("WATCHDOG_PID", "")
        mine = not pid or pid == str(os.getpid())
        # Ping at half the timeout, as sd_watchdog_enabled(3) recommends.
        self.watchdog_interval_s = int(usec) / 2e6 if usec.isdigit() and mine else None

    @property
    def enabled(self) -> bool:
        return self._sock is not None

    def send(self, *lines: str) -> bool:
        if self._sock is None:
            return False
        try:
            self._sock.sendto("\n".join(lines).encode(), self._addr)
            return True
        except OSError as e:  # systemd gone or its queue full: drop it, never fatal
            log.debug("sd_notify failed: %s", e)
            return False

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None
