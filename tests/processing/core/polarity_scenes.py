"""Synthetic recordings for the polarity tests: inputs or sensors that never move.

The board is held in a series of still poses joined by smooth moves (an actor
holding positions). A sensor whose input k "never moves" only ever turns about
its own axis k, which stays level: that axis reads 0 g throughout.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from processing.core.calibration import RangeCalibration
from processing.core.layout import N_SENSORS
from processing.simulate import LineInSettings, Trajectory, make_board, render_linein

HOLD_S, MOVE_S = 0.8, 0.5  # a still pose, then a move to the next


def _level_axis_frame(axis: int, rng) -> Rotation:
    """A rotation taking sensor axis `axis` to a random horizontal direction."""
    e = np.eye(3)[axis]
    az = rng.uniform(0, 2 * np.pi)
    target = np.array([np.cos(az), np.sin(az), 0.0])
    r, _ = Rotation.align_vectors([target], [e])
    return r


def still_scene(duration_s: float, still_inputs=(), still_sensors=(), seed: int = 0,
                start_still_s: float = 0.0) -> Trajectory:
    """Knots every 0.05 s; poses change every HOLD_S + MOVE_S, after the first
    pose has been held for `start_still_s` more."""
    rng = np.random.default_rng(seed)
    n_poses = int(np.ceil(duration_s / (HOLD_S + MOVE_S))) + 1
    t = np.arange(0, duration_s + 0.05, 0.05)
    seg = np.maximum(t - start_still_s, 0) / (HOLD_S + MOVE_S)
    k = np.minimum(np.floor(seg).astype(int), n_poses - 2)
    frac = np.clip((seg - k) * (HOLD_S + MOVE_S) - HOLD_S, 0, MOVE_S) / MOVE_S
    u = 0.5 - 0.5 * np.cos(np.pi * frac)  # eased move
    quats = np.empty((len(t), N_SENSORS, 4))
    for s in range(N_SENSORS):
        if s in still_sensors:
            quats[:, s] = Rotation.random(random_state=rng).as_quat()
            continue
        axes = [i % 3 for i in still_inputs if i // 3 == s]
        if axes:  # turns only about that axis, which stays level
            base = _level_axis_frame(axes[0], rng)
            ang = rng.uniform(-np.pi, np.pi, n_poses)
            a = ang[k] + (ang[k + 1] - ang[k]) * u
            quats[:, s] = (base * Rotation.from_rotvec(np.outer(a, np.eye(3)[axes[0]]))).as_quat()
            continue
        poses = Rotation.random(n_poses, random_state=rng)
        rv = (poses[k].inv() * poses[k + 1]).as_rotvec()
        quats[:, s] = (poses[k] * Rotation.from_rotvec(rv * u[:, None])).as_quat()
    return Trajectory(t, quats, np.zeros((len(t), N_SENSORS, 3)))


def render_scene(traj: Trajectory, invert=False, swap=False, seed=0, board_seed=3):
    s = LineInSettings(duration_s=traj.duration_s - 0.05, seed=seed, invert=invert, swap=swap)
    board = make_board(board_seed)
    audio, truth = render_linein(s, traj, board, mount_override=Rotation.identity(N_SENSORS))
    return audio, truth, board, s


def true_calibration(board, settings) -> RangeCalibration:
    """The board's range calibration as a perfect `mocap calibrate-range` would find it."""
    g = settings.gain_fs_per_v
    return RangeCalibration(g * (board.zero_v - board.ref_v), g * board.sens_v_per_g, "ellipsoid", 0.0)
