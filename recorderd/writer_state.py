"""The segment writer's failure state and its queue items: one object each, named transitions.

Writing fails in two independent ways, so the state has two parts:

    I/O errors (EIO, read-only...):
        OK --error--> FAILING --segment started--> RETRYING --error--> HELD
        HELD --synced--> FAILING        (one new segment per sync interval while failing)
        FAILING / RETRYING --resumed--> OK   (a segment written and synced again)
    A full disk (ENOSPC, below segments.min_free_mb):
        not full --full--> full --space back--> not full

Only the writer thread changes it; `status()` reads `error` and `disk_full`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum


class Io(Enum):
    OK = "ok"
    FAILING = "failing"  # the last write, sync or segment start failed
    RETRYING = "retrying"  # a new segment was started while failing, since the last sync
    HELD = "held"  # ... and it failed too: no new segment before the next sync


@dataclass
class WriterFailure:
    io: Io = Io.OK
    error: str = ""  # the I/O error writing fails with: the first of its run ("" when it works)
    errors: int = 0  # I/O errors so far (not full-disk ones)
    disk_full: bool = False
    _logged: set = field(default_factory=set)  # (what, errno) logged since writing last worked

    # --- transitions ------------------------------------------------------------------
    def io_error(self, message: str) -> None:
        if self.io in (Io.OK, Io.RETRYING):  # the cause; what closing the segment hits after
            self.error = message  # it (a failed rename...) is only its consequence
        self.errors += 1
        self.io = Io.HELD if self.io in (Io.RETRYING, Io.HELD) else Io.FAILING

    def segment_started(self) -> None:
        if self.io is Io.FAILING:
            self.io = Io.RETRYING

    def synced(self) -> None:
        if self.io in (Io.RETRYING, Io.HELD):
            self.io = Io.FAILING

    def resumed(self) -> None:
        self.io, self.error = Io.OK, ""
        self._logged.clear()

    def full(self) -> bool:
        """The disk is full; True the first time (log it)."""
        first = not self.disk_full
        self.disk_full = True
        return first

    def space_back(self) -> bool:
        """Room again; True if the disk was full (log it)."""
        was, self.disk_full = self.disk_full, False
        return was

    # --- questions --------------------------------------------------------------------
    @property
    def failing(self) -> bool:
        return self.io is not Io.OK

    @property
    def may_start_segment(self) -> bool:
        return not self.disk_full and self.io is not Io.HELD

    def first_report(self, key) -> bool:
        """True the first time `key` is reported since writing last worked (log it once)."""
        if key in self._logged:
            return False
        self._logged.add(key)
        return True


# --- what the capture thread (and the decoder) send the writer -------------------------

@dataclass(frozen=True)
class Audio:
    data: bytes
    t_mono: float  # CLOCK_MONOTONIC of the first frame
    t_wall: float


@dataclass(frozen=True)
class Gap:
    frames: int  # lost before the next audio: written as silence
    t_mono: float
    t_wall: float


@dataclass(frozen=True)
class Rotate:
    pass


@dataclass(frozen=True)
class Stop:
    pass


@dataclass(frozen=True)
class DecodeState:
    """What the sidecars say about decoding: the calibration in use (from the next segment on)
    and the decoder's polarity decision (noted in the current segment when it changes)."""
    calibration: dict | None  # {identity, payload}, None with decoding off
    polarity: dict | None  # {stream_frame, inverted, certain, reversals}, None before a decision
