import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from processing.errors import MocapError
from processing.retime.features import KINDS, FeatureSettings, features


def curve(n=600, seed=0):
    rng = np.random.default_rng(seed)
    return np.abs(np.convolve(rng.normal(size=n + 40), np.ones(9) / 9, "same")[20:20 + n]) + 0.01


@pytest.mark.parametrize("kind", KINDS)
@given(k=st.floats(0.05, 20.0))
@settings(max_examples=15, deadline=None)
def test_features_ignore_a_constant_amplitude_factor(kind, k):
    h = curve()
    f = FeatureSettings(kind=kind)
    assert np.allclose(features(h, 60, f), features(k * h, 60, f), atol=1e-6)


def test_slowly_varying_factor_changes_features_little_but_raw_a_lot():
    h = curve(1200)
    k = np.linspace(0.5, 2.0, h.size) ** 2  # a speed ratio 0.5 -> 2 acts as r^2 on accelerations
    a, b = features(h, 60)[:, 0], features(k * h, 60)[:, 0]
    assert np.corrcoef(a, b)[0, 1] > 0.95
    assert np.corrcoef(h, k * h)[0, 1] < 0.8


def test_unknown_kind():
    with pytest.raises(MocapError, match="unknown DTW feature 'raw'"):
        features(curve(), 60, FeatureSettings(kind="raw"))


@given(k=st.floats(0.05, 20.0))
@settings(max_examples=15, deadline=None)
def test_the_signed_column_ignores_a_constant_factor_and_keeps_the_sign(k):
    rng = np.random.default_rng(1)
    s = np.convolve(rng.normal(size=640), np.ones(9) / 9, "same")[20:620]
    a, b = features(np.abs(s), 60, signed=s), features(np.abs(k * s), 60, signed=k * s)
    assert a.shape[1] == 3 and np.allclose(a, b, atol=1e-6)
    flipped = features(np.abs(s), 60, signed=-s)
    assert np.allclose(flipped[:, :2], a[:, :2]) and np.corrcoef(flipped[:, 2], a[:, 2])[0, 1] < -0.99
