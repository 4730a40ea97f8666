"""Faults in the audio: the quick test for a filled gap finds exactly the runs a scan finds."""
from __future__ import annotations

import numpy as np
from hypothesis import given, strategies as st

from processing.core.faults import has_run


def longest_true_run(mask) -> int:
    best = run = 0
    for v in mask:
        run = run + 1 if v else 0
        best = max(best, run)
    return best


@given(st.lists(st.booleans(), max_size=200), st.integers(1, 120))
def test_has_run_is_a_scan_for_the_longest_run(mask, length):
    m = np.array(mask, bool)
    assert has_run(m, length) == (longest_true_run(m) >= length)


@given(st.integers(0, 300), st.integers(1, 150), st.integers(2, 150))
def test_one_run_in_a_long_mask(at, run, length):
    m = np.zeros(500, bool)
    m[at: at + run] = True
    assert has_run(m, length) == (min(run, 500 - at) >= length)
