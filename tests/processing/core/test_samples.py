"""PCM bytes -> float32, shared by the WAV reader and the device: exact on known values."""
from __future__ import annotations

import numpy as np
from hypothesis import given, strategies as st

from processing.core.samples import int24_to_int32, to_float32


@given(st.lists(st.integers(-(1 << 23), (1 << 23) - 1), min_size=1, max_size=64))
def test_int24_round_trip(values):
    v = np.array(values, "<i4")
    packed = v.view(np.uint8).reshape(-1, 4)[:, :3].tobytes()
    assert np.array_equal(int24_to_int32(packed), v)


def test_full_scale_of_each_format():
    two = np.array([[-1.0, 0.5]], "<f4")
    assert np.array_equal(to_float32(two.tobytes(), 32, True, 2), two)
    assert np.array_equal(to_float32(np.array([-32768, 16384], "<i2").tobytes(), 16, False, 2), two)
    assert np.array_equal(to_float32(np.array([-(1 << 31), 1 << 30], "<i4").tobytes(), 32, False, 2), two)
    packed = np.array([-(1 << 23), 1 << 22], "<i4").view(np.uint8).reshape(-1, 4)[:, :3].tobytes()
    assert np.array_equal(to_float32(packed, 24, False, 2), two)
