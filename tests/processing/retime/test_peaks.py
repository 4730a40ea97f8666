import numpy as np
import pytest

from processing.errors import MocapError
from processing.retime.peaks import PeakSettings, find_peaks


def bumps(t, centres, widths, heights):
    return sum(h * np.exp(-0.5 * ((t - c) / w) ** 2) for c, w, h in zip(centres, widths, heights))


def test_finds_sharp_peaks_at_their_times():
    t = np.arange(0, 5, 1 / 60)
    g = 0.05 + bumps(t, [0.8, 2.1, 3.9], [0.04, 0.05, 0.03], [1.0, 0.7, 1.4])
    pk = find_peaks(g, 60.0)
    assert np.allclose(pk.time_s, [0.8, 2.1, 3.9], atol=1 / 60)


def test_threshold_and_epsilon_reject_low_and_flat_maxima():
    t = np.arange(0, 5, 1 / 60)
    g = bumps(t, [1.0, 2.5, 4.0], [0.04, 0.6, 0.04], [1.0, 1.0, 0.2])  # sharp, flat, low
    pk = find_peaks(g, 60.0, PeakSettings(threshold_g=0.5))
    assert np.allclose(pk.time_s, [1.0], atol=1 / 60)  # the flat one fails eq. 20's slope change
    both = find_peaks(g, 60.0, PeakSettings(threshold_g=0.1, epsilon_g_per_s=0.0))
    assert both.time_s.size == 3


def test_no_peak_above_threshold_is_one_clear_line():
    g = np.sin(np.linspace(0, 6, 300)) ** 2
    with pytest.raises(MocapError, match=r"^sensor: no acceleration peak above the threshold 5 g .*lower --threshold$"):
        find_peaks(g, 60.0, PeakSettings(threshold_g=5.0), name="sensor")


def test_default_threshold_keeps_the_strongest_peak():
    rng = np.random.default_rng(0)
    g = np.abs(rng.normal(0, 1, 600))
    g[300] = 30
    assert 300 in find_peaks(g, 60.0).index
