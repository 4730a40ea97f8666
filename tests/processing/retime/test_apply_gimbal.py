"""processing/retime/apply.resample_motion through a gimbal-locked pose (middle Euler angle
at 90 deg): the retimed BVH's channels stay continuous and nothing warns (scipy's
'Gimbal lock detected' reached the user's terminal from `mocap retime anim.bvh --take ...`
with the shared cmuiclone walk)."""
import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from processing.bvh import Joint, Motion
from processing.retime.apply import resample_motion


def _locked_motion():
    x = np.linspace(80.0, 100.0, 21)  # passes X = 90 exactly: Z and Y turn about one axis there
    frames = np.column_stack([np.full_like(x, 30.0), x, np.full_like(x, 10.0)])
    joint = Joint("arm", -1, np.zeros(3), ("Zrotation", "Xrotation", "Yrotation"))
    return Motion([joint], 1 / 30, frames)


@pytest.mark.parametrize("frac", [0.0, 0.25])  # on the input's frames (one exactly locked); between them
def test_resampling_through_gimbal_lock_is_continuous_and_silent(frac):
    m = _locked_motion()
    u = m.times + frac / 30
    u[-1] = m.times[-1]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = resample_motion(m, u)
    assert np.abs(np.diff(out.frames, axis=0)).max() < 3.0  # the input steps 1 deg a frame
    want = Rotation.from_euler("ZXY", m.frames, degrees=True)
    got = Rotation.from_euler("ZXY", out.frames, degrees=True)
    k = np.arange(len(u) - 1)
    between = [want[i] * Rotation.from_rotvec((want[i].inv() * want[i + 1]).as_rotvec() * frac) for i in k]
    for i in k:
        assert (between[i].inv() * got[i]).magnitude() < 1e-6


@pytest.mark.parametrize("first", [(30.0, 100.0, 10.0), (30.0, -120.0, 10.0), (-150.0, 80.0, -170.0)])
def test_an_identity_retime_keeps_the_inputs_own_euler_solution(first):
    """A joint whose middle angle starts beyond +-90 deg: the same rotation has another Euler
    solution (scipy's); the retimed channels stay on the input's ((30, 100, 10) came out as
    (-150, 80, -170): the same rotation, other F-curves)."""
    frames = np.array(first) + np.linspace(0.0, 5.0, 11)[:, None]
    m = Motion([Joint("arm", -1, np.zeros(3), ("Zrotation", "Xrotation", "Yrotation"))], 1 / 30, frames)
    out = resample_motion(m, m.times)
    assert np.abs(out.frames - frames).max() < 1e-9
