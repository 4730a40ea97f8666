import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from processing.errors import InputError
from processing.retime import accel


def test_second_difference_is_exact_on_a_quadratic():
    t = np.arange(50) * 0.02
    pos = np.stack([3 * t**2, -t**2 + t, np.full_like(t, 2.0)], axis=1)
    a = accel.second_difference(pos, 0.02)
    assert np.allclose(a, [6.0, -2.0, 0.0])


def test_object_magnitude_in_g_and_units():
    t = np.arange(20) * 0.01
    pos_cm = np.stack([0.5 * 981 * t**2 * 100 / 100, 0 * t, 0 * t], axis=1)  # 9.81 m/s^2 in cm
    g = accel.object_magnitude(pos_cm, 0.01, unit_m=0.01)
    assert np.allclose(g, 9.81 / accel.G_MPS2)


def test_predicted_sensor_magnitude_equals_eq21_of_the_specific_force():
    rng = np.random.default_rng(1)
    t = np.arange(200) / 60
    pos = np.stack([np.sin(3 * t), np.cos(2 * t), 0.3 * np.sin(7 * t)], axis=1)
    a_g = accel.second_difference(pos, 1 / 60) / accel.G_MPS2
    f_world = a_g + [0, 0, 1]  # specific force: +1 g up at rest (SIGNAL.md)
    f_sensor = Rotation.random(len(t), random_state=2).inv().apply(f_world)  # any orientation
    assert np.allclose(accel.predicted_sensor_magnitude(pos, 1 / 60, 1.0, [0, 0, 1]),
                       accel.sensor_magnitude(f_sensor))
    assert rng is not None


def test_sensor_at_rest_reads_zero_and_shape_is_checked():
    assert np.allclose(accel.sensor_magnitude(np.tile([0.0, 0.6, 0.8], (5, 1))), 0)
    with pytest.raises(InputError, match=r"\(n, 3\)"):
        accel.sensor_magnitude(np.zeros((4, 2)))


def test_resample_uniform():
    t = np.array([0.0, 0.1, 0.25, 0.3])
    grid, v = accel.resample_uniform(t, 2 * t, 20.0)
    assert np.allclose(grid, [0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3])
    assert np.allclose(v, 2 * grid)
