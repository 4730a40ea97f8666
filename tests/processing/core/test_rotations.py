"""processing/core/rotations.py: the batched products and slerp agree with scipy's Rotation."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation, Slerp

from processing.core.rotations import compose, euler_quat, quat_multiply, rotvec, slerp


def angle_between(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    return (Rotation.from_quat(p).inv() * Rotation.from_quat(q)).magnitude()


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), n=st.integers(1, 50))
def test_products_are_scipys(seed, n):
    a, b = Rotation.random(n, random_state=seed), Rotation.random(n, random_state=seed + 1)
    assert angle_between(compose(a, b).as_quat(), (a * b).as_quat()).max() < 1e-12
    one = Rotation.random(random_state=seed + 2)  # a single rotation broadcasts
    assert angle_between(quat_multiply(one.as_quat(), b.as_quat()), (one * b).as_quat()).max() < 1e-12


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), spread=st.sampled_from([1e-9, 1e-4, 0.5, 3.1]))
def test_slerp_follows_scipys_geodesic_and_hits_the_ends(seed, spread):
    """Any angle, tiny ones included (the linear blend there), and the sign of q1 ignored."""
    rng = np.random.default_rng(seed)
    q0 = Rotation.random(20, random_state=seed)
    q1 = Rotation.from_rotvec(rng.normal(size=(20, 3)) * spread / np.sqrt(3)) * q0
    f = rng.uniform(0, 1, 20)
    flipped = np.where(rng.uniform(size=(20, 1)) < 0.5, -1.0, 1.0) * q1.as_quat()
    got = slerp(q0.as_quat(), flipped, f)
    want = np.array([Slerp([0, 1], Rotation.concatenate([q0[i], q1[i]]))(f[i]).as_quat() for i in range(20)])
    assert angle_between(got, want).max() < 1e-9
    assert angle_between(slerp(q0.as_quat(), flipped, np.zeros(20)), q0.as_quat()).max() < 1e-12
    assert angle_between(slerp(q0.as_quat(), flipped, np.ones(20)), q1.as_quat()).max() < 1e-12


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), order=st.sampled_from(["ZXY", "ZYX", "XZY", "XYZ", "YXZ", "YZX", "XYX", "Z"]))
def test_euler_quaternions_are_scipys_intrinsic_ones(seed, order):
    angles = np.random.default_rng(seed).uniform(-4, 4, (30, len(order)))
    assert angle_between(euler_quat(order, angles), Rotation.from_euler(order, angles).as_quat()).max() < 1e-12


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), scale=st.sampled_from([1e-14, 1e-7, 0.3, 3.0, np.pi]))
def test_rotation_vectors_are_scipys(seed, scale):
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=(30, 3))
    r = Rotation.from_rotvec(axis / np.linalg.norm(axis, axis=1, keepdims=True) * rng.uniform(0, scale, (30, 1)))
    q = r.as_quat() * np.where(rng.uniform(size=(30, 1)) < 0.5, -1, 1)  # either sign
    assert np.abs(rotvec(q) - r.as_rotvec()).max() < 1e-12 or scale == np.pi
    assert angle_between(Rotation.from_rotvec(rotvec(q)).as_quat(), r.as_quat()).max() < 1e-12
