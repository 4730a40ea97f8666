"""Runs: where a boolean mask holds without a break, and the gap-free stretches of a
frame sequence that filters may run over (numpy only)."""
from __future__ import annotations

import numpy as np


def true_runs(mask) -> tuple[np.ndarray, np.ndarray]:
    """(starts, stops): each run of True values is mask[start:stop]."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    edges = np.flatnonzero(m[1:] != m[:-1])
    return edges[::2], edges[1::2]


def longest_run(mask) -> slice:
    """The longest stretch of consecutive True values (the first, on a tie)."""
    starts, stops = true_runs(mask)
    if not len(starts):
        return slice(0, 0)
    k = int(np.argmax(stops - starts))
    return slice(int(starts[k]), int(stops[k]))


def runs(seq: np.ndarray) -> list[slice]:
    """Slices of consecutive seq (a gap is any step other than +1)."""
    cut = np.flatnonzero(np.diff(np.asarray(seq)) != 1) + 1
    edges = np.concatenate([[0], cut, [len(seq)]])
    return [slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:]) if b > a]
