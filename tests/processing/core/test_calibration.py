"""Range and pose calibration: round trips, equivalences, refusals."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial.transform import Rotation

from processing.core.calibration import (
    POSE_A_LIMB, POSE_B_LIMB, CalibrationError, RangeCalibration, check_coverage, fit_ellipsoid,
    fit_minmax, pose_calibrate, pose_two, pose_wahba)

AXES6 = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)


def still_readings(rng, n_extra=20):
    """Per sensor: the six axis orientations plus random ones, all |f| = 1 g."""
    extra = rng.standard_normal((n_extra, 3))
    extra /= np.linalg.norm(extra, axis=1, keepdims=True)
    u = np.vstack([np.repeat(AXES6, 5, axis=0), extra])
    return np.repeat(u[:, None, :], 5, axis=1)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000))
def test_ellipsoid_round_trip(seed):
    rng = np.random.default_rng(seed)
    true = RangeCalibration(rng.uniform(-0.1, 0.1, 15), rng.uniform(0.2, 0.5, 15), "truth")
    f = still_readings(rng)
    v = true.to_values(f)
    cal = fit_ellipsoid(v, np.ones((len(v), 5), bool))
    np.testing.assert_allclose(cal.gain, true.gain, rtol=1e-6)
    np.testing.assert_allclose(cal.offset, true.offset, atol=1e-6)
    np.testing.assert_allclose(cal.apply(v), f, atol=1e-6)
    assert cal.residual_g < 1e-6


def test_apply_inverts_to_values():
    rng = np.random.default_rng(0)
    cal = RangeCalibration(rng.uniform(-1, 1, 15), rng.uniform(0.1, 1, 15), "x",
                           cross=Rotation.random(5, random_state=1).as_matrix())
    f = rng.standard_normal((7, 5, 3))
    np.testing.assert_allclose(cal.apply(cal.to_values(f)), f, atol=1e-12)


def test_minmax_ignores_jerks_shorter_than_window():
    t = np.arange(0, 12, 1 / 60)
    true = RangeCalibration(np.full(15, 0.02), np.full(15, 0.3), "truth")
    seg = (t // 2).astype(int) % 6  # 2 s holds in each of the six orientations
    f = np.repeat(AXES6[seg][:, None, :], 5, axis=1)
    f[(t % 2 > 1.0) & (t % 2 < 1.1)] *= 1.8  # a 0.1 s jerk in every hold
    v = true.to_values(f)
    cal = fit_minmax(t, v, np.ones((len(t), 5), bool))
    np.testing.assert_allclose(cal.gain, true.gain, rtol=1e-9)
    np.testing.assert_allclose(cal.offset, true.offset, atol=1e-9)


def test_coverage_refuses_a_missing_orientation():
    rng = np.random.default_rng(3)
    true = RangeCalibration(np.zeros(15), np.full(15, 0.3), "truth")
    f = np.repeat(np.repeat(AXES6[[0, 2, 3, 4, 5]], 5, axis=0)[:, None, :], 5, axis=1)
    f[:, :, :] += 1e-4 * rng.standard_normal(f.shape)
    v = true.to_values(f)
    with pytest.raises(CalibrationError, match=r"sensor 1 axis x was never held still pointing down"):
        check_coverage(v, np.ones((len(v), 5), bool))
    full = true.to_values(np.repeat(np.repeat(AXES6, 5, axis=0)[:, None, :], 5, axis=1))
    check_coverage(full, np.ones((len(full), 5), bool))  # all six: no complaint


def test_ellipsoid_refuses_too_few_still_frames():
    v = np.zeros((4, 15))
    with pytest.raises(CalibrationError, match=r"sensor 1: 4 still frames in the range recording, need at least 6"):
        fit_ellipsoid(v, np.ones((4, 5), bool))


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 10_000))
def test_pose_recovers_mounting(seed):
    M = Rotation.random(random_state=seed).as_matrix()
    ref = np.array([POSE_A_LIMB, POSE_B_LIMB])
    for method in ("two", "wahba"):
        got, rep = pose_calibrate(ref @ M.T, method=method)
        np.testing.assert_allclose(got, M, atol=1e-9)
        assert abs(rep.angle_deg - 90) < 1e-6 and rep.residual_deg < 1e-5  # arccos near 1: ~1e-6 deg is float noise


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 10_000), st.floats(-20, 20))
def test_symmetric_orthogonalisation_is_wahba_for_two_poses(seed, skew_deg):
    """With equal weights, Wahba's optimum for two vectors splits the error symmetrically."""
    rng = np.random.default_rng(seed)
    a = rng.standard_normal(3)
    a /= np.linalg.norm(a)
    b = Rotation.from_rotvec(np.cross(a, rng.standard_normal(3))).apply(a)
    b = b - (b @ a) * a
    b /= np.linalg.norm(b)
    b = Rotation.from_rotvec(np.radians(skew_deg) * np.cross(a, b) / np.linalg.norm(np.cross(a, b))).apply(b)
    ref = np.array([POSE_A_LIMB, POSE_B_LIMB])
    np.testing.assert_allclose(pose_two(a, b), pose_wahba(np.array([a, b]), ref), atol=1e-9)


@pytest.mark.parametrize("angle", [0.0, 20.0, 170.0])
def test_refuses_poses_too_close(angle):
    a = np.array([0.0, 0, 1])
    b = Rotation.from_euler("x", angle, degrees=True).apply(a)
    with pytest.raises(CalibrationError, match=rf"sensor 3: poses A and B read {angle:.0f} deg apart "
                                               r"\(expected about 90\); the sensor did not turn"):
        pose_calibrate(np.array([a, b]), sensor=2)


def test_wahba_takes_more_poses_and_averages_noise():
    rng = np.random.default_rng(5)
    M = Rotation.random(random_state=9).as_matrix()
    ref = np.array([POSE_A_LIMB, POSE_B_LIMB, [0, -1.0, 0], [0, 0, -1.0]])
    meas = ref @ M.T + 0.01 * rng.standard_normal(ref.shape)
    got4, _ = pose_calibrate(meas, ref)
    got2, _ = pose_calibrate(meas[:2], ref[:2])
    err = lambda R: np.degrees(Rotation.from_matrix(R @ M.T).magnitude())
    assert err(got4) < 1.0 and err(got2) < 2.0


def test_cross_axis_fit_needs_more_than_six_orientations():
    rng = np.random.default_rng(4)
    true = RangeCalibration(np.full(15, 0.01), np.full(15, 0.3), "truth")
    six = true.to_values(np.repeat(np.repeat(AXES6, 5, axis=0)[:, None, :], 5, axis=1))
    with pytest.raises(CalibrationError, match="needs 9 distinct still orientations, the range recording has 6"):
        fit_ellipsoid(six, np.ones((len(six), 5), bool), cross=True)
    T = np.array([[1, 0.02, -0.01], [0, 1, 0.015], [0, 0, 1]])
    truec = RangeCalibration(true.offset, true.gain, "truth", cross=np.tile(T, (5, 1, 1)))
    f = still_readings(rng, n_extra=40)
    cal = fit_ellipsoid(truec.to_values(f), np.ones((len(f), 5), bool), cross=True)
    np.testing.assert_allclose(cal.cross, truec.cross, atol=1e-6)
    np.testing.assert_allclose(cal.gain, truec.gain, rtol=1e-6)
