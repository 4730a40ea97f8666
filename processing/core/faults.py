"""Faults a recorder puts in the audio: clipping, and gaps it filled with a constant.

Both are judged per cycle from the samples around the cycle only, so a frame
is flagged the same way however the stream was cut into blocks.
"""
from __future__ import annotations

import numpy as np

CLIP_LEVEL = 0.999  # of full scale: a sample this large may have been clipped
# This many identical consecutive samples are a filled gap, not a signal: with
# any hiss at all, even 16-bit samples repeat a few times in a row at most.
GAP_RUN = 12


def clip_positions(x: np.ndarray, x0: int) -> np.ndarray:
    """Absolute indices of the samples of x (n, 2), starting at x0, that may have clipped."""
    return np.flatnonzero((np.abs(x) >= CLIP_LEVEL).any(axis=1)) + x0


def cycle_faults(x: np.ndarray, x0: int, clips: np.ndarray, starts: np.ndarray,
                 ends: np.ndarray, mux_col: int):
    """Which cycles [starts, ends) (absolute samples) hold a clipped sample
    (`clips`: sorted absolute positions), and which a filled gap on the
    multiplexer channel. x (n, 2) starts at absolute x0 and holds GAP_RUN
    samples beyond the windows on either side."""
    clipped = _hits(clips, clips + 1, starts, ends) if len(clips) else np.zeros(len(starts), bool)
    lo = max(int(np.floor(starts.min())) - x0 - GAP_RUN, 0)
    hi = min(int(np.ceil(ends.max())) - x0 + GAP_RUN, len(x))
    y = x[lo:hi, mux_col]
    # Runs of equal neighbours; a clipped run is clipping, not a gap.
    same = np.flatnonzero(y[1:] == y[:-1])
    same = same[np.abs(y[same + 1]) < CLIP_LEVEL]
    gap = np.zeros(len(starts), bool)
    if len(same) >= GAP_RUN - 1:
        brk = np.flatnonzero(np.diff(same) != 1)
        first = np.concatenate([[0], brk + 1])
        last = np.concatenate([brk, [len(same) - 1]])
        long = last - first + 1 >= GAP_RUN - 1
        if long.any():
            g0 = same[first[long]] + lo + x0
            g1 = same[last[long]] + 2 + lo + x0
            gap = _hits(g0, g1, starts, ends)
    return clipped, gap


def _hits(a: np.ndarray, b: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """For each window [starts, ends): does any interval [a, b) (sorted) overlap it?"""
    k = np.searchsorted(a, ends, side="left")  # intervals starting before the window ends
    last_end = np.concatenate([[-np.inf], np.maximum.accumulate(b)])[k]
    return last_end > starts
