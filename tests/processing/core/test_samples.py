"""PCM bytes -> float32, shared by the WAV reader and the device: exact on known values."""
from __future__ import annotations

import numpy as np
from hypothesis import given, strategies as st

from processing.core.samples import int24_to_int32, split_channels, to_float32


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


@given(st.lists(st.tuples(st.integers(-(1 << 15), (1 << 15) - 1), st.integers(-(1 << 15), (1 << 15) - 1)),
                min_size=1, max_size=64),
       st.sampled_from(["int16", "int32", "float32", "float64"]), st.booleans())
def test_split_channels_is_the_scaled_columns(pairs, dtype, strided):
    """The decoder's input, channel by channel: exactly what scaling the
    interleaved samples to float32 gives, for every kind of block."""
    block = np.array(pairs, np.int64)
    if dtype == "int32":
        block = block << 16 | (block & 0xFFFF)  # all 32 bits in use
    block = block.astype(dtype) if dtype.startswith("int") else (block / 32768).astype(dtype)
    if strided:
        block = np.repeat(block, 2, axis=0)[::2]
    want = np.empty(block.shape, np.float32)
    if block.dtype.kind == "i":
        np.multiply(block, np.float32(1.0 / (1 << (8 * block.dtype.itemsize - 1))), out=want, casting="unsafe")
    else:
        want[:] = block
    out = np.full((2, len(block)), np.nan, np.float32)
    split_channels(block, out)
    assert np.array_equal(out, want.T)
