"""The refinement (processing/retime/refine.py) reports the per-sensor dynamics factors it fitted."""
from __future__ import annotations

import numpy as np

from processing.retime.predict import slow_model
from processing.retime.refine import RefineSettings, refine

RATE = 60.0


def _limbs(n):
    """Five limbs swinging at different phases (identity rotations), their readings."""
    s = np.arange(n) / RATE
    phase = 0.8 * s[:, None] + np.arange(5)[None, :]
    pos = np.zeros((n, 5, 3))
    pos[..., 0] = 0.3 * np.sin(phase)
    pos[..., 1] = 0.2 * np.cos(1.3 * phase)
    pos[..., 2] = 1.0 + 0.2 * np.cos(phase)
    f = np.zeros((n, 5, 3))
    f[..., 2] = 1.0
    f[..., 0] = 0.3 * np.sin(phase)
    rot = np.broadcast_to(np.eye(3), (n, 5, 3, 3)).copy()
    return f, rot, pos


def test_the_fit_reports_each_sensors_dynamics_factor():
    f, rot, pos = _limbs(1200)  # 20 s slow
    model = slow_model(RATE, 0.0, f, rot, pos, pace=4.0)
    t = np.arange(240) / RATE + 0.5  # 4 s natural, slow 2-18 s
    u = 4.0 * t
    truth = np.array([1.0, 0.5, 1.0, 1.5, 1.0])
    y = model.predict(u, np.full(len(t), 4.0), np.zeros(len(t)), truth)
    valid = np.ones(y.shape, bool)
    fit = refine(model, t, y, valid, u + 0.02, RefineSettings(common="none"))
    assert fit.scale is not None and np.allclose(fit.scale, truth, atol=0.1)
    fixed = refine(model, t, y, valid, u + 0.02, RefineSettings(common="none", fit_dynamic_scale=False))
    assert fixed.scale is None


def test_full_common_acceleration_is_taken_out_in_the_world_frame():
    """common="full": an acceleration all sensors share in the WORLD frame (the body's) costs the
    fit nothing, whatever each limb's rotation (the estimate was once formed with Rᵀ instead of R)."""
    from scipy.spatial.transform import Rotation
    n = 1200
    f, _, pos = _limbs(n)
    s = np.arange(n) / RATE
    # each limb turning its own way about its own axis
    rot = np.stack([Rotation.from_rotvec(np.outer(0.3 * np.sin(0.5 * s + k), [k % 3 == 0, k % 3 == 1, 1.0])
                                         + [0.4 * k, -0.3 * k, 0.2 * k]).as_matrix() for k in range(5)], axis=1)
    f = np.einsum("nsji,nj->nsi", rot, np.tile([0.0, 0.0, 1.0], (n, 1)))  # gravity in each limb frame
    model = slow_model(RATE, 0.0, f, rot, pos, pace=4.0)
    t = np.arange(240) / RATE + 0.5
    u = 4.0 * t
    y = model.predict(u, np.full(len(t), 4.0), np.zeros(len(t)))
    body = np.stack([0.3 * np.sin(2.0 * t), 0.2 * np.cos(1.5 * t), 0.1 * np.sin(3.0 * t)], axis=1)  # g, world
    y = y + np.einsum("msij,mj->msi", model.rotation_t(u), body)  # Rᵀ a: the body's in each limb frame
    valid = np.ones(y.shape, bool)
    fit = refine(model, t, y, valid, u + 0.03, RefineSettings(common="full", fit_dynamic_scale=False))
    assert np.max(np.abs(fit.u_s - u)) < 2e-3
    vertical = refine(model, t, y, valid, u + 0.03, RefineSettings(common="vertical", fit_dynamic_scale=False))
    assert fit.rms_g < 0.2 * vertical.rms_g  # the horizontal part is the body's, not a residual
