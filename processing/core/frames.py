"""Decoded frames: one per multiplexer cycle (SIGNAL.md, "What decoding must give").

Held column-wise as arrays so that a whole take is one object and slicing,
masking and concatenation stay vectorised.
"""
from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from .layout import N_VALUES


@dataclass
class Frames:
    seq: np.ndarray  # int64, cycle number since the recording's start, lost cycles counted
    time_s: np.ndarray  # float64, start of slot 0 on the audio sample clock
    values: np.ndarray  # float64 (n, 15): level of input i minus the reference, WAV full scale
    locked: np.ndarray  # bool: cycle timed from sync edges (False: flywheel/no sync)
    clipped: np.ndarray  # bool: a sample of the cycle hit full scale
    suspect: np.ndarray  # bool: interpolated, torn by a gap, or otherwise not trustworthy
    # bool: decoded before the polarity was settled (it may be half a cycle off
    # and negated); None when built: all False
    polarity_uncertain: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.polarity_uncertain is None:
            self.polarity_uncertain = np.zeros(len(self.seq), bool)

    @classmethod
    def empty(cls) -> "Frames":
        return cls(
            seq=np.zeros(0, np.int64),
            time_s=np.zeros(0),
            values=np.zeros((0, N_VALUES)),
            locked=np.zeros(0, bool),
            clipped=np.zeros(0, bool),
            suspect=np.zeros(0, bool),
            polarity_uncertain=np.zeros(0, bool),
        )

    def __len__(self) -> int:
        return len(self.seq)

    @property
    def good(self) -> np.ndarray:
        """Frames fit to use as measurements."""
        return self.locked & ~self.clipped & ~self.suspect

    def __getitem__(self, index) -> "Frames":
        return Frames(**{f.name: getattr(self, f.name)[index] for f in fields(self)})

    @classmethod
    def concat(cls, parts: "list[Frames]") -> "Frames":
        parts = [p for p in parts if len(p)]
        if not parts:
            return cls.empty()
        if len(parts) == 1:  # the common case when streaming: no copy
            return parts[0]
        return cls(**{f.name: np.concatenate([getattr(p, f.name) for p in parts])
                      for f in fields(cls)})

    def equals(self, other: "Frames") -> bool:
        return all(np.array_equal(getattr(self, f.name), getattr(other, f.name), equal_nan=True)
                   if getattr(self, f.name).dtype.kind == "f"
                   else np.array_equal(getattr(self, f.name), getattr(other, f.name))
                   for f in fields(self))
