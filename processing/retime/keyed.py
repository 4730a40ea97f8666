"""A keyed full-body BVH as the slow side of two-pass retiming: the animator's keys retimed
from the actor's take on every sensor the take's rig maps onto the BVH's joints.

Each sensed rig bone names a BVH bone: by the rig's own bone names, or through a table
(`--bones FILE`, TOML: `forearm_r = "RightForeArm"` or `"RightForeArm->RightHand"`;
keys may also be sensors, `s2 = ...`). The BVH plays the part of the slow take: its
limbs' orientations and sensor positions give the readings at its own timing and the
dynamics at any other (predict.py). The BVH's limb frames agree with the take's (x along
the bone) up to a roll about the bone, which pose A fixes for the take but nothing fixes
for a BVH: the first alignment uses readings that do not depend on roll (along the bone,
and the size of the rest), then each sensor's roll is fitted and all three axes refine
from that map.
"""
from __future__ import annotations

import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.signal import savgol_filter

from ..errors import InputError, MocapError
from . import take_signals
from .predict import G_M_S2, SlowModel, slow_model
from .twopass import MIN_SAMPLES, RETRY_MARGIN_R2, TwoPassSettings, align_twopass

# The keys are the motion itself, not a capture: no orientation noise to smooth out of their
# accelerations (a slow take's POSITION_SMOOTH_S, 0.35 s, flattens a walk's steps and the
# readings no longer match). Savitzky-Golay needs 5 frames at least: 0.04 s is 5 frames at 120 fps.
KEY_SMOOTH_S = 0.04
KEY_SMOOTH_ORDER = 3  # the Savitzky-Golay fit's order: accelerations need at least 5 frames
KEYED_MIN_FRAMES = KEY_SMOOTH_ORDER + 2
# The DTW on both sides low-passed (Gaussian sigma, 60 Hz samples): the keys' steps and claps
# are sharp, and the take's saturate or fall between its cycles; left sharp, the DTW of a walk
# or a dribble slips a step where those spikes line up better than the limbs' swing.
KEYED_DTW_LOWPASS = 3.0
# Not aligned again without the worst-explained sensor, as a slow take's doubtful match is: on
# the nine keyed cases of the simulator that second alignment changed one, for the worse (p95
# 9.65 -> 11.1 frames), the keys' own retry below is what helps them; nor refined on coarser
# knots where the readings are loosely explained (twopass.LOOSE_FIT_KNOT_S: the keys are exact)
KEYED_SETTINGS = TwoPassSettings(dtw_lowpass=KEYED_DTW_LOWPASS, still_end_as_one=False, holds_as_one=False,
                                 retry_without_worst=False, loose_knot_s=0.0)
# A keyed match that explains less than this of the readings is aligned again with the DTW
# less low-passed, and the fit that explains clearly more is kept: on the shared walk take
# (the renderer behind ../shared/data) the low-passed DTW lands 10-20 frames off in places
# and the refinement keeps two of them (r² 0.889, p95 3.7 frames); sharper, r² 0.988, p95 0.29.
KEYED_DOUBT_R2 = 0.95
KEYED_RETRY_LOWPASS = 1.5


def bone_table(path) -> dict[str, str]:
    if path is None:
        return {}
    try:
        data = tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: no such bone-name table") from None
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{path}: not valid TOML ({e})") from None
    bad = [k for k, v in data.items() if not isinstance(v, str)]
    if bad:
        raise InputError(f"{path}: {bad[0]!r} must name a BVH joint as a string (\"RightForeArm\" or \"A->B\")")
    return data


def sensor_bones(motion, rig, table: dict[str, str], where: str = "bone table") -> dict[int, str]:
    """Sensor index -> BVH bone spec, for every sensed rig bone the BVH has: named by the
    table (a name it does not have is refused, not dropped), else a joint of the rig bone's own
    name, else found by the usual naming conventions (bone_names.py: CMU, Mixamo, Unity-style,
    Character Creator, Blender)."""
    from ..bone_names import guess_bone
    from ..simulate.scenes import resolve_bone

    known = {b.name for b in rig.bones} | set(rig.sensors)
    extra = sorted(set(table) - known)
    if extra:
        raise InputError(f"{where}: {extra[0]!r} is not a sensed bone or sensor of rig {rig.name!r} "
                         f"(bones: {', '.join(b.name for b in rig.bones if b.sensor)})")
    out = {}
    for b in rig.bones:
        if not b.sensor:
            continue
        given = table.get(b.name, table.get(b.sensor))
        for spec in [given] if given is not None else [b.name, guess_bone(motion, b.name)]:
            if spec is None:
                continue
            try:
                resolve_bone(motion, spec)
            except MocapError as e:
                if given is not None:  # the user's own name: say so, do not match without the sensor
                    key = b.name if b.name in table else b.sensor
                    raise InputError(f"{where}: {key} = {given!r}: {e}") from None
                continue
            out[int(b.sensor[1:]) - 1] = spec
            break
    if not out:
        raise InputError(f"the BVH has none of rig {rig.name!r}'s sensed bones "
                         f"({', '.join(b.name for b in rig.bones if b.sensor)}): give a bone-name table with --bones")
    return out


def keyed_model(motion, specs: dict[int, str], unit_m: float | None = None, smooth_s: float = KEY_SMOOTH_S) -> SlowModel:
    """The BVH's limbs as a prediction model (sensors not mapped are copies of a mapped one
    and are left out of the match)."""
    from scipy.spatial.transform import Rotation

    from ..simulate.scenes import guess_unit_m, motion_limbs

    unit_m = guess_unit_m(motion) if unit_m is None else unit_m
    order = sorted(specs)
    full = [specs[order[0]]] * 5
    for k in order:
        full[k] = specs[k]
    joint, bone, limb, _ = motion_limbs(motion, full, unit_m, take_signals.SENSOR_FRACTION)
    pos = joint + take_signals.SENSOR_FRACTION * bone
    rate = motion.fps
    rot = Rotation.from_quat(limb.reshape(-1, 4)).as_matrix().reshape(*limb.shape[:2], 3, 3)
    w = max(KEYED_MIN_FRAMES, int(round(smooth_s * rate)) | 1)
    w = min(w, len(pos) if len(pos) % 2 else len(pos) - 1)
    acc = savgol_filter(pos, w, KEY_SMOOTH_ORDER, deriv=2, delta=1 / rate, axis=0, mode="interp") / G_M_S2
    f = np.einsum("nsji,nsj->nsi", rot, acc + np.array([0.0, 0.0, 1.0]))  # Rᵀ(e_z + a/g)
    # the keys play at about natural pace: no slowdown-squared noise to smooth in natural time
    return slow_model(rate, float(motion.times[0]), f, rot, pos, reading_smooth_s=smooth_s,
                      position_smooth_s=smooth_s, dynamic_smooth_s=0.0, noisy_ends=False,
                      rests_beyond=False)


def _roll_fit(model: SlowModel, u, ud, udd, y, valid, sensors) -> SlowModel:
    """Each sensor's roll about its bone that best turns the predicted yz readings into the
    measured ones (closed form, 2-D Procrustes)."""
    p = model.predict(u, ud, udd)
    q = np.tile(np.eye(3), (5, 1, 1))
    for k in sensors:
        ok = valid[:, k].all(axis=1)
        a, b = p[ok, k, 1:], y[ok, k, 1:]
        phi = np.arctan2(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]), np.sum(a * b))
        c, s = np.cos(phi), np.sin(phi)
        q[k, 1:, 1:] = [[c, -s], [s, c]]
    turn = lambda v: np.einsum("sij,nsj->nsi", q, v)  # noqa: E731
    rt = np.einsum("sij,nsjk->nsik", q, model.rt)
    return SlowModel(model.rate_hz, model.u0_s, turn(model.f_g), turn(model.df_g), rt, model.dp, model.ddp,
                     model.rests_beyond)


def _at_rail(y, mountings) -> np.ndarray:
    """(m, 5) bool: a sensor with an axis at its rail here or on a grid neighbour (the grid
    interpolates between cycles). The keys' prediction is exact up to the sensor's range, so
    where a heel strike or a clap saturates it the reading says nothing of the timing."""
    from scipy.ndimage import binary_dilation

    from ..core.orientation import limb_force
    from .performance import saturated

    sensor_frame = limb_force(y, np.swapaxes(np.asarray(mountings), -1, -2))  # M f_limb
    return binary_dilation(saturated(sensor_frame).any(axis=2), np.ones((3, 1), bool))


def check_length(motion, where: str = "the BVH") -> None:
    need = max(KEYED_MIN_FRAMES, MIN_SAMPLES)  # its accelerations need 5; the alignment 16 samples a side
    if motion.n_frames < need:
        raise InputError(f"{where}: {motion.n_frames} frame(s); a BVH retimed on every sensor needs at least "
                         f"{need} (the match aligns its frames with the take's readings)")


def retime_keyed_bvh(motion, take_path, bones_table=None, unit_m=None, settings: TwoPassSettings = KEYED_SETTINGS,
                     where: str = "the BVH"):
    """(TwoPassResult, {sensor index: the BVH bone it was matched on}, the natural recording's
    span) for a keyed BVH (named `where` in messages) against a natural take."""
    check_length(motion, where)
    nat = take_signals.load(take_path)
    specs = sensor_bones(motion, nat.result.pose.rig, bone_table(bones_table), str(bones_table))
    used = sorted(specs)
    model = keyed_model(motion, specs, unit_m)
    t, y, v = take_signals.natural_side(nat)
    v = v & ~_at_rail(y, nat.result.mountings)[:, :, None]
    v[:, [k for k in range(5) if k not in used]] = False
    match = _align(model, t, y, v, settings, used)
    if match.confidence < KEYED_DOUBT_R2 and settings.dtw_lowpass != KEYED_RETRY_LOWPASS:
        # a candidate of its own: not handed back to the two-pass retry's low-pass
        again = _align(model, t, y, v, replace(settings, dtw_lowpass=KEYED_RETRY_LOWPASS, retry_lowpass=0.0), used)
        if again.confidence > match.confidence + RETRY_MARGIN_R2:
            match = again
    t_all = nat.readings.time_s
    return match, specs, (float(t_all[0]), float(t_all[-1]))


def _align(model: SlowModel, t, y, v, settings: TwoPassSettings, used):
    """Roll-free readings first (a BVH's roll about each bone is not the take's), each
    sensor's roll fitted on that map, then all three axes refined from it."""
    rough = replace(settings, channels="roll-free")
    first = align_twopass(model, t, y, v, rough, sensors=used)
    model = _roll_fit(model, first.fit.u_s, first.fit.udot, np.gradient(first.fit.udot, t), y, v, used)
    return align_twopass(model, t, y, v, settings, sensors=used, u_start=first.fit.u_s)
