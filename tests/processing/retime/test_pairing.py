import json

import numpy as np
import pytest

from processing.errors import InputError, MocapError
from processing.retime.pairing import pair, peaks_map, read_peaks, write_peaks


def test_strict_pairing_refuses_unequal_counts_in_one_line():
    with pytest.raises(MocapError, match=r"^cannot pair peaks: the keyed object has 3, the sensor 4; "
                                         r"edit the peaks file \(--peaks\) or use --method dtw$"):
        pair([1, 2, 3], [1, 2, 3, 4])


def test_in_order_pairs_the_first_ones():
    a, b = pair([3, 1, 2], [1.5, 2.5, 3.5, 4.5], "in-order")
    assert a.tolist() == [1, 2, 3] and b.tolist() == [1.5, 2.5, 3.5]


def test_map_moves_peak_keys_onto_sensor_peaks_linear_between_and_shifts_outside():
    tm = peaks_map(np.array([1.0, 2.0, 4.0]), np.array([1.5, 3.0, 4.0]))
    assert np.allclose(tm(np.array([1.0, 2.0, 4.0])), [1.5, 3.0, 4.0])  # keys at peaks
    assert tm(np.array([1.5]))[0] == pytest.approx(2.25)  # linear redistribution
    assert tm(np.array([0.2]))[0] == pytest.approx(0.7)  # before the first: the first shift, slope 1
    assert tm(np.array([5.0]))[0] == pytest.approx(5.0)  # after the last: the last shift
    one = peaks_map(np.array([1.0]), np.array([1.4]))
    assert np.allclose(one(np.array([0.0, 3.0])), [0.4, 3.4])


def test_crossed_pairs_are_refused():
    with pytest.raises(MocapError, match="same order on both curves"):
        peaks_map(np.array([1.0, 1.0]), np.array([1.0, 2.0]))


def test_peaks_file_round_trip_and_user_edits(tmp_path):
    f = tmp_path / "p.json"
    write_peaks(f, "hand", "s3", [1.0, 2.0], [1.1, 2.2, 3.3], {"threshold_g": 0.4})
    doc = json.loads(f.read_text())
    doc["sensor_peaks_s"].remove(3.3)  # the user deletes a peak from hitting the sensor
    f.write_text(json.dumps(doc))
    a, b = read_peaks(f)
    assert a.tolist() == [1.0, 2.0] and b.tolist() == [1.1, 2.2]
    f.write_text('{"format": "something else"}')
    with pytest.raises(InputError, match="not a peaks file"):
        read_peaks(f)
    f.write_text('{"format": "linein-mocap-peaks", "object_peaks_s": "x"}')
    with pytest.raises(InputError, match="must be lists of seconds"):
        read_peaks(f)
