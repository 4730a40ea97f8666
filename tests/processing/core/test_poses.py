"""processing/core/poses.py: a sensor that reads no gravity in the poses is named as the cause
(unplugged, or another board's calibration), not reported as a missing pose B."""
from __future__ import annotations

import numpy as np
import pytest

from processing.core.poses import PoseError, calibrate_poses, find_poses

RATE = 60.0


def _poses_take(dead: int | None = None, scale: float = 1.0):
    """Pose A (every sensor's z up) 0-2 s, a move, pose B (x down) 3-5 s; sensor `dead` reads 0 g."""
    t = np.arange(0, 5.5, 1 / RATE)
    f = np.zeros((len(t), 5, 3))
    f[t < 2.0] = [0.0, 0.0, 1.0]
    move = (t >= 2.0) & (t < 3.0)
    w = (t[move] - 2.0) * np.pi / 2
    f[move] = np.stack([np.sin(w), 0 * w, np.cos(w)], axis=-1)[:, None, :]
    f[t >= 3.0] = [1.0, 0.0, 0.0]
    f *= scale
    f += np.random.default_rng(3).normal(0, 0.002, f.shape)
    if dead is not None:
        f[:, dead] = np.random.default_rng(4).normal(0, 0.002, (len(t), 3))
    return t, np.arange(len(t)), f


def test_poses_of_working_sensors_are_found_and_calibrated():
    t, seq, f = _poses_take()
    a, b = find_poses(t, seq, f)
    assert a[0] < 2.0 <= b[0]
    mountings, _ = calibrate_poses(t, f, a, b)
    assert mountings.shape == (5, 3, 3)


@pytest.mark.parametrize("dead", [0, 2, 4])
def test_an_unplugged_sensor_is_named_when_the_poses_are_searched(dead):
    t, seq, f = _poses_take(dead)
    with pytest.raises(PoseError, match=rf"sensor {dead + 1} reads 0.00 g held still in pose A.*1 g"):
        find_poses(t, seq, f)


def test_an_unplugged_sensor_is_named_when_the_poses_are_given():
    t, _, f = _poses_take(1)
    with pytest.raises(PoseError, match=r"sensor 2 reads 0.00 g held still in pose A \(0.2-1.8 s\)"):
        calibrate_poses(t, f, (0.2, 1.8), (3.2, 5.0))


def test_another_boards_calibration_reading_far_from_1g_is_said():
    t, seq, f = _poses_take(scale=0.4)
    with pytest.raises(PoseError, match=r"sensor 1 reads 0.40 g.*range calibration this board's"):
        find_poses(t, seq, f)


@pytest.mark.parametrize("unworn", ["on the table", "unplugged"])
def test_sensors_the_rig_does_not_use_need_not_be_worn(unworn):
    """The arm rig's three sensors worn, s4 and s5 lying still on the table (or unplugged): the
    poses of the worn ones are found and calibrated; the others keep the identity, marked unused
    (every sensor had to do the poses: 'no later still pose that differs from it on every sensor')."""
    t, seq, f = _poses_take()
    worn = f.copy()
    if unworn == "on the table":
        f[:, 3:] = worn[0, 3:]
    else:
        f[:, 3:] = np.random.default_rng(5).normal(0, 0.002, (len(t), 2, 3))
    with pytest.raises(PoseError):
        find_poses(t, seq, f)
    a, b = find_poses(t, seq, f, sensors=[0, 1, 2])
    assert (a, b) == find_poses(t, seq, worn)
    mountings, rows = calibrate_poses(t, f, a, b, sensors=[0, 1, 2])
    full, _ = calibrate_poses(t, worn, a, b)
    assert np.allclose(mountings[:3], full[:3]) and np.allclose(mountings[3:], np.eye(3))
    assert [r.get("unused", False) for r in rows] == [False] * 3 + [True] * 2
    assert all(np.allclose(r["mounting"], m) for r, m in zip(rows, mountings))


def test_a_worn_sensor_is_named_by_its_own_number_among_the_worn():
    t, seq, f = _poses_take(dead=3)
    with pytest.raises(PoseError, match=r"sensor 4 reads 0.00 g"):
        find_poses(t, seq, f, sensors=[1, 3])
    with pytest.raises(PoseError, match=r"sensor 4 reads 0.00 g"):
        calibrate_poses(t, f, (0.2, 1.8), (3.2, 5.0), sensors=[1, 3])
