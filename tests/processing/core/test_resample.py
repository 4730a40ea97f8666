"""Batched rotation resampling agrees with scipy's per-joint Slerp."""
import numpy as np
from hypothesis import given, settings, strategies as st
from scipy.spatial.transform import Rotation, Slerp

from processing.core.resample import lerp_many, slerp_many


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000))
def test_slerp_many_is_slerp_per_joint(seed):
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.01, 0.1, 20))
    q = Rotation.random(20 * 3, random_state=seed).as_quat().reshape(20, 3, 4)
    q[5, 1] = q[4, 1]  # a joint that holds still between two frames
    u = np.r_[rng.uniform(t[0] - 0.1, t[-1] + 0.1, 40), t]  # inside, outside (clipped), on frames
    out = slerp_many(t, q, u)
    for j in range(3):
        ref = Slerp(t, Rotation.from_quat(q[:, j]))(np.clip(u, t[0], t[-1]))
        assert np.allclose((Rotation.from_quat(out[:, j]) * ref.inv()).magnitude(), 0, atol=1e-9)


def test_lerp_many_is_interp_per_column():
    t = np.array([0.0, 1.0, 3.0])
    v = np.array([[0.0, 10.0], [1.0, 20.0], [5.0, 0.0]])
    u = np.array([-1.0, 0.5, 2.0, 3.0, 4.0])
    out = lerp_many(t, v, u)
    assert np.allclose(out, np.stack([np.interp(u, t, c) for c in v.T], axis=1))
