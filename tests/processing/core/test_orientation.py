"""Tilt from gravity: exact elevation under any roll, the smallest rotation's cases."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial.transform import Rotation

from processing.core.orientation import elevation_deg, tilt

angles = st.floats(-179, 179)


def reading(R):
    """Limb-frame rest reading for a limb at orientation R (limb -> world): R^T e_z."""
    return R.inv().apply([0, 0, 1.0])


@settings(max_examples=100, deadline=None)
@given(st.floats(-89, 89), angles, angles)
def test_pitch_roll_gives_elevation_under_any_roll_and_heading_from_yaw(el, roll, yaw):
    R = Rotation.from_euler("ZYX", [yaw, -el, roll], degrees=True)
    d, q = tilt(reading(R)[None, None], "pitch-roll", np.radians(yaw))
    np.testing.assert_allclose(d[0, 0], R.apply([1.0, 0, 0]), atol=1e-9)
    np.testing.assert_allclose(Rotation.from_quat(q[0, 0], scalar_first=True).as_matrix(), R.as_matrix(), atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1), st.floats(-7, 7))
def test_pitch_roll_closed_form_equals_scipy_rotation(fx, fy, fz, yaw):
    """The device's numpy formulas are scipy's Rotation.from_euler("ZYX"), sign included."""
    f = np.array([fx, fy, fz])
    if np.linalg.norm(f) < 1e-6:
        return
    d, q = tilt(f[None, None], "pitch-roll", yaw)
    pitch, roll = -np.arctan2(fx, np.hypot(fy, fz)), np.arctan2(fy, fz)
    R = Rotation.from_euler("ZYX", [yaw, pitch, roll])
    np.testing.assert_allclose(d[0, 0], R.apply([1.0, 0, 0]), atol=1e-12)
    np.testing.assert_allclose(q[0, 0], R.as_quat(scalar_first=True), atol=1e-12)


def test_device_orientation_needs_no_scipy():
    """The daemon's memory budget has no room for scipy.spatial (docs/BENCHMARKS.md)."""
    import subprocess
    import sys
    code = ("import sys, numpy as np; from processing.core.orientation import tilt, limb_force; "
            "tilt(limb_force(np.ones((2, 5, 3)), np.tile(np.eye(3), (5, 1, 1)))); "
            "bad = [m for m in sys.modules if m.startswith('scipy')]; print(bad); sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


@settings(max_examples=100, deadline=None)
@given(st.floats(-89, 89), angles, angles)
def test_paper_method_gets_the_elevation(el, roll, yaw):
    R = Rotation.from_euler("ZYX", [yaw, -el, roll], degrees=True)
    d, q = tilt(reading(R)[None, None], "paper")
    assert abs(elevation_deg(d[0, 0]) - el) < 1e-7
    # the quaternion is the rotation whose x axis is the direction, scalar first, unit
    np.testing.assert_allclose(np.linalg.norm(q), 1, atol=1e-12)
    np.testing.assert_allclose(Rotation.from_quat(q[0, 0], scalar_first=True).apply([1.0, 0, 0]), d[0, 0], atol=1e-12)


def test_equation_14_as_printed_mirrors_the_elevation():
    """S e_x (thesis eq. 14 verbatim) has the opposite elevation of S^-1 e_x."""
    R = Rotation.from_euler("ZYX", [0, -30, 10], degrees=True)
    d, q = tilt(reading(R)[None, None], "paper")
    S = Rotation.from_quat(q[0, 0], scalar_first=True).inv()
    assert elevation_deg(d[0, 0]) == pytest.approx(30)
    assert elevation_deg(S.apply([1.0, 0, 0])) == pytest.approx(-30)


def test_upside_down_smallest_rotation_is_defined_and_continuous():
    """Reading exactly opposite the reference: the bone is horizontal, no NaN; tiny
    perturbations do not flip the elevation."""
    d, q = tilt(np.array([[[0, 0, -1.0]]]), "paper")
    assert np.all(np.isfinite(d)) and np.all(np.isfinite(q))
    assert elevation_deg(d[0, 0]) == pytest.approx(0, abs=1e-9)
    for eps in (1e-9, -1e-9, 1e-6):
        d2, _ = tilt(np.array([[[eps, 0, -1.0]]]), "paper")
        assert abs(elevation_deg(d2[0, 0])) < 1e-3


def test_bad_readings_give_nan_and_bad_method_is_refused():
    d, q = tilt(np.array([[[np.nan, 0, 1]], [[0, 0, 0]]]))
    assert np.isnan(d).all() and np.isnan(q).all()
    with pytest.raises(ValueError, match="unknown orientation method 'euler'"):
        tilt(np.zeros((1, 1, 3)), "euler")


def test_core_modules_import_nothing_of_ours_outside_core():
    import subprocess
    import sys
    code = ("import sys; import processing.core.calibration, processing.core.orientation, "
            "processing.core.dynamic, processing.core.still; "
            "bad = [m for m in sys.modules if m.startswith('processing.') and not m.startswith('processing.core')]; "
            "print(bad); sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
