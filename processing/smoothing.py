"""Savitzky-Golay smoothing of per-frame series, never across a gap in `seq` (thesis 5.1).

The filter fits a polynomial of degree `order` over `width` frames around each frame;
unlike a moving average it keeps the height of peaks (thesis fig. 9). Each run of
consecutive `seq` is filtered on its own; a run shorter than the window is filtered
with the longest odd window that fits, or left as it is when even that is too short.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .core.runs import runs


@dataclass(frozen=True)
class Smoothing:
    width: int = 9  # frames (odd): 0.15 s at 60 Hz
    order: int = 3

    def __post_init__(self):
        if self.width < 3 or self.width % 2 == 0:
            raise ValueError(f"smoothing width must be an odd number of frames >= 3, not {self.width}")
        if not 0 <= self.order < self.width:
            raise ValueError(f"smoothing order must be between 0 and width-1 ({self.width - 1}), "
                             f"not {self.order}")

    @classmethod
    def parse(cls, text: str) -> "Smoothing":
        """'W,ORDER' as given on the command line."""
        try:
            w, o = (int(p) for p in text.split(","))
        except ValueError:
            raise ValueError(f"--smooth expects WIDTH,ORDER (two integers, e.g. 9,3), not {text!r}") from None
        return cls(w, o)


def smooth(seq: np.ndarray, x: np.ndarray, s: Smoothing = Smoothing()) -> np.ndarray:
    """x (n, ...) smoothed along axis 0 within each gap-free run of seq."""
    from scipy.signal import savgol_filter  # scipy.signal takes a third of a second to import

    x = np.asarray(x, float)
    out = x.copy()
    for r in runs(seq):
        n = r.stop - r.start
        w = min(s.width, n if n % 2 else n - 1)
        if w <= s.order:
            continue
        out[r] = savgol_filter(x[r], w, s.order, axis=0, mode="interp")
    return out
