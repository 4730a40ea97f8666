"""Gap-free runs of a frame sequence: the stretches filters may run over (numpy only)."""
from __future__ import annotations

import numpy as np


def runs(seq: np.ndarray) -> list[slice]:
    """Slices of consecutive seq (a gap is any step other than +1)."""
    cut = np.flatnonzero(np.diff(np.asarray(seq)) != 1) + 1
    edges = np.concatenate([[0], cut, [len(seq)]])
    return [slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:]) if b > a]
