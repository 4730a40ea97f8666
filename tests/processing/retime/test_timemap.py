import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from processing.errors import InputError, MocapError
from processing.retime.timemap import TimeMap, from_path, read_csv, strictly_increasing, with_confidence, write_csv


@given(st.lists(st.floats(-100, 100), min_size=2, max_size=200))
@settings(max_examples=60, deadline=None)
def test_strictly_increasing_is_minimal_and_increasing(v):
    v = np.array(v)
    out = strictly_increasing(v, 1e-3)
    assert np.all(np.diff(out) >= 1e-3 - 1e-9)
    assert np.all(out >= v - 1e-9)
    if np.all(np.diff(v) >= 1e-3):
        assert np.allclose(out, v)


def test_from_path_of_a_staircase_is_monotone_and_near_it():
    i = np.repeat(np.arange(100), 2)[:199]
    j = np.arange(199) // 1  # slope 2 staircase
    p = np.stack([i, j], axis=1)
    tm = from_path(p, 60.0, 1.0, 2.0)
    assert np.all(np.diff(tm.dst_s) > 0)
    assert tm.src_s[0] == 1.0
    assert np.allclose(tm(np.array([1.5])), 2.0 + 1.0, atol=0.03)


def test_inverse_and_extrapolation():
    tm = TimeMap(np.array([0.0, 1.0, 2.0]), np.array([0.5, 1.0, 3.0]), np.full(3, np.nan))
    t = np.linspace(-1, 3, 21)
    assert np.allclose(tm.inverse(tm(t)), t)
    assert tm(np.array([-1.0]))[0] == pytest.approx(-0.5)  # slope 1 outside


def test_confidence_high_when_curves_agree_low_when_not():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(300, 1))
    tm = TimeMap(np.arange(300) / 60, np.arange(300) / 60, np.full(300, np.nan))
    same = with_confidence(tm, x, x, 60, 0, 0)
    other = with_confidence(tm, x, rng.normal(size=(300, 1)), 60, 0, 0)
    assert same.confidence.min() > 0.99 and other.confidence.max() < 0.5


def test_csv_round_trip_and_bad_file(tmp_path):
    tm = TimeMap(np.array([0.0, 0.5, 1.0]), np.array([0.2, 0.9, 1.3]), np.array([0.8, 0.8, np.nan]))
    write_csv(tmp_path / "m.csv", tm)
    back = read_csv(tmp_path / "m.csv")
    assert np.allclose(back.dst_s, tm.dst_s) and np.isnan(back.confidence[-1])
    (tmp_path / "bad.csv").write_text("a,b\n1,2\n")
    with pytest.raises(InputError, match="not a time map CSV"):
        read_csv(tmp_path / "bad.csv")
    with pytest.raises(MocapError, match="strictly increasing"):
        TimeMap(np.array([0.0, 1.0]), np.array([1.0, 1.0]), np.zeros(2))


def test_csv_is_what_the_csv_module_writes(tmp_path):
    """The vectorised writer keeps the file as it was: CRLF rows, %.6f times, empty unknown confidence."""
    import csv
    import io

    rng = np.random.default_rng(2)
    src = np.cumsum(rng.uniform(1e-4, 0.05, 500)) - 0.3
    tm = TimeMap(src, np.cumsum(rng.uniform(1e-4, 0.05, 500)), np.where(rng.random(500) < 0.3, np.nan, rng.random(500)))
    write_csv(tmp_path / "m.csv", tm)
    f = io.StringIO(newline="")
    w = csv.writer(f)
    w.writerow(["key_time_s", "performance_time_s", "confidence"])
    for a, b, c in zip(tm.src_s, tm.dst_s, tm.confidence):
        w.writerow([f"{a:.6f}", f"{b:.6f}", "" if np.isnan(c) else f"{c:.3f}"])
    assert (tmp_path / "m.csv").read_bytes() == f.getvalue().encode()
