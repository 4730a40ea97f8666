"""The joint fit takes the limbs' own acceleration out where a single sensor cannot: a
swinging arm and leg of the full_body rig, readings from the chain's exact kinematics."""
import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation

from processing.core.dynamic import compensate, confidence
from processing.core.orientation import elevation_deg, tilt
from processing.directions import Directions
from processing.jointfit import fit_directions
from processing.rig import load_rig

FS = 60.0
G = 9.80665


def _swing_take(seconds=4.0, lever=0.5):
    rig = load_rig("full_body")
    t = np.arange(0, seconds, 1 / FS)
    w = 2 * np.pi * np.array([0.9, 1.1, 0.8, 1.0, 1.2])
    amp = np.radians([30, 25, 30, 25, 25])
    el0 = np.radians([-40, -20, -40, -55, -50])
    el = el0 + amp * np.sin(w * t[:, None] + np.arange(5))
    # Limb frames: pitch about the limb's y (elevation), no roll, heading 0: x forward-ish.
    r = [Rotation.from_euler("ZYX", np.column_stack([np.zeros_like(t), -el[:, k], np.zeros_like(t)]))
         for k in range(5)]
    d = np.stack([rk.apply([1.0, 0, 0]) for rk in r], 1)
    L = {b.sensor: b.length_m for b in rig.bones if b.sensor}
    root = np.column_stack([0.05 * np.sin(2 * np.pi * 0.7 * t), np.zeros_like(t), 0.03 * np.sin(2 * np.pi * 1.3 * t)])
    pos = np.stack([root + lever * L["s1"] * d[:, 0], root + L["s1"] * d[:, 0] + lever * L["s2"] * d[:, 1],
                    root + lever * L["s3"] * d[:, 2], root + lever * L["s4"] * d[:, 3],
                    root + L["s4"] * d[:, 3] + lever * L["s5"] * d[:, 4]], 1)
    acc = CubicSpline(t, pos, axis=0)(t, 2) / G
    f = np.stack([r[k].inv().apply(np.array([0, 0, 1.0]) + acc[:, k]) for k in range(5)], 1)
    return rig, t, f, d


def test_joint_fit_removes_the_chain_acceleration():
    rig, t, f, truth = _swing_take()
    n = len(t)
    # Seed: the per-sensor path (compensation, pitch-roll tilt with heading 0), as a take's.
    g, dyn = compensate(t, np.arange(n), f)
    d, quat = tilt(g)
    seed = Directions(np.arange(n), t, d, dyn, quat, {}, confidence(dyn))
    out = fit_directions(seed, f, rig)
    m = (t > 0.5) & (t < t[-1] - 0.5)
    err = lambda d: np.sqrt(np.mean((elevation_deg(d) - elevation_deg(truth))[m] ** 2, axis=0))
    e_seed, e_fit = err(seed.direction), err(out.direction)
    assert np.all(e_fit < 0.9 * e_seed), (e_seed.round(2), e_fit.round(2))
    # The fit explains more of the readings than gravity alone did: its confidence is higher.
    assert out.conf.shape == (n, 5)
    assert np.all(out.conf[m].mean(0) > confidence(dyn)[m].mean(0))


def test_analytic_jacobian_matches_finite_differences():
    from scipy.optimize._numdiff import approx_derivative

    from processing.jointfit import JointFitSettings, _chain, _Window

    rig, t, f, _ = _swing_take(1.0)
    n = len(t)
    seed = [Rotation.from_euler("ZYX", np.column_stack([np.zeros(n), np.full(n, -0.3 + 0.1 * k), np.zeros(n)]))
            for k in range(5)]
    w = np.ones((n, 5))
    w[5:9, 2] = 0  # a bridged loss: no reading there
    win = _Window(t, f, w, seed, _chain(rig, [0, 1, 2, 3, 4]), JointFitSettings())
    x = np.random.default_rng(2).normal(scale=0.1, size=win.nx)
    x[-5:] += 0.5
    jn = approx_derivative(win.residuals, x, method="3-point")
    assert np.abs(win.jac(x).toarray() - jn).max() < 1e-5 * np.abs(jn).max()


def test_level_heading_follows_a_limb_swinging_through_the_vertical():
    # A shin swinging back and forth through straight down, its frame rolled: the tilt's
    # yaw-0 convention folds it forward at the vertical; level_heading keeps it swinging.
    from processing.jointfit import level_heading

    t = np.linspace(0, 4, 240)
    el = np.radians(-90 + 30 * np.sin(2 * np.pi * t + 1))
    true = Rotation.from_euler("y", -el[:, None]) * Rotation.from_euler("x", 0.7)
    _, q = tilt(true.inv().apply([0, 0, 1.0])[:, None])
    seed = Rotation.from_quat(q[:, 0][:, [1, 2, 3, 0]])
    assert seed.apply([1.0, 0, 0])[:, 0].min() >= 0  # folded: never pointing back
    out = level_heading(seed)
    np.testing.assert_allclose(out.inv().apply([0, 0, 1.0]), true.inv().apply([0, 0, 1.0]), atol=1e-12)
    np.testing.assert_allclose(out.apply([1.0, 0, 0]), true.apply([1.0, 0, 0]), atol=1e-9)


def test_still_limbs_keep_the_per_sensor_estimate():
    # Gravity alone explains a still limb's reading: the joint fit must not move it.
    rig = load_rig("full_body")
    t = np.arange(0, 2.0, 1 / FS)
    n = len(t)
    r = Rotation.from_euler("ZYX", [[0.3 * k, np.radians(10 + 15 * k), 0.1 * k] for k in range(5)])
    noise = np.random.default_rng(3).normal(0, 0.003, (n, 5, 3))
    f = np.stack([np.tile(r[k].inv().apply([0, 0, 1.0]), (n, 1)) for k in range(5)], 1) + noise
    g, dyn = compensate(t, np.arange(n), f)
    d, quat = tilt(g)
    seed = Directions(np.arange(n), t, d, dyn, quat, {}, confidence(dyn))
    out = fit_directions(seed, f, rig)
    assert np.max(np.abs(elevation_deg(out.direction) - elevation_deg(seed.direction))) < 0.05


def test_a_clipped_cycle_gives_the_fit_its_sensors_not_at_the_rail():
    # The decoder flags a cycle clipped when one slot hit full scale: the take's fit uses the
    # cycle's other sensors (a run of 12 clipped cycles mid-swing, s5 at its rail there) and
    # not the railed one; the result stays on the good frames.
    from processing.core.calibration import RangeCalibration
    from processing.core.frames import Frames
    from processing.jointfit import fit_take
    from processing.orient import OrientSettings, orient_take

    rig, t, f, truth = _swing_take()
    n = len(t)
    cal = RangeCalibration(np.zeros(15), np.ones(15), "minmax")
    eye = np.tile(np.eye(3), (5, 1, 1))
    clip = np.zeros(n, bool)
    clip[130:142] = True

    def take(rail_g, drop=False):
        v = f.reshape(n, 15).copy()
        v[clip, 12] = rail_g  # s5's x
        keep = ~clip if drop else np.ones(n, bool)
        return Frames(np.arange(n)[keep], t[keep], v[keep], np.ones(keep.sum(), bool), clip[keep],
                      np.zeros(keep.sum(), bool))

    from processing.take import JOINT_SEED  # the seed `mocap process` gives the fit
    seed, _ = orient_take(take(2.5), cal, OrientSettings(compensation=JOINT_SEED), mountings=eye)
    out = fit_take(take(2.5), cal, eye, seed, rig)
    np.testing.assert_array_equal(out.seq, np.flatnonzero(~clip))
    # The railed sensor's value there is not used ...
    np.testing.assert_array_equal(fit_take(take(-3.0), cal, eye, seed, rig).quat, out.quat)
    # ... the others are: near the run the fit is closer to the truth than with the clipped
    # cycles dropped whole.
    dropped = fit_take(take(2.5, drop=True), cal, eye, seed, rig)
    near = np.abs(t[~clip][:, None] - t[clip][None]).min(1) < 0.3
    err = lambda d: np.sqrt(np.mean((elevation_deg(d) - elevation_deg(truth[~clip]))[near, :4] ** 2, axis=0))
    assert err(out.direction).mean() < 0.9 * err(dropped.direction).mean(), (err(out.direction), err(dropped.direction))
