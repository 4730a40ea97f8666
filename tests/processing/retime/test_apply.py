import numpy as np
import pytest

from processing.errors import MocapError
from processing.motions import arm_wave
from processing.retime.apply import retime_bvh, retime_keys
from processing.retime.timemap import TimeMap

from retime_synth import make_case


def linear_map(a, b):
    return TimeMap(np.array([0.0, 100.0]), np.array([b, 100.0 * a + b]), np.full(2, np.nan))


@pytest.fixture(scope="module")
def motion():
    return arm_wave(2.0)


def test_identity_map_gives_the_same_bvh(motion):
    out, start = retime_bvh(motion, linear_map(1.0, 0.0), (0.0, 10.0))
    assert start == 0.0 and out.n_frames == motion.n_frames
    assert np.allclose(out.world_transforms()[0], motion.world_transforms()[0], atol=1e-6)


def test_a_slower_performance_gets_more_frames_at_the_same_rate(motion):
    out, start = retime_bvh(motion, linear_map(1.5, 0.25), (0.0, 10.0))
    assert out.fps == motion.fps and start == pytest.approx(0.25)
    assert out.n_frames == pytest.approx(1.5 * (motion.n_frames - 1) + 1, abs=1)
    k = (out.n_frames - 1) // 2  # frame k of the output is the input at time k / fps / 1.5
    t_in = k * out.frame_time / 1.5
    i = int(round(t_in / motion.frame_time))
    if abs(t_in - i * motion.frame_time) < 1e-9:
        assert np.allclose(out.world_transforms()[0][k], motion.world_transforms()[0][i], atol=1e-6)
    # no Euler channel jumps by a turn
    assert np.abs(np.diff(out.frames, axis=0)).max() < 90


def test_keys_outside_the_performance_are_refused_in_one_line():
    c = make_case()
    with pytest.raises(MocapError, match=r"^keys outside the performance: \d+ key\(s\), the first at .* s; "
                                         r"the performance spans 0.000-1.000 s$"):
        retime_keys(c.anim, linear_map(1.0, 0.0), (0.0, 1.0))
