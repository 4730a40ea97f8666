"""End to end on synthetic cases with a known time warp (conftest.py)."""
import dataclasses

import numpy as np
import pytest

from processing.errors import MocapError
from processing.retime.keys import object_path_from_keys
from processing.retime.pipeline import RetimeSettings, make_curves, retime, sensor_smooth_s

from retime_synth import make_case


def run(case, settings=RetimeSettings(), given=None):
    path = object_path_from_keys(case.anim, "hand", settings.rate_hz)
    curves = make_curves(path.position, path.t0_s, path.unit_m, path.up, case.sensor_t, case.sensor_f,
                         settings.rate_hz, sensor_smooth_s(path.key_times, settings))
    res = retime(curves, settings, given)
    return res, np.abs(res.time_map(case.key_s) - case.true_s) * 60  # frames at 60 fps


@pytest.mark.parametrize("seed, a, scale", [(0, (0.2, -0.1, 0.05), 1.1), (1, (-0.3, 0.1, 0.0), 0.9)])
def test_dtw_returns_keys_to_their_true_times(seed, a, scale):
    res, err = run(make_case(seed=seed, a=a, scale=scale))
    assert np.median(err) < 1.5 and np.percentile(err, 95) < 5
    assert np.all(np.diff(res.time_map.dst_s) > 0)
    assert np.nanmin(res.time_map.confidence) >= 0


def test_unchanged_timing_stays_put(case):
    _, err = run(make_case(a=(0.0, 0.0, 0.0), scale=1.0))
    assert np.median(err) < 1.0


def test_anchored_dtw_passes_through_the_given_pairs(case):
    pairs = (np.array([2.0]), np.array([float(np.interp(2.0, case.key_s, case.true_s))]))
    res, err = run(case, RetimeSettings(anchor_peaks=True), given=pairs)
    assert res.time_map(pairs[0])[0] == pytest.approx(pairs[1][0], abs=1.5 / 60)
    assert np.median(err) < 1.5


def test_the_thesis_method_with_correct_peaks_is_exact_at_them(case):
    obj = np.array([1.0, 2.5, 4.0, 6.0])
    sen = np.interp(obj, case.key_s, case.true_s)
    res, err = run(case, RetimeSettings(method="peaks"), given=(obj, sen))
    assert np.allclose(res.time_map(obj), sen)
    assert np.median(err) < 10  # linear between peaks: the warp's curvature is lost


def test_thesis_method_unpairable_and_outside_messages(case):
    with pytest.raises(MocapError, match="cannot pair peaks"):
        run(case, RetimeSettings(method="peaks"), given=(np.array([1.0, 2.0]), np.array([1.0])))
    with pytest.raises(MocapError, match=r"^keys outside the performance: the keys' 0.00-\d+\.\d+ s map to -"):
        run(case, RetimeSettings(method="peaks"), given=(np.array([2.0]), np.array([0.5])))


def test_unknown_method():
    with pytest.raises(MocapError, match="retime method 'best'"):
        run(make_case(), dataclasses.replace(RetimeSettings(), method="best"))
