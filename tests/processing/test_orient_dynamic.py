"""The per-sensor compensation is never worse than the plain tilt (with smoothing) where its
assumptions fail: continuous shaking, translation without rotation, readings clipped at the
board's 2 g, and no still moment anywhere (docs/ORIENTATION.md, "Dynamic acceleration").

Readings come from the simulator's kinematics (specific force of a moving, turning box) and
its board's saturation; the frames skip the line-in (lean), mountings are given.
"""
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from processing.core.calibration import RangeCalibration
from processing.core.dynamic import CompensationSettings
from processing.core.frames import Frames
from processing.core.orientation import elevation_deg
from processing.orient import OrientSettings, orient_take
from processing.simulate.board import RANGE_G
from processing.simulate.kinematics import Trajectory
from processing.smoothing import Smoothing

FS = 60.0
SMOOTH = Smoothing(9, 3)
SLACK_DEG = 0.05  # "never worse": equal within rounding of the score


def _scene(kind, seconds=20.0, seed=0):
    """Limb quaternions (n, 5, 4) and sensor positions (n, 5, 3) at 200 Hz knots."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, seconds, 1 / 200)
    el0 = rng.uniform(-40, 40, 5)
    roll0 = rng.uniform(-60, 60, 5)
    hz = rng.uniform(1.5, 3.0, (5, 3))
    ph = rng.uniform(0, 2 * np.pi, (5, 3))
    if kind == "translation":  # no rotation at all, strong back-and-forth (~1.3 g peaks)
        amp, el_amp, rot_hz = 0.08, 0.0, 0.0
    elif kind == "shaking":  # continuous shaking while the limb turns slowly
        amp, el_amp, rot_hz = 0.04, 35.0, 0.25
    else:  # "clipping": translation past the board's 2 g
        amp, el_amp, rot_hz = 0.06, 10.0, 0.1
    el = el0 + el_amp * np.sin(2 * np.pi * rot_hz * t[:, None] + ph[:, 0])
    roll = roll0 + 0.5 * el_amp * np.sin(2 * np.pi * 0.7 * rot_hz * t[:, None] + ph[:, 1])
    r = Rotation.from_euler("ZYX", np.stack([np.zeros_like(el), -np.radians(el), np.radians(roll)],
                                            -1).reshape(-1, 3))
    pos = amp * np.sin(2 * np.pi * hz[None] * t[:, None, None] + ph[None])
    return t, r.as_quat().reshape(len(t), 5, 4), pos


def _take(kind):
    tk, q, pos = _scene(kind)
    traj = Trajectory(tk, q, pos)
    t = np.arange(0.2, tk[-1] - 0.2, 1 / FS)
    f = np.clip(traj.specific_force_g(t, Rotation.identity(5)), -RANGE_G, RANGE_G)
    offset, gain = np.full(15, 0.01), np.full(15, 0.3)
    n = len(t)
    fr = Frames(seq=np.arange(n, dtype=np.int64), time_s=t, values=offset + gain * f.reshape(n, 15),
                locked=np.ones(n, bool), clipped=np.zeros(n, bool), suspect=np.zeros(n, bool))
    return fr, RangeCalibration(offset, gain, "truth"), traj.directions(t), f


def _rms(d, truth):
    return np.sqrt(np.mean((elevation_deg(d) - elevation_deg(truth)) ** 2, axis=0))


@pytest.mark.parametrize("kind", ["translation", "shaking", "clipping"])
def test_compensation_never_worse_than_plain_tilt(kind):
    fr, cal, truth, f = _take(kind)
    eye = np.tile(np.eye(3), (5, 1, 1))
    comp, _ = orient_take(fr, cal, OrientSettings(smoothing=SMOOTH), mountings=eye)
    plain, _ = orient_take(fr, cal, OrientSettings(dynamic="none", smoothing=SMOOTH), mountings=eye)
    e_comp, e_plain = _rms(comp.direction, truth), _rms(plain.direction, truth)
    assert np.all(e_comp <= e_plain + SLACK_DEG), (kind, e_comp.round(2), e_plain.round(2))
    if kind == "clipping":
        assert (np.abs(f) >= RANGE_G).any(axis=-1).mean() > 0.02  # the case does clip
        assert np.all(comp.conf[(np.abs(f) >= RANGE_G).any(axis=-1)] == 0)


TAKES = Path(__file__).resolve().parents[2] / "../shared/data/takes"


@pytest.mark.skipif(not (TAKES / "board7_take_walk_slowwarp.wav").exists(), reason="../shared/data/takes not present")
def test_compensation_never_worse_than_plain_tilt_through_the_hands_flicks():
    """board7 walk_slowwarp, s3 (the right hand): two flicks (the elevation up 90 deg and back
    within 0.3 s) that the low-passed direction cut short (3.40 deg against the plain 2.62)."""
    import json
    from processing.commands.calibrate_range import calibrate
    from processing.core.decoder import DecoderSettings, decode
    from processing.wav import read_wav

    def frames(name):
        fs, x = read_wav(TAKES / name)
        return decode(x, DecoderSettings(sample_rate_hz=fs))

    truth = json.loads((TAKES / "board7_take_walk_slowwarp.truth.json").read_text())
    cal, fr = calibrate(frames("board7_range.wav")), frames("board7_take_walk_slowwarp.wav")
    tt = np.array(truth["time_s"])
    td = np.array([[[np.nan] * 3 if v is None else v for v in row] for row in truth["direction"]], float)

    def rms(**kw):
        d = orient_take(fr, cal, OrientSettings(smoothing=SMOOTH, **kw), truth["pose_a_s"], truth["pose_b_s"])[0]
        j = np.clip(np.searchsorted(tt, d.time_s), 1, len(tt) - 1)  # the nearest truth sample
        j = np.where(np.abs(tt[j - 1] - d.time_s) < np.abs(tt[j] - d.time_s), j - 1, j)
        m = (np.abs(tt[j] - d.time_s) < 0.005) & (d.time_s > truth["motion_start_s"])
        return np.sqrt(np.nanmean((elevation_deg(d.direction[m]) - elevation_deg(td[j[m]])) ** 2, axis=0))

    plain, comp = rms(dynamic="none"), rms()
    assert np.all(comp <= plain + SLACK_DEG), (comp.round(2), plain.round(2))
    # the case does test the flick: without it the hand is worse than the plain tilt
    assert rms(compensation=CompensationSettings(flick_r2=(1.0, 1.0)))[2] > plain[2] + 0.5
