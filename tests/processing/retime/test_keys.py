import json

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from processing.errors import InputError, MocapError
from processing.retime.keys import Channel, KeyedAnimation, read_keys, write_keys


def anim():
    t = np.array([0.0, 0.3, 0.7, 1.2])
    return KeyedAnimation({"hand": {"location_x": Channel(t, np.array([0, 1.0, 0.5, 2.0]), "cubic"),
                                    "location_z": Channel(t, np.array([1, 1.5, 1.0, 1.2]), "linear"),
                                    "rotation_euler_x": Channel(t[:2], np.array([0.0, 90.0]), "linear")}},
                          unit_m=0.01, up="y")


def test_cubic_is_the_natural_spline_linear_is_linear_and_ends_hold():
    a = anim()
    t = np.linspace(-0.5, 1.5, 41)
    pos = a.position("hand", t)
    inside = (t >= 0) & (t <= 1.2)
    ref = CubicSpline([0, 0.3, 0.7, 1.2], [0, 1, 0.5, 2], bc_type="natural")(t[inside])
    assert np.allclose(pos[inside, 0], ref)
    assert np.allclose(pos[:, 2], np.interp(t, [0, 0.3, 0.7, 1.2], [1, 1.5, 1.0, 1.2]))
    assert np.all(pos[:, 1] == 0)  # no location_y channel
    assert pos[0, 0] == pytest.approx(0) and pos[-1, 0] == pytest.approx(2.0)


def test_round_trip_and_retime_moves_every_channel(tmp_path):
    write_keys(tmp_path / "k.json", anim())
    back = read_keys(tmp_path / "k.json")
    assert back.unit_m == 0.01 and back.up == "y"
    assert np.allclose(back.objects["hand"]["location_x"].values, [0, 1, 0.5, 2])
    moved = back.retimed(lambda t: 2 * t + 1)
    assert np.allclose(moved.objects["hand"]["rotation_euler_x"].times, [1.0, 1.6])
    assert moved.objects["hand"]["location_z"].interpolation == "linear"


@pytest.mark.parametrize("doc, message", [
    ({"format": "x"}, "not a key file"),
    ({"format": "linein-mocap-keys", "version": 2}, "version 2; expected 1"),
    ({"format": "linein-mocap-keys", "version": 1, "up": "w", "objects": {}}, "up = 'w'"),
    ({"format": "linein-mocap-keys", "version": 1, "objects": {}}, "no objects"),
    ({"format": "linein-mocap-keys", "version": 1,
      "objects": {"o": {"location_x": {"keys": [[1, 0], [0.5, 1]]}}}}, "strictly increasing"),
    ({"format": "linein-mocap-keys", "version": 1,
      "objects": {"o": {"location_x": {"interpolation": "bezier", "keys": [[0, 0]]}}}}, "linear or cubic"),
])
def test_bad_key_files(tmp_path, doc, message):
    f = tmp_path / "k.json"
    f.write_text(json.dumps(doc))
    with pytest.raises(InputError, match=message):
        read_keys(f)


def test_unknown_object_and_object_without_position():
    with pytest.raises(MocapError, match=r"no object named 'foot' in the keys \(objects: hand\)"):
        anim().position("foot", np.zeros(3))
    a = KeyedAnimation({"cam": {"focal": Channel(np.array([0.0, 1.0]), np.array([1.0, 2.0]))}})
    with pytest.raises(MocapError, match="has no location_x/y/z channel"):
        a.position("cam", np.zeros(3))


@pytest.mark.parametrize("frame_time, n", [(0.0333333, 51), (0.0083333, 1247), (0.016667, 192),
                                           (0.0333333, 18001), (1 / 24, 12)])
def test_the_key_grid_of_a_bvh_ends_on_its_last_frame_whatever_the_frame_time_rounding(frame_time, n):
    from processing.bvh import Joint, Motion
    from processing.retime.keys import object_path_from_bvh

    root = Joint("Root", -1, np.zeros(3), ("Xposition", "Yposition", "Zposition"))
    m = Motion([root], frame_time, np.zeros((n, 3)))
    path = object_path_from_bvh(m, "Root", 60.0)
    end = path.t0_s + (len(path.position) - 1) / 60.0
    # never short of the last frame by more than the rounding; past it by the rounding, or by less than a step
    # where the frame rate does not divide 60 Hz
    assert m.times[-1] - 1e-3 < end < m.times[-1] + 1 / 60.0
    if abs(round(60 * frame_time * (n - 1)) - 60 * frame_time * (n - 1)) < 0.01:
        assert end - m.times[-1] < 1e-3
