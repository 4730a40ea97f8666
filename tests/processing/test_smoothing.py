import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from processing.smoothing import Smoothing, smooth


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 4), st.lists(st.floats(-3, 3), min_size=5, max_size=5))
def test_polynomials_up_to_the_order_pass_unchanged(half, coef):
    s = Smoothing(2 * half + 3, 3)
    t = np.linspace(-1, 1, 80)
    y = np.polyval(coef[:4], t)
    np.testing.assert_allclose(smooth(np.arange(80), y, s), y, atol=1e-9)


def test_never_smooths_across_a_gap():
    seq = np.concatenate([np.arange(50), np.arange(60, 110)])
    y = np.concatenate([np.zeros(50), np.ones(50)])
    out = smooth(seq, y, Smoothing(9, 2))
    np.testing.assert_allclose(out, y, atol=1e-12)
    # the same step without the gap is smeared
    assert np.abs(smooth(np.arange(100), y, Smoothing(9, 2)) - y).max() > 0.05


def test_short_runs_and_bad_settings():
    out = smooth(np.array([0, 1, 5]), np.array([1.0, 2.0, 3.0]), Smoothing(9, 3))
    np.testing.assert_allclose(out, [1, 2, 3])
    with pytest.raises(ValueError, match="odd number of frames >= 3, not 8"):
        Smoothing(8, 2)
    with pytest.raises(ValueError, match=r"--smooth expects WIDTH,ORDER \(two integers, e.g. 9,3\), not '9'"):
        Smoothing.parse("9")
    with pytest.raises(ValueError, match=r"order must be between 0 and width-1 \(4\), not 5"):
        Smoothing.parse("5,5")
