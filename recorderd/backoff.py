"""One retry schedule for whatever the daemon reopens: the capture device, the serial port, a
UDP destination that does not resolve. The wait doubles from REOPEN_FIRST_S up to a limit."""
from __future__ import annotations

import time
from typing import Callable

REOPEN_FIRST_S = 0.25  # first wait after a failure: a replugged USB device is back about then


class Backoff:
    def __init__(self, max_s: float, clock: Callable[[], float] = time.monotonic,
                 first_s: float = REOPEN_FIRST_S):
        self.first_s, self.max_s = first_s, max_s
        self._clock, self._next, self._wait = clock, 0.0, first_s
        self.wait_s = first_s  # the wait the last failure asked for

    def due(self) -> bool:
        """The wait after the last failure is over (a clock-driven caller asks this)."""
        return self._clock() >= self._next

    def failed(self) -> bool:
        """Wait `wait_s` before the next try, and longer after the next failure; True on the
        first failure of a run (log it then, not at every try)."""
        first = self._wait == self.first_s
        self.wait_s = self._wait
        self.pause()
        self._wait = min(self._wait * 2, self.max_s)
        return first

    def pause(self) -> None:
        """No try before the current wait is over."""
        self._next = self._clock() + self._wait

    def succeeded(self) -> None:
        self._wait = self.wait_s = self.first_s
