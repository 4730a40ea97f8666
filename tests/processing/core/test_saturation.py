"""Which readings are not values: a clipped cycle's sensor at its rail, not the whole cycle."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from processing.core.saturation import CLIPPED_SENSOR_G, clipped_sensors


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 2 ** 31 - 1))
def test_only_the_clipped_cycles_sensors_beyond_the_limit_are_left_out(seed):
    rng = np.random.default_rng(seed)
    n = 20
    f = rng.uniform(-1.2, 1.2, (n, 5, 3))
    clipped = rng.random(n) < 0.4
    rail = rng.integers(0, 5, n)  # the one sensor at the rail in each cycle
    axis = rng.integers(0, 3, n)
    f[np.arange(n), rail, axis] = rng.choice([-1, 1], n) * rng.uniform(CLIPPED_SENSOR_G + 0.01, 3.5, n)
    out = clipped_sensors(clipped, f)
    want = np.zeros((n, 5), bool)
    want[np.arange(n), rail] = clipped
    np.testing.assert_array_equal(out, want)
