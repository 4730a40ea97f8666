"""Faults a recorder puts in the audio: clipping, and gaps it filled with a constant.

Both are judged per cycle from the samples around the cycle only, so a frame
is flagged the same way however the stream was cut into blocks.
"""
from __future__ import annotations

import numpy as np

CLIP_LEVEL = 0.999  # of full scale: a sample this large may have been clipped
# Identical consecutive samples over more than one and a half slots are a
# filled gap, not a signal: a very quiet recorder can hold one level for a
# whole slot, but the multiplexer moves on to the next input after it.
GAP_SLOTS = 1.5
MIN_GAP_RUN = 12  # samples, whatever the slot length


def clip_positions(x: np.ndarray, x0: int) -> np.ndarray:
    """Absolute indices of the samples of x (n, 2), starting at x0, that may have clipped."""
    return np.flatnonzero((np.abs(x) >= CLIP_LEVEL).any(axis=1)) + x0


def gap_run(slot_samples: float) -> int:
    """Identical samples in a row that make a filled gap, for a slot length."""
    return max(MIN_GAP_RUN, int(np.ceil(GAP_SLOTS * slot_samples)))


def cycle_faults(x: np.ndarray, x0: int, clips: np.ndarray, starts: np.ndarray,
                 ends: np.ndarray, mux_col: int, run: int = MIN_GAP_RUN):
    """Which cycles [starts, ends) (absolute samples) hold a clipped sample
    (`clips`: sorted absolute positions), and which a filled gap on the
    multiplexer channel (`run` identical samples in a row). x (n, 2) starts
    at absolute x0 and holds `run` samples beyond the windows on either side."""
    clipped = _hits(clips, clips + 1, starts, ends) if len(clips) else np.zeros(len(starts), bool)
    lo = max(int(np.floor(starts.min())) - x0 - run, 0)
    hi = min(int(np.ceil(ends.max())) - x0 + run, len(x))
    y = x[lo:hi, mux_col]
    equal = y[1:] == y[:-1]
    gap = np.zeros(len(starts), bool)
    if not has_run(equal, run - 1):  # the common case, told in a few passes over booleans
        return clipped, gap
    # Runs of equal neighbours; a clipped run is clipping, not a gap.
    same = np.flatnonzero(equal)
    same = same[np.abs(y[same + 1]) < CLIP_LEVEL]
    if len(same) >= run - 1:
        brk = np.flatnonzero(np.diff(same) != 1)
        first = np.concatenate([[0], brk + 1])
        last = np.concatenate([brk, [len(same) - 1]])
        long = last - first + 1 >= run - 1
        if long.any():
            g0 = same[first[long]] + lo + x0
            g1 = same[last[long]] + 2 + lo + x0
            gap = _hits(g0, g1, starts, ends)
    return clipped, gap


def has_run(mask: np.ndarray, length: int) -> bool:
    """Does `mask` hold `length` True values in a row? Each pass ANDs the
    mask with itself shifted, doubling the run a True stands for."""
    if np.count_nonzero(mask) < length:  # one pass, and all a short block (the device's) needs
        return False
    covered = 1  # a True in `mask` now stands for this many in a row
    while covered < length and len(mask):
        step = min(covered, length - covered)
        mask = mask[:-step] & mask[step:]
        covered += step
    return bool(mask.any())


def _hits(a: np.ndarray, b: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """For each window [starts, ends): does any interval [a, b) (sorted) overlap it?"""
    k = np.searchsorted(a, ends, side="left")  # intervals starting before the window ends
    last_end = np.concatenate([[-np.inf], np.maximum.accumulate(b)])[k]
    return last_end > starts
