"""Runs of True in a boolean mask: where a condition holds without a break."""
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
