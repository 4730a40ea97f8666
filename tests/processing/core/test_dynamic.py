import sys
from pathlib import Path

import numpy as np

from processing.core.dynamic import compensate, flag, measure

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from orient_synth import take  # noqa: E402


def _swing(bursts, seed=0):
    """Limb-frame readings of a swinging limb (identity mounting) and the true gravity."""
    o, g = np.zeros(15), np.ones(15)
    fr, d = take(o, g, np.tile(np.eye(3), (5, 1, 1)), motion_s=8.0, bursts=bursts, seed=seed)
    return fr.time_s, fr.seq, fr.values.reshape(-1, 5, 3)


def _elev_err(t, f, ref):
    el = lambda x: np.degrees(np.arctan2(x[..., 0], np.hypot(x[..., 1], x[..., 2])))
    m = t > 6
    return np.sqrt(np.mean((el(f) - el(ref))[m] ** 2))


def test_compensation_reduces_burst_error_and_leaves_clean_motion_alone():
    t, seq, clean = _swing(0.0)
    _, _, noisy = _swing(1.0)
    g, dyn = compensate(t, seq, noisy)
    assert _elev_err(t, g, clean) < 0.7 * _elev_err(t, noisy, clean)
    gc, dync = compensate(t, seq, clean)
    assert _elev_err(t, gc, clean) < 0.05
    assert dync[t > 6].max() < 0.01 < dyn[t > 6].max()


def test_compensation_does_not_bridge_a_long_gap():
    t, seq, clean = _swing(0.0)
    f = clean.copy()
    f[len(t) // 2:] = [0.0, 0.0, 1.0]  # after the gap a different, steady pose
    seq = seq.copy()
    seq[len(t) // 2:] += 100
    g, _ = compensate(t, seq, f)
    np.testing.assert_allclose(g[len(t) // 2 + 1:], f[len(t) // 2 + 1:], atol=1e-9)


def test_flag_marks_bursts_only():
    t, seq, noisy = _swing(1.0, seed=2)
    dev, rate = measure(t, noisy)
    fl = flag(t, noisy)
    assert fl[t > 6].any() and not fl[(t > 0.5) & (t < 1.8)].any()
    assert dev.shape == rate.shape == fl.shape == noisy.shape[:2]
