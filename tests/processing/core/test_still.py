import numpy as np
from hypothesis import given, settings, strategies as st

from processing.core.still import StillSettings, still_intervals, still_mask

S = StillSettings()


@settings(max_examples=30, deadline=None)
@given(st.floats(1.0, 3.0), st.floats(0.5, 2.0), st.integers(0, 1000))
def test_finds_a_hold_between_moves(hold_s, start_s, seed):
    rng = np.random.default_rng(seed)
    t = np.arange(0, start_s + hold_s + 2.0, 1 / 60)
    x = np.sin(3 * t)[:, None] * np.ones(3)  # moving
    h = (t >= start_s) & (t < start_s + hold_s)
    x[h] = 0.3
    x += 1e-3 * rng.standard_normal(x.shape)
    iv = still_intervals(t, still_mask(t, x, 1.0, S), S)
    assert len(iv) == 1
    a, b = iv[0]
    assert start_s <= a < start_s + S.window_s / 2 + S.trim_s + 0.05
    assert start_s + hold_s - S.window_s / 2 - S.trim_s - 0.05 < b <= start_s + hold_s


def test_no_interval_in_constant_motion_and_never_across_a_gap():
    t = np.arange(0, 5, 1 / 60)
    assert still_intervals(t, still_mask(t, np.sin(2 * t)[:, None], 1.0, S), S) == []
    seq = np.arange(len(t))
    seq[150:] += 30  # frames lost at 2.5 s
    m = still_mask(t, np.zeros((len(t), 3)), 1.0, S, seq)
    iv = still_intervals(t, m, S)
    assert len(iv) == 2 and iv[0][1] < t[150] and iv[1][0] > t[149]


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 60), st.integers(1, 25), st.integers(0, 2**32 - 1))
def test_moving_mean_is_scipys_uniform_filter(n, w, seed):
    """The device's numpy window mean equals scipy.ndimage's, edges and even widths included."""
    from scipy.ndimage import uniform_filter1d

    from processing.core.still import moving_mean
    z = np.random.default_rng(seed).normal(size=(n, 3))
    np.testing.assert_allclose(moving_mean(z, w), uniform_filter1d(z, w, axis=0, mode="nearest"),
                               rtol=0, atol=1e-12)
