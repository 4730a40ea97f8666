"""Faults a recorder puts in the audio: clipping and gaps it filled with a constant.

Both are judged per cycle on the cycle's own window of samples, so a frame is
flagged the same way however the stream was cut into blocks.
"""
from __future__ import annotations

import numpy as np

CLIP_LEVEL = 0.999  # of full scale: a sample this large may have been clipped
# This many identical consecutive samples are a filled gap, not a signal: with
# any hiss at all, even 16-bit samples repeat a few times in a row at most.
GAP_RUN = 12


def clipped(win: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """win: (n, W, channels) samples; inside: (n, W) which belong to the cycle."""
    return ((np.abs(win).max(axis=2) >= CLIP_LEVEL) & inside).any(axis=1)


def filled_gap(y: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """Rows of y (n, W) that hold GAP_RUN or more identical samples in a row
    (a clipped run is not a gap: `clipped` reports it)."""
    rep = (y[:, 1:] == y[:, :-1]) & inside[:, 1:] & (np.abs(y[:, 1:]) < CLIP_LEVEL)
    c = np.concatenate([np.zeros((len(y), 1), np.int32), np.cumsum(rep, axis=1, dtype=np.int32)],
                       axis=1)
    run = GAP_RUN - 1  # repeated pairs in a run of GAP_RUN samples
    if c.shape[1] <= run:
        return np.zeros(len(y), bool)
    return (c[:, run:] - c[:, :-run] == run).any(axis=1)
