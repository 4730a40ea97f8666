import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from processing.calibfile import read_range, read_session, write_board, write_session
from processing.core.calibration import RangeCalibration
from processing.errors import InputError


def cal():
    rng = np.random.default_rng(0)
    return RangeCalibration(rng.uniform(-0.1, 0.1, 15), rng.uniform(0.2, 0.5, 15), "ellipsoid", 0.0004)


def test_board_and_session_round_trip(tmp_path):
    c = cal()
    write_board(tmp_path / "b.toml", c, "range.wav")
    got, src = read_range(tmp_path / "b.toml")
    assert src == "range.wav" and got.method == "ellipsoid" and got.residual_g == c.residual_g
    np.testing.assert_array_equal(got.offset, c.offset)
    np.testing.assert_array_equal(got.gain, c.gain)
    Ms = Rotation.random(5, random_state=1).as_matrix()
    pose = {"method": "wahba", "pose_a_s": [0.5, 1.8], "pose_b_s": [3.2, 4.8],
            "sensor": [{"mounting": M.tolist(), "angle_deg": 90.0, "residual_deg": 0.01} for M in Ms]}
    write_session(tmp_path / "s.toml", c, "range.wav", pose)
    c2, Ms2, p2 = read_session(tmp_path / "s.toml")
    np.testing.assert_array_equal(Ms2, Ms)
    np.testing.assert_array_equal(c2.gain, c.gain)
    assert read_range(tmp_path / "s.toml")[0].method == "ellipsoid"  # a session also holds the range
    assert got.slot_timing is None and c2.slot_timing is None  # not measured: not written


def test_a_measured_slot_timing_is_kept_by_board_and_session(tmp_path):
    from dataclasses import replace
    c = replace(cal(), slot_timing=0.0)
    write_board(tmp_path / "b.toml", c, "range.wav")
    assert read_range(tmp_path / "b.toml")[0].slot_timing == 0.0
    pose = {"method": "wahba", "pose_a_s": [0.5, 1.8], "pose_b_s": [3.2, 4.8],
            "sensor": [{"mounting": np.eye(3).tolist(), "angle_deg": 90.0, "residual_deg": 0.0}] * 5}
    write_session(tmp_path / "s.toml", c, "range.wav", pose)
    assert read_session(tmp_path / "s.toml")[0].slot_timing == 0.0


@pytest.mark.parametrize("edit, message", [
    (lambda s: "this is [not toml", r"not a valid TOML calibration file"),
    (lambda s: s.replace('kind = "linein-mocap board"', 'kind = "something"'),
     r"kind = 'something'; expected a board calibration"),
    (lambda s: s.replace('method = "ellipsoid"', 'method = "magic"'),
     r"method = 'magic'; expected one of ellipsoid, minmax, ellipsoid-cross"),
    (lambda s: s[:s.rindex("[[sensor]]")], r"4 \[\[sensor\]\] tables; this board has 5 sensors"),
    (lambda s: s.replace("gain = [", "gain = [1.0, ", 1), r"sensor 1 gain must be a list of 3 numbers"),
    (lambda s: s.replace("offset = [", 'offset = ["a", ', 1), r"sensor 1 offset must be a list of 3 numbers"),
    (lambda s: s.replace('method = "ellipsoid"', 'method = "ellipsoid"\nslot_timing = 2'),
     r"slot_timing = 2; expected a number from 0 \(every input at the cycle's start\) to 1"),
])
def test_malformed_board_files_are_one_line_errors(tmp_path, edit, message):
    p = tmp_path / "b.toml"
    write_board(p, cal(), "r.wav")
    p.write_text(edit(p.read_text()))
    with pytest.raises(InputError, match=message) as e:
        read_range(p)
    assert "\n" not in str(e.value)
