"""The daemon's health as one small read-only object, for the journal, systemd and an LED.

`Service(on_status=callback)` calls `callback(status)` about once a second and
at every change of `health`; with `daemon.status_file` set, the same object is
written there as JSON (atomically) for a process that is not the daemon, e.g.
an LED driver: read `health` and map it to a colour/blink pattern.
"""
from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass
from enum import Enum


class Health(str, Enum):
    STARTING = "starting"  # not yet a period on disk
    RECORDING = "recording"  # audio arriving and being written (and, with decode, in sync)
    NO_SYNC = "no_sync"  # recording, but the decoder sees no sync signal (board off? jack out?)
    DISK_FULL = "disk_full"  # audio arriving, NOT being written (below segments.min_free_mb)
    ERROR = "error"  # no audio (the device is gone or failing, being reopened), or audio not
    # being written (the disk is failing, being retried; or the writer thread died): see `error`
    STOPPING = "stopping"


@dataclass(frozen=True)
class Status:
    health: Health
    segment: str  # segment being written, "" if none
    free_mb: float
    overruns: int
    overrun_frames: int
    frames_written: int
    frames_dropped: int  # captured but not written (disk full or failing)
    decoded_hz: float | None  # frames per second leaving the decoder (None: decode off)
    locked: bool | None  # decoder in sync (None: decode off)
    error: str  # the last error, "" if none
    uptime_s: float

    def line(self) -> str:
        """The one-line summary for sd_notify STATUS= and the log."""
        parts = [self.health.value.replace("_", " "),
                 f"segment {self.segment or '-'}", f"{self.free_mb:.0f} MB free",
                 f"{self.overruns} overruns"]
        if self.frames_dropped:
            parts.append(f"{self.frames_dropped} frames not written")
        if self.decoded_hz is not None:
            parts.append(f"{self.decoded_hz:.1f} frames/s")
        if self.error:
            parts.append(self.error)
        return ", ".join(parts)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["health"] = self.health.value
        return d


def health_of(*, device_ok: bool, ready: bool, disk_full: bool, locked: bool | None,
              writer_ok: bool = True) -> Health:
    """`writer_ok`: the segment writer's thread is alive and its last write/sync worked."""
    if not device_ok or not writer_ok:
        return Health.ERROR
    if disk_full:
        return Health.DISK_FULL
    if not ready:
        return Health.STARTING
    if locked is False:
        return Health.NO_SYNC
    return Health.RECORDING


def write_status_file(path: str, status: Status) -> None:
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(status.to_dict(), f)
    os.replace(tmp, path)
