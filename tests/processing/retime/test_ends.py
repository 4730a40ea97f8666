"""Held end poses (processing/retime/ends.py): how much each end of the keys gets."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from processing.errors import MocapError
from processing.retime.ends import REST_SPEED_MPS, STILL_G, held_ends, rest_s

R = 60.0


def _curve(rest0: int, moving: int, rest1: int, level: float = 0.5) -> np.ndarray:
    return np.r_[np.zeros(rest0), np.full(moving, level), np.zeros(rest1)]


def test_rest_is_measured_from_each_end():
    start, end = rest_s(_curve(30, 60, 12), R)
    assert start == pytest.approx(30 / R, abs=4 / R) and end == pytest.approx(12 / R, abs=4 / R)
    assert rest_s(np.full(50, STILL_G / 2), R) == (50 / R, 50 / R)  # never moves: rest throughout


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 60), st.integers(0, 60), st.integers(0, 60), st.integers(0, 60),
       st.floats(0.0, 1.0), st.floats(0.0, 1.0), st.floats(0.05, 1.0))
def test_held_ends_stay_within_the_cap_and_the_performances_rest(k0, k1, p0, p1, v0, v1, cap_s):
    """Never more than the cap, never more than the performance's rest at that end, and none
    where the performance ends moving."""
    keys, perf = _curve(k0, 120, k1), _curve(p0, 150, p1)
    # positions whose end speeds are v0, v1 m/s (unit_m 1)
    position = np.zeros((len(keys), 3))
    position[1, 0], position[-1, 0] = v0 / R, position[-2, 0] + v1 / R
    h = held_ends(position, 1.0, keys, perf, R, cap_s, "still")
    rest = rest_s(perf, R)
    for end in (0, 1):
        assert 0 <= h[end] <= round(cap_s * R)
        assert h[end] <= round(rest[end] * R) + 1
        if rest[end] == 0:
            assert h[end] == 0
    assert held_ends(position, 1.0, keys, perf, R, cap_s, "always") == (round(cap_s * R),) * 2
    assert held_ends(position, 1.0, keys, perf, R, cap_s, "never") == (0, 0)


def test_moving_keys_get_the_performances_rest_resting_keys_only_a_clearly_longer_one():
    perf = _curve(20, 150, 24)
    moving = np.zeros((120, 3))
    moving[:, 0] = np.arange(120) * 2 * REST_SPEED_MPS / R  # moving at both ends
    still = np.zeros((120, 3))
    h = held_ends(moving, 1.0, _curve(0, 120, 0), perf, R, 0.5)  # the rest, less half the 0.1 s window
    assert 16 <= h[0] <= 20 and 20 <= h[1] <= 24
    assert held_ends(moving, 1.0, _curve(0, 120, 0), perf, R, 0.2) == (12, 12)  # the cap
    # the keys rest as long as the performance does at both ends: the stop is in them already
    assert held_ends(still, 1.0, _curve(20, 80, 24), perf, R, 0.5) == (0, 0)
    # the performance rests more than 1.5x longer at the end: the difference is held
    h = held_ends(still, 1.0, _curve(20, 90, 10), perf, R, 0.5)
    assert h[0] == 0 and 10 <= h[1] <= 16


def test_unknown_hold():
    with pytest.raises(MocapError, match="held ends 'often'"):
        held_ends(np.zeros((5, 3)), 1.0, np.zeros(5), np.zeros(5), R, 0.5, "often")


def test_a_rest_longer_than_the_keys_own_by_more_than_open_is_cut():
    """matched_span: the performance's rest at an end beyond the keys' own (at the motion's pace)
    is cut to keep_s when it exceeds open_s; within open_s, or with a side that never moves,
    the performance is matched whole."""
    from processing.retime.ends import matched_span
    r = 60.0

    def curve(rest0, move, rest1):
        return np.r_[np.zeros(int(rest0 * r)), np.full(int(move * r), 0.5), np.zeros(int(rest1 * r))]

    keys = curve(0.2, 4.0, 0.5)
    assert matched_span(keys, curve(0.3, 4.0, 0.8), r, 0.5, 0.3) == (0, int(5.1 * r))  # 0.3 s more: kept
    i0, i1 = matched_span(keys, curve(0.3, 4.0, 3.5), r, 0.5, 0.3)  # 3 s more rest at the end
    assert i0 == 0 and (i1 - int(4.3 * r)) / r == pytest.approx(0.5 + 0.3, abs=0.05)
    i0, i1 = matched_span(keys, curve(2.0, 8.0, 1.0), r, 0.5, 0.3)  # twice as slow: the keys' rests count double
    assert (i0 / r, (int(11 * r) - i1) / r) == (pytest.approx(2.0 - 0.4 - 0.3, abs=0.05), 0.0)
    assert matched_span(np.zeros(300), curve(0.3, 1.0, 3.0), r, 0.5, 0.3) == (0, int(4.3 * r))
