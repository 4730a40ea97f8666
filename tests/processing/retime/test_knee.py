"""The shin sees its knee from the side a knee bends (processing/retime/knee.py, predict.py)."""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from processing.retime.knee import SensedLeg, knee_flip, sensed_leg
from processing.retime.predict import G_M_S2, slow_model
from processing.rig import load_rig, parse_rig

RATE = 60.0
PACE = 4.0  # the slow take plays the stride four times slower
THIGH_M, SHIN_M, LEVER = 0.44, 0.42, 0.55
TURN_Z = Rotation.from_euler("z", 180, degrees=True).as_matrix()


def _leg(s):
    """World directions (n, 3) of a thigh swinging forward of the vertical and a shin behind it
    (a walk's knee, bent backwards), s: natural seconds."""
    swing = np.radians(17.5 + 12.5 * np.sin(2 * np.pi * 0.9 * s))
    thigh = np.stack([np.sin(swing), 0 * s, -np.cos(swing)], axis=1)
    shin = np.stack([-np.sin(swing), 0 * s, -np.cos(swing)], axis=1)  # mirrored: behind
    return thigh, shin


def _frames(d):
    """Limb-to-world (n, 3, 3): x along the bone, y to the left."""
    y = np.broadcast_to([0.0, 1.0, 0.0], d.shape)
    return np.stack([d, y, np.cross(d, y)], axis=2)


def _take(s):
    """Truth of the leg at natural times s: rotations (n, 5, 3, 3), shin sensor position and
    its readings (n, 3)."""
    thigh, shin = _leg(s)
    rt, rs = _frames(thigh), _frames(shin)
    pos = THIGH_M * thigh + LEVER * SHIN_M * shin
    acc = np.gradient(np.gradient(pos, s, axis=0), s, axis=0)
    f = np.einsum("nji,nj->ni", rs, acc / G_M_S2 + [0.0, 0.0, 1.0])
    rot = np.broadcast_to(np.eye(3), (len(s), 5, 3, 3)).copy()
    rot[:, 3], rot[:, 4] = rt, rs
    return rot, pos, f


def _slow_model(leg):
    """The slow take's model as a heading-zero capture gives it: the shin, leaning back, is
    seen turned half a turn (leaning forward like its thigh), and so is its skeleton; its
    readings are the true limb's (a turn about the vertical leaves gravity where it is)."""
    u = np.arange(0.0, 8.0 * PACE, 1 / RATE)
    rot, pos_true, _ = _take(u / PACE)
    acc = np.gradient(np.gradient(pos_true, u, axis=0), u, axis=0)
    f = np.zeros((len(u), 5, 3))
    f[..., 2] = 1.0
    f[:, 4] = np.einsum("nji,nj->ni", rot[:, 4], acc / G_M_S2 + [0.0, 0.0, 1.0])
    rot[:, 4] = TURN_Z @ rot[:, 4]
    pos = np.zeros((len(u), 5, 3))
    pos[:, 3] = LEVER * THIGH_M * rot[:, 3, :, 0]
    pos[:, 4] = THIGH_M * rot[:, 3, :, 0] + LEVER * SHIN_M * rot[:, 4, :, 0]
    return slow_model(RATE, 0.0, f, rot, pos, pace=PACE, leg=leg)


def test_the_rigs_sensed_leg_is_found_from_its_bones():
    assert sensed_leg(load_rig("full_body")) == SensedLeg(3, 4, 0.44)
    assert sensed_leg(load_rig("arm_leg")) == SensedLeg(3, 4, 0.44)
    assert sensed_leg(load_rig("arm")) is None
    # another order of the sensors; then a sensed spine above the leg: the hip moves, no leg
    rig = {"name": "legs", "root": {"name": "hips", "position_m": [0, 0, 1]},
           "bone": [{"name": "thigh", "length_m": 0.4, "rest": [0, 0, -1], "sensor": "s2"},
                    {"name": "shin", "parent": "thigh", "length_m": 0.4, "rest": [0, 0, -1], "sensor": "s1"}]}
    assert sensed_leg(parse_rig(rig)) == SensedLeg(1, 0, 0.4)
    rig["bone"] = [{"name": "spine", "length_m": 0.1, "rest": [0, 0, 1], "sensor": "s3"}] + \
        [{**rig["bone"][0], "parent": "spine"}, rig["bone"][1]]
    assert sensed_leg(parse_rig(rig)) is None


def test_a_shin_seen_from_the_wrong_side_is_predicted_from_the_bending_side():
    t = np.arange(1.0, 7.0, 1 / RATE)
    _, _, f_true = _take(t)
    u, ones = t * PACE, np.full(len(t), PACE)
    leg = sensed_leg(load_rig("full_body"))
    err = {}
    for name, lg in (("fixed", None), ("knee", leg)):
        pred = _slow_model(lg).predict(u, ones, np.zeros(len(t)))[:, 4]
        err[name] = float(np.sqrt(np.mean((pred - f_true) ** 2)))
    assert err["knee"] < 0.02 < 0.1 < err["fixed"], err


def test_the_flip_needs_a_knee_bent_the_wrong_way():
    s = np.arange(0.0, 2.0, 1 / RATE)
    rot, _, _ = _take(s)
    leg = SensedLeg(3, 4, THIGH_M)
    rot[:, 4] = TURN_Z @ rot[:, 4]
    assert np.all(knee_flip(rot, leg) == 1.0)  # seen leaning forward as far as its thigh: turned
    rot[:, 3] = Rotation.from_euler("y", -60, degrees=True).as_matrix() @ rot[:, 3]
    assert np.all(knee_flip(rot, leg) == 0.0)  # a thigh lifted well ahead: a knee bent either way, kept


def test_the_prediction_slopes_with_a_leg_match_finite_differences():
    model = _slow_model(sensed_leg(load_rig("full_body")))
    rng = np.random.default_rng(3)
    m = 50
    u = rng.uniform(2.0, 28.0, m)
    ud, udd = rng.uniform(1.0, 6.0, m), rng.normal(0.0, 3.0, m)
    h = 1e-6
    # the interpolation is piecewise linear: a central difference within one grid cell
    u = (np.floor(u * RATE) + 0.5) / RATE
    du, dv, da, _ = model.jacobian_parts(u, ud, udd)
    # the readings' own slope is their smoothed derivative (predict.py): the dynamics' is checked
    du = du - model.sample(u).df

    def dyn(u_):
        return model.predict(u_, ud, udd) - model.sample(u_).f

    fd_u = (dyn(u + h) - dyn(u - h)) / (2 * h)
    fd_v = (model.predict(u, ud + h, udd) - model.predict(u, ud - h, udd)) / (2 * h)
    fd_a = (model.predict(u, ud, udd + h) - model.predict(u, ud, udd - h)) / (2 * h)
    for fd, an in ((fd_u, du), (fd_v, dv), (fd_a, da)):
        assert np.allclose(fd, an, rtol=1e-4, atol=1e-6 * max(1.0, np.abs(an).max()))
    assert np.abs(du[:, 4]).max() > 0.1  # the shin's slope is there to check
