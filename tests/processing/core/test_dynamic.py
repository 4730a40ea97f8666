import sys
from pathlib import Path

import numpy as np

from processing.core.dynamic import CompensationSettings, compensate, flag, measure

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from orient_synth import take  # noqa: E402


def _swing(bursts, seed=0):
    """Limb-frame readings of a swinging limb (identity mounting) and the true gravity."""
    o, g = np.zeros(15), np.ones(15)
    fr, d = take(o, g, np.tile(np.eye(3), (5, 1, 1)), motion_s=8.0, bursts=bursts, seed=seed, sensor_m=0.0)
    return fr.time_s, fr.seq, fr.values.reshape(-1, 5, 3)


def _elev_err(t, f, ref):
    el = lambda x: np.degrees(np.arctan2(x[..., 0], np.hypot(x[..., 1], x[..., 2])))
    m = t > 6
    return np.sqrt(np.mean((el(f) - el(ref))[m] ** 2))


def test_compensation_reduces_burst_error_and_leaves_clean_motion_alone():
    """(The synthetic readings hold gravity only, no swing: the swing term is off here.)"""
    t, seq, clean = _swing(0.0)
    _, _, noisy = _swing(1.0)
    g, dyn = compensate(t, seq, noisy)
    assert _elev_err(t, g, clean) < 0.7 * _elev_err(t, noisy, clean)
    gc, dync = compensate(t, seq, clean, CompensationSettings(joint_distance_m=0.0))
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


def _pendulum(l_m, amp=0.8, hz=0.3, seconds=10.0, fs=60.0):
    """A limb swinging in elevation about a fixed joint (y axis); sensor l_m along the bone.
    Returns t, the reading (limb frame, g) and the true gravity direction."""
    from scipy.spatial.transform import Rotation
    t = np.arange(0, seconds, 1 / fs)
    w = 2 * np.pi * hz
    el, eld, eldd = amp * np.sin(w * t), amp * w * np.cos(w * t), -amp * w * w * np.sin(w * t)
    acc = l_m * np.column_stack([-np.sin(el) * eldd - np.cos(el) * eld ** 2, np.zeros_like(t),
                                 np.cos(el) * eldd - np.sin(el) * eld ** 2]) / 9.80665
    R = Rotation.from_euler("y", -el[:, None])
    f = R.inv().apply(np.array([0, 0, 1.0]) + acc)
    g = R.inv().apply([0, 0, 1.0])
    return t, f[:, None, :], g[:, None, :]


def test_swing_about_the_joint_is_removed_at_the_given_distance():
    from processing.core.dynamic import swing_acceleration
    t, f, g = _pendulum(0.3)
    b = swing_acceleration(t, g, 0.6)
    inner = slice(60, -60)  # away from the ends of the smoothing window
    rms = lambda x: np.sqrt(np.mean(x[inner] ** 2))
    assert rms(g + 0.3 * b - f) < 0.1 * rms(g - f)  # the model explains the swing
    err = lambda x: _elev_err(t, x, g)
    seq = np.arange(len(t))
    off = compensate(t, seq, f, CompensationSettings(joint_distance_m=0.0))[0]
    on = compensate(t, seq, f, CompensationSettings(joint_distance_m=0.3))[0]
    short = compensate(t, seq, f, CompensationSettings(joint_distance_m=0.1))[0]
    assert err(on) < 0.5 * err(off)
    assert err(on) < err(short) < err(off)  # a shorter distance removes part, adds nothing


def test_bound_leaves_an_estimate_the_reading_points_away_from():
    """A reading nearly opposite the estimate (the body's own ~2 g) is no direction to bound
    towards: the estimate stands there, while one 120 deg off is still turned back to 90."""
    from processing.core.dynamic import bound_tilt
    n = 240
    t = np.arange(n) / 60.0
    el = np.radians(5.0)
    g = np.tile([[np.sin(el), 0.0, np.cos(el)]], (n, 1))[:, None, :]
    # Bursts of 0.3 g and 1.7 g along gravity: rms | |f| - 1 | ~0.7 g, the limit saturates at 90 deg.
    f = g * np.where(np.arange(n) % 2, 0.3, 1.7)[:, None, None]
    def away(deg):  # unit vector deg from g, turned about the limb's x axis: same elevation
        a = np.radians(deg)
        return np.array([np.sin(el), -np.cos(el) * np.sin(a), np.cos(el) * np.cos(a)])
    i, j = 120, 60
    f[i, 0] = 0.7 * away(168.0)  # -> elevation ~5 deg, roll flipped
    f[j, 0] = 0.7 * away(120.0)
    out = bound_tilt(t, f, g, CompensationSettings())
    ang = lambda x, y: np.degrees(np.arccos(np.clip(np.dot(x, y) / np.linalg.norm(x) / np.linalg.norm(y), -1, 1)))
    assert ang(out[i, 0], g[i, 0]) < 1e-6  # without the rule: 90 deg from the reading, 78 from g
    assert abs(ang(out[j, 0], f[j, 0]) - 90.0) < 1e-6  # an ordinary far reading: still bounded
    assert ang(bound_tilt(t, f, g, CompensationSettings(antipodal_deg=180.0))[i, 0], g[i, 0]) > 45


def _windmill(l_m, rev_hz, seconds=6.0, fs=60.0):
    """A limb turning at a constant rate in elevation about a fixed joint (no angular
    acceleration: the only swing term is the inward pull l w^2). t, reading, true gravity."""
    from scipy.spatial.transform import Rotation
    t = np.arange(0, seconds, 1 / fs)
    w = 2 * np.pi * rev_hz
    el = w * t
    acc = -l_m * w ** 2 * np.column_stack([np.cos(el), np.zeros_like(t), np.sin(el)]) / 9.80665
    R = Rotation.from_euler("y", -el[:, None])
    return t, R.inv().apply(np.array([0, 0, 1.0]) + acc)[:, None, :], R.inv().apply([0, 0, 1.0])[:, None, :]


def test_flick_weight_tells_the_limbs_own_turn_from_a_translation():
    from processing.core.dynamic import flick_weight
    s = CompensationSettings()
    t, f, g = _windmill(0.3, 0.5)
    inner = slice(30, -30)  # the fit needs its whole window
    assert np.median(flick_weight(t, f, s)[inner]) > 0.9
    # ... but not over frames bridged across a loss: a straight line there is not a reading.
    real = np.ones(f.shape[:2], bool)
    real[150:156] = False
    w = flick_weight(t, f, s, real)
    assert np.all(w[150 - 14:156 + 14] == 0) and np.median(w[inner]) > 0.9
    # Leaning on the (swing-corrected) reading there is no worse than the plain reading.
    on = compensate(t, np.arange(len(t)), f, s)[0]
    el = lambda x: np.degrees(np.arctan2(x[..., 0], np.hypot(x[..., 1], x[..., 2])))  # noqa: E731
    err = lambda x: np.sqrt(np.mean((el(x) - el(g))[inner] ** 2))  # noqa: E731
    assert err(on) <= err(f)
    # A translation without rotation, as strong: the magnitude changes, not as a turn would make it.
    rng = np.random.default_rng(1)
    for amp in (0.1, 0.3):
        a = sum(amp * np.sin(2 * np.pi * rng.uniform(1, 3) * t[:, None] + rng.uniform(0, 2 * np.pi, 3))
                for _ in range(2))
        up = np.array([0.3, 0.2, 0.93]) / np.linalg.norm([0.3, 0.2, 0.93])
        assert flick_weight(t, (up + a)[:, None, :], s).max() < 0.1
