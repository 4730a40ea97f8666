"""The status LED: the daemon's health as a blink pattern on an LED the board already has.

A body-worn Pi has no screen; its activity LED (`/sys/class/leds/ACT` on a
Raspberry Pi 4/5, `led0` on older kernels) can say what `STATUS=` says:

    recording   a short blink every 2 s       all well
    no_sync     slow even blink, 1 Hz         audio, but no sync on the input
    disk_full   double blink every 2 s        audio arriving, not written
    error       fast flicker, 5 Hz            no audio: device gone or failing
    starting    steady on
    stopping    off

Three layers: `PATTERNS` and `level_at()` are pure (which level at which time);
`SysfsLed` is the thin writer (trigger "none", brightness, the old trigger
restored on close); `StatusLed` is the thread that plays a pattern, fed by the
daemon's status callback (`Service.add_status_listener(led.on_status)`). Off by
default: `led.name = ""`. A missing or unwritable LED is one warning and then
silence; it never stops the recording.
"""
from __future__ import annotations

import logging
import os
import sys
import threading
import time
from dataclasses import dataclass
from typing import Callable, Protocol

from .status import Health, Status

log = logging.getLogger("recorderd.led")

# (level, duration in ms) segments, repeated. Periods of 1-2 s are readable at a
# glance; blink counts and duty cycles differ so no two states look alike.
Pattern = tuple[tuple[int, int], ...]
PATTERNS: dict[Health, Pattern] = {
    Health.RECORDING: ((1, 100), (0, 1900)),
    Health.NO_SYNC: ((1, 500), (0, 500)),
    Health.DISK_FULL: ((1, 150), (0, 200), (1, 150), (0, 1500)),
    Health.ERROR: ((1, 100), (0, 100)),
    Health.STARTING: ((1, 1000),),
    Health.STOPPING: ((0, 1000),),
}


@dataclass(frozen=True)
class LedSettings:
    name: str = ""  # LED under sysfs_dir, e.g. "ACT"; "" = no LED
    sysfs_dir: str = "/sys/class/leds"


def period_ms(pattern: Pattern) -> int:
    return sum(d for _, d in pattern)


def level_at(pattern: Pattern, t_ms: float) -> tuple[int, float]:
    """The pattern's level at time t_ms (from the pattern's start, repeating) and the ms
    until the level next changes (inf for a constant pattern)."""
    if len({lv for lv, _ in pattern}) == 1:
        return pattern[0][0], float("inf")
    period = period_ms(pattern)
    t = t_ms % period
    edges = 0
    for i, (lv, d) in enumerate(pattern):
        if t < edges + d:
            left = edges + d - t
            # Merge following segments of the same level (wrapping round the period).
            j = (i + 1) % len(pattern)
            while pattern[j][0] == lv:
                left += pattern[j][1]
                j = (j + 1) % len(pattern)
            return lv, left
        edges += d
    return pattern[0][0], float(pattern[0][1])  # t == period after rounding


class Led(Protocol):
    def set(self, on: bool) -> None: ...
    def close(self) -> None: ...


class SysfsLed:
    """/sys/class/leds/NAME: trigger set to "none" while we drive it, restored on close."""

    def __init__(self, name: str, sysfs_dir: str = "/sys/class/leds"):
        self.path = os.path.join(sysfs_dir, name)
        if not os.path.isdir(self.path):
            have = sorted(os.listdir(sysfs_dir)) if os.path.isdir(sysfs_dir) else []
            raise OSError(f"{self.path}: no such LED; have: {', '.join(have) or 'none'}")
        trig = self._read("trigger")
        # The kernel lists all triggers with the active one in brackets.
        self._old_trigger = next((w[1:-1] for w in trig.split() if w.startswith("[")), "none")
        try:
            self._max = int(self._read("max_brightness")) or 1
        except (OSError, ValueError):
            self._max = 1
        self._write("trigger", "none")
        self._on: bool | None = None

    def _read(self, leaf: str) -> str:
        with open(os.path.join(self.path, leaf)) as f:
            return f.read().strip()

    def _write(self, leaf: str, value: str) -> None:
        with open(os.path.join(self.path, leaf), "w") as f:
            f.write(value)

    def set(self, on: bool) -> None:
        if on != self._on:
            self._write("brightness", str(self._max if on else 0))
            self._on = on

    def close(self) -> None:
        try:
            self._write("brightness", "0")
            self._write("trigger", self._old_trigger)
        except OSError as e:
            log.warning("status LED: cannot restore %s: %s", self.path, e)


class StatusLed:
    """Plays PATTERNS[health] on an LED in its own thread. `show()` is thread-safe."""

    def __init__(self, led: Led | None, *, patterns: dict[Health, Pattern] = PATTERNS,
                 clock: Callable[[], float] = time.monotonic):
        self._led = led
        self._patterns = patterns
        self._clock = clock
        self._health = Health.STARTING
        self._since = clock()
        self._wake = threading.Event()
        self._stop = False
        self._thread = None
        if led is not None:
            self._thread = threading.Thread(target=self._run, name="status-led", daemon=True)
            self._thread.start()

    @classmethod
    def from_settings(cls, s: LedSettings) -> "StatusLed":
        if not s.name:
            return cls(None)
        try:
            return cls(SysfsLed(s.name, s.sysfs_dir))
        except OSError as e:  # wrong name, no permission: warn once, record anyway
            log.warning("status LED off: %s", e)
            return cls(None)

    @property
    def health(self) -> Health:
        return self._health

    def show(self, health: Health) -> None:
        if health != self._health:
            self._health, self._since = health, self._clock()
            self._wake.set()

    def on_status(self, status: Status) -> None:
        """The daemon's status callback."""
        self.show(status.health)

    def _run(self) -> None:
        while not self._stop:
            self._wake.clear()
            pattern = self._patterns[self._health]
            on, left_ms = level_at(pattern, (self._clock() - self._since) * 1000.0)
            try:
                self._led.set(bool(on))
            except OSError as e:
                log.warning("status LED off: %s", e)
                return
            self._wake.wait(None if left_ms == float("inf") else left_ms / 1000.0)

    def close(self) -> None:
        self._stop = True
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        if self._led is not None:
            self._led.close()


def main(argv: list[str] | None = None) -> int:
    """`python -m recorderd.led NAME [HEALTH] [--seconds S]`: show a pattern on a real LED,
    to find which LED is which and what each state looks like (needs write access)."""
    import argparse

    p = argparse.ArgumentParser(prog="python -m recorderd.led", description=main.__doc__)
    p.add_argument("name", help="LED under --sysfs-dir, e.g. ACT (see ls /sys/class/leds)")
    p.add_argument("health", nargs="?", default="recording", choices=[h.value for h in Health])
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--sysfs-dir", default=LedSettings.sysfs_dir)
    a = p.parse_args(argv)
    try:
        led = StatusLed(SysfsLed(a.name, a.sysfs_dir))
    except OSError as e:
        print(f"recorderd.led: error: {e}", file=sys.stderr)
        return 2
    led.show(Health(a.health))
    try:
        time.sleep(a.seconds)
    except KeyboardInterrupt:
        pass
    led.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
