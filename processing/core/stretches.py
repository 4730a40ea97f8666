"""Copies of many equal-length stretches of one 1-D array, as rows.

`y[starts[:, None] + np.arange(width)]` builds an index array as large as the
copy; indexing the rows of a window view copies the same samples without it.
numpy's `sliding_window_view` gives that view too, but checks its arguments
at a cost (~20 us a call) that matters when the device decodes every period.
"""
from __future__ import annotations

import numpy as np


def stretches(y: np.ndarray, starts: np.ndarray, width: int) -> np.ndarray:
    """(len(starts), width): y[s: s + width] for each start s (all within y)."""
    shape = (max(len(y) - width + 1, 0), width)
    if y.flags.c_contiguous:  # the cheapest view: straight on y's memory
        rows = np.ndarray(shape, y.dtype, buffer=y, strides=(y.itemsize, y.itemsize))
    else:
        rows = np.lib.stride_tricks.as_strided(y, shape, (y.strides[0],) * 2, writeable=False)
    return rows[starts]
