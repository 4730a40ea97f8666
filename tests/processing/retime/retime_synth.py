"""Synthetic retiming cases with known truth: a hand path, a smooth monotone time warp,
sparse keys on the warped timing, and the sensor's specific force on the true timing."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation

from processing.retime.accel import G_MPS2
from processing.retime.keys import Channel, KeyedAnimation

LEAD_S = 0.3
MOUNT = Rotation.from_euler("xyz", [20, -35, 70], degrees=True)  # the sensor on the hand


def hand_path(t: np.ndarray) -> np.ndarray:
    """(n, 3) metres, z up: swings with a few sharp strokes (acceleration peaks)."""
    strokes = sum(0.08 * np.tanh((t - c) / 0.05) for c in (1.1, 2.3, 3.2, 4.6))
    return np.stack([0.3 * np.sin(2 * np.pi * 0.7 * t) + strokes,
                     0.15 * np.cos(2 * np.pi * 1.3 * t + 0.5),
                     1.2 + 0.2 * np.sin(2 * np.pi * 0.45 * t) ** 3 - 0.5 * strokes], axis=1)


def warp(t: np.ndarray, T: float, a=(0.2, -0.1, 0.05), scale=1.1) -> np.ndarray:
    """Animator time s = w(t): w' = scale (1 + sum a_k cos(pi k t / T)) > 0."""
    k = np.arange(1, len(a) + 1)[:, None]
    return scale * (t + T * np.sum(np.array(a)[:, None] * np.sin(np.pi * k * t / T) / (np.pi * k), axis=0))


@dataclass
class Case:
    anim: KeyedAnimation
    key_s: np.ndarray  # key times (animator)
    true_s: np.ndarray  # their true performance times
    sensor_t: np.ndarray
    sensor_f: np.ndarray  # (n, 3) g, calibrated, sensor frame


def make_case(T=6.0, key_step=0.1, seed=0, a=(0.2, -0.1, 0.05), scale=1.1, noise_g=0.01) -> Case:
    rng = np.random.default_rng(seed)
    tt = np.linspace(0, T, 4001)
    ss = warp(tt, T, a, scale)
    key_s = np.arange(0, ss[-1] + 1e-9, key_step)
    true_t = np.interp(key_s, ss, tt)
    p = hand_path(true_t)
    chans = {c: Channel(key_s, p[:, i], "cubic") for i, c in enumerate(("location_x", "location_y", "location_z"))}
    anim = KeyedAnimation({"hand": chans}, unit_m=1.0, up="z")
    ts = np.sort(np.arange(0, T + 2 * LEAD_S, 1 / 59.3) + rng.normal(0, 1e-4, int(np.ceil((T + 2 * LEAD_S) * 59.3))))
    spline = CubicSpline(tt, hand_path(tt), axis=0)
    tm = np.clip(ts - LEAD_S, 0, T)
    acc = spline(tm, 2) / G_MPS2
    acc[(ts < LEAD_S) | (ts > LEAD_S + T)] = 0
    f = MOUNT.apply(acc + [0, 0, 1.0])
    return Case(anim, key_s, true_t + LEAD_S, ts, f + rng.normal(0, noise_g, f.shape))


def with_still_tail(c: Case, tail_s: float, seed: int = 0, noise_g: float = 0.01) -> Case:
    """The case with the actor standing still `tail_s` longer after the motion (the sensor at
    rest, with its noise): a take recorded on past the acting."""
    rng = np.random.default_rng(seed)
    dt = float(np.median(np.diff(c.sensor_t)))
    extra = c.sensor_t[-1] + dt * np.arange(1, int(tail_s / dt) + 1)
    rest = MOUNT.apply(np.tile([0, 0, 1.0], (len(extra), 1))) + rng.normal(0, noise_g, (len(extra), 3))
    return Case(c.anim, c.key_s, c.true_s, np.r_[c.sensor_t, extra], np.r_[c.sensor_f, rest])
