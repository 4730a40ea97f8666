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
