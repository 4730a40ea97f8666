"""The slow take as a prediction model (processing/retime/predict.py): its ends."""
from __future__ import annotations

import numpy as np
from scipy.signal import savgol_filter

from processing.retime.predict import slow_model

RATE = 60.0


def _swing(n, end_moving=True, noise_m=0.0, seed=0):
    """Readings (gravity, one sensor tilting), rotations (identity) and positions of a limb
    swinging, ending moving or coming to rest over its last second."""
    s = np.arange(n) / RATE
    phase = s if end_moving else np.minimum(s, s[-1] - 1.0)
    pos = np.zeros((n, 5, 3))
    pos[:, :, 0] = 0.3 * np.sin(1.5 * phase)[:, None]
    pos[:, :, 2] = 1.0 + 0.2 * np.cos(1.5 * phase)[:, None]
    pos += np.random.default_rng(seed).normal(0.0, noise_m, pos.shape)
    f = np.zeros((n, 5, 3))
    f[..., 2] = 1.0
    f[:, 0, 0] = 0.3 * np.sin(1.5 * phase)
    rot = np.broadcast_to(np.eye(3), (n, 5, 3, 3)).copy()
    return f, rot, pos


def test_outside_the_slow_span_its_end_pose_is_held_at_any_pace():
    f, rot, pos = _swing(300)
    model = slow_model(RATE, 0.0, f, rot, pos, pace=4.0)
    u1 = model.span[1]
    u = np.array([u1 + 0.1, u1 + 0.5])
    still = model.predict(u, np.zeros(2), np.zeros(2))
    for udot, uddot in ((4.0, 0.0), (8.0, 3.0)):
        assert np.allclose(model.predict(u, np.full(2, udot), np.full(2, uddot)), still)
        _, dv, da, _ = model.jacobian_parts(u, np.full(2, udot), np.full(2, uddot))
        assert not dv.any() and not da.any()
    # inside the span the pace matters, and the end pose held is gravity's reading alone
    inside = np.array([u1 - 1.0])
    assert not np.allclose(model.predict(inside, [4.0], [0.0]), model.predict(inside, [0.0], [0.0]))
    assert np.allclose(still[:, 0], f[-1, 0], atol=0.02)
    before = np.array([-0.2, -1.0])  # and before its start, the first pose
    assert np.allclose(model.predict(before, np.full(2, 4.0), np.full(2, 2.0)), model.predict(before, np.zeros(2), np.zeros(2)))
    keyed = slow_model(RATE, 0.0, f, rot, pos, pace=4.0, rests_beyond=False)
    assert not np.allclose(keyed.predict(u, np.full(2, 4.0), np.zeros(2)), still)


def test_dynamics_where_the_take_ends_moving_are_no_noisier_than_inside():
    n, pace = 400, 4.0
    w = int(round(0.18 * pace * RATE)) | 1  # predict.py's dynamics window at this pace
    h = w // 2
    f, rot, _ = _swing(n)  # readings that end moving
    # positions of orientation noise alone: what p'' makes of it, near the end and inside
    pos = np.random.default_rng(3).normal(0.0, 0.002, (n, 5, 3))
    ddp = slow_model(RATE, 0.0, f, rot, pos, pace=pace).ddp.reshape(n, -1)
    inner = np.sqrt(np.mean(ddp[n // 2 - h:n // 2 + h] ** 2))
    assert np.sqrt(np.mean(ddp[-h // 2:] ** 2)) < 1.5 * inner
    raw = savgol_filter(pos, w, 3, deriv=2, delta=1 / RATE, axis=0, mode="interp").reshape(n, -1)
    assert np.sqrt(np.mean(raw[-h // 2:] ** 2)) > 2.5 * inner  # the end polynomial's own


def test_a_take_ending_still_keeps_its_dynamics():
    n, pace = 400, 4.0
    f, rot, pos = _swing(n, end_moving=False, noise_m=0.002)
    w = int(round(0.18 * pace * RATE)) | 1
    raw = savgol_filter(pos, w, 3, deriv=2, delta=1 / RATE, axis=0, mode="interp")
    assert np.allclose(slow_model(RATE, 0.0, f, rot, pos, pace=pace).ddp, raw)
    f, rot, pos = _swing(n, noise_m=0.002)
    moving = slow_model(RATE, 0.0, f, rot, pos, pace=pace).ddp
    raw = savgol_filter(pos, w, 3, deriv=2, delta=1 / RATE, axis=0, mode="interp")
    assert np.allclose(moving[:-(w // 2)], raw[:-(w // 2)]) and not np.allclose(moving[-3:], raw[-3:])
