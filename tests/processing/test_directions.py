import numpy as np
import pytest

from processing.directions import HEADER, Directions, read_directions, write_directions
from processing.errors import InputError


def test_round_trip_and_header(tmp_path):
    rng = np.random.default_rng(0)
    n = 20
    d = rng.standard_normal((n, 5, 3))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    q = rng.standard_normal((n, 5, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    x = Directions(np.arange(n) + 3, np.arange(n) / 60, d, np.abs(rng.standard_normal((n, 5))), q,
                   {"method": "pitch-roll"})
    write_directions(tmp_path / "d.csv", x)
    first = [ln for ln in (tmp_path / "d.csv").read_text().splitlines() if not ln.startswith("#")][0]
    assert first.split(",")[:5] == ["seq", "time_s", "s1_dx", "s1_dy", "s1_dz"]
    assert first.split(",")[17:19] == ["s1_dyn", "s2_dyn"] and first.split(",")[22:26] == \
        ["s1_qw", "s1_qx", "s1_qy", "s1_qz"]
    y = read_directions(tmp_path / "d.csv")
    np.testing.assert_array_equal(y.seq, x.seq)
    np.testing.assert_allclose(y.direction, d, atol=1e-6)
    np.testing.assert_allclose(y.quat, q, atol=1e-6)
    assert y.meta == {"method": "pitch-roll"} and len(HEADER) == 2 + 15 + 5 + 20


def test_not_a_directions_csv(tmp_path):
    (tmp_path / "x.csv").write_text("seq,time_s,s1_x\n0,0,0\n")
    with pytest.raises(InputError, match=r"x.csv: not a directions CSV \(lacks s1_dx"):
        read_directions(tmp_path / "x.csv")


def _level(conf, meta=None) -> Directions:
    """Every limb level along x, with the given confidences (n, 5)."""
    n = len(conf)
    d = np.zeros((n, 5, 3))
    d[..., 0] = 1
    q = np.zeros((n, 5, 4))
    q[..., 0] = 1
    return Directions(np.arange(n), np.arange(n) / 60, d, np.zeros((n, 5)), q, meta or {}, conf=conf)


def test_confidence_keeps_its_digits_where_it_is_small(tmp_path):
    # the per-sensor confidence of a natural walk has a median of ~0.02-0.05: with three decimals
    # it kept one or two digits, and its ranks (against an error, say) many ties
    conf = np.geomspace(1e-4, 0.05, 30).reshape(6, 5)
    write_directions(tmp_path / "d.csv", _level(conf))
    np.testing.assert_allclose(read_directions(tmp_path / "d.csv").conf, conf, rtol=0.01)


def test_a_sensor_not_worn_is_nan_and_named(tmp_path):
    from processing.directions import only_worn

    x = _level(np.ones((4, 5)), {"method": "pitch-roll"})
    write_directions(tmp_path / "d.csv", only_worn(x, [0, 1, 2]))
    y = read_directions(tmp_path / "d.csv")
    assert y.meta["unused_sensors"] == ["s4", "s5"]
    assert np.isnan(y.direction[:, 3:]).all() and np.isnan(y.quat[:, 3:]).all()
    assert np.isnan(y.conf[:, 3:]).all() and np.isnan(y.dyn[:, 3:]).all()
    np.testing.assert_array_equal(y.conf[:, :3], 1.0)
    assert ",NaN," in (tmp_path / "d.csv").read_text() and "nan" not in (tmp_path / "d.csv").read_text()
    assert only_worn(x, range(5)) is x
