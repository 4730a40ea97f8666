"""A keyed BVH retimed from a take (processing/retime/keyed.py): the keys are the motion itself,
only warped in time, so the match is expected well inside a frame."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from processing.motions import DEFAULT_BONES, builtin

WARP_SEED = 3


@pytest.fixture(scope="module", params=["slot", "cycle"])
def warped(tmp_path_factory, request):
    """The built-in walk's keys, and a take of them played 0.75x-1.3x of their speed (smooth),
    from a board that reads each input in its own slot, and from one that samples all of a
    cycle's inputs at its start (as the renderer behind ../shared/data does)."""
    from processing.bvh import write_bvh
    from processing.cli import main
    from processing.simulate.pairs import played
    from processing.simulate.render import render_range, render_take
    from processing.simulate.settings import LineInSettings
    d = tmp_path_factory.mktemp(f"keyed_{request.param}_")
    motion = builtin("walk")
    write_bvh(d / "anim.bvh", motion)
    rng = np.random.default_rng(WARP_SEED)
    s = np.linspace(0, motion.duration_s, 200)
    rate = np.exp(np.interp(s, np.linspace(0, motion.duration_s, 5), rng.uniform(np.log(0.75), np.log(1.3), 5)))
    out_s = np.r_[0.0, np.cumsum(np.diff(s) / rate[1:])]
    render_range(9, LineInSettings(seed=9, sample_at=request.param)).write(d, "range")
    assert main(["calibrate-range", str(d / "range.wav"), "-o", str(d / "board.toml")]) == 0
    take = d / "natural"
    take.mkdir()
    tk = render_take(played(motion, out_s, s), list(DEFAULT_BONES), 1.0, 9,
                     LineInSettings(seed=10, sample_at=request.param))
    tk.write(take, "natural")
    (take / "take.toml").write_text('segments = ["natural.wav"]\nrange = "../board.toml"\nrig = "full_body"\n')
    (d / "bones.toml").write_text("".join(f's{k + 1} = "{b}"\n' for k, b in enumerate(DEFAULT_BONES)))
    return d, motion, s, out_s, tk.meta["motion_start_s"]


def test_a_hidden_warp_of_the_keys_is_found_within_half_a_frame(warped):
    from processing.bvh import read_bvh
    from processing.retime.keyed import retime_keyed_bvh
    d, motion, src_s, out_s, start = warped
    res, used, _ = retime_keyed_bvh(read_bvh(d / "anim.bvh"), d / "natural", bones_table=d / "bones.toml")
    assert sorted(used) == [0, 1, 2, 3, 4]
    tm = res.time_map
    true = start + np.interp(tm.src_s - motion.times[0], src_s, out_s)
    err = np.abs(tm.dst_s - true) * 60.0
    # the walk is periodic: a step slipped would be ~30 frames; the signed error has no offset either
    assert np.median(err) <= 0.5, np.median(err)
    assert abs(np.median(tm.dst_s - true)) * 60 <= 0.3


def test_a_sensor_at_its_rail_is_left_out_with_its_grid_neighbours():
    from processing.retime.keyed import _at_rail
    mount = Rotation.from_euler("zyx", [30, -20, 50], degrees=True).as_matrix()
    mountings = np.stack([mount] * 5)
    sensor = np.zeros((9, 5, 3))
    sensor[:, :, 2] = 1.0
    sensor[4, 1, 0] = 2.0  # sensor 2's x axis at the +2 g rail
    limb = np.einsum("sji,nsj->nsi", mountings, sensor)  # what the take's readings hold
    rail = _at_rail(limb, mountings)
    assert rail[3:6, 1].all() and rail.sum() == 3


def test_a_bvh_retimes_with_no_bone_table_when_its_joints_have_the_usual_names(warped, tmp_path, capsys):
    """The built-in walk names its joints as Mixamo does (RightArm, RightForeArm, ...): the
    command finds the rig's five bones itself and says which it used."""
    from processing.cli import main
    from processing.retime.timemap import read_csv
    d, motion, src_s, out_s, start = warped
    out = tmp_path / "out.bvh"
    assert main(["retime", str(d / "anim.bvh"), "--take", str(d / "natural"), "-o", str(out)]) == 0
    said = capsys.readouterr().out
    assert "s1 on RightArm->RightForeArm" in said and "s5 on RightLeg->RightFoot" in said, said
    tm = read_csv(out.with_suffix(".timemap.csv"))
    true = start + np.interp(tm.src_s - motion.times[0], src_s, out_s)
    assert np.median(np.abs(tm.dst_s - true)) * 60.0 <= 0.5


def test_the_boards_slot_timing_keeps_the_keys_on_time(warped):
    """The keys have no slot offsets, the take's readings do or do not: the board file's
    measured slot timing says which; read the wrong way, the map runs a constant lag."""
    import re

    from processing.bvh import read_bvh
    from processing.retime.keyed import retime_keyed_bvh
    d, motion, src_s, out_s, start = warped
    board = d / "board.toml"
    text = board.read_text()
    measured = float(re.search(r"^slot_timing = (\S+)$", text, re.M).group(1))
    assert measured == (1.0 if "slot" in d.name else 0.0)
    board.write_text(text.replace(f"slot_timing = {measured}", f"slot_timing = {1.0 - measured}"))
    try:
        res, _, _ = retime_keyed_bvh(read_bvh(d / "anim.bvh"), d / "natural", bones_table=d / "bones.toml")
    finally:
        board.write_text(text)
    tm = res.time_map
    true = start + np.interp(tm.src_s - motion.times[0], src_s, out_s)
    assert abs(np.median(tm.dst_s - true)) * 60 > 0.35  # about half a frame the wrong way


def test_the_shared_walks_own_bvh_lands_on_its_take_within_a_fraction_of_a_frame(tmp_path):
    """The thesis's case on a take the project did not render: the shared walk's source BVH
    retimed onto the walk take (worn as the arm_leg rig: s3 on the right hand). The take's
    renderer samples every input at the cycle's start (its range recording says so), and the
    low-passed DTW leaves the refinement in two wrong places that the sharper retry does not."""
    import json

    from processing.bvh import read_bvh
    from processing.cli import main
    from processing.retime.keyed import retime_keyed_bvh
    shared = Path(__file__).resolve().parents[3] / ".." / "shared" / "data"
    takes = shared / "takes"
    assert main(["calibrate-range", str(takes / "board7_range.wav"), "-o", str(tmp_path / "b.toml")]) == 0
    take = tmp_path / "walk"
    take.mkdir()
    (take / "take.toml").write_text(f'segments = ["{takes / "board7_take_walk_natural.wav"}"]\n'
                                    'range = "../b.toml"\nrig = "arm_leg"\n')
    truth = json.loads((takes / "board7_take_walk_natural.truth.json").read_text())
    motion = read_bvh(shared / "bvh" / truth["source"])
    res, bones, _ = retime_keyed_bvh(motion, take)
    assert bones[2] == "rhand->RFingers"
    tm = res.time_map
    rows = tm.src_s > motion.times[0] + 0.05
    err = (tm.dst_s - (truth["motion_start_s"] + tm.src_s))[rows] * 60.0
    assert abs(np.median(err)) <= 0.2 and np.median(np.abs(err)) <= 0.5 and np.percentile(np.abs(err), 95) <= 2.0


def test_a_joint_the_bone_table_names_wrongly_is_refused_not_dropped():
    """forearm_r = "NoSuch" in --bones: the match went on without that sensor, without a word."""
    from processing.errors import InputError
    from processing.motions import builtin
    from processing.retime.keyed import sensor_bones
    from processing.rig import load_rig

    motion, rig = builtin("reach"), load_rig("full_body")
    assert len(sensor_bones(motion, rig, {"s2": DEFAULT_BONES[1]})) == 5
    for key in ("forearm_r", "s2"):
        with pytest.raises(InputError, match=rf"^b.toml: {key} = 'NoSuch': no joint named 'NoSuch'"):
            sensor_bones(motion, rig, {key: "NoSuch"}, "b.toml")
    with pytest.raises(InputError, match=r"^b.toml: 'forarm_r' is not a sensed bone"):
        sensor_bones(motion, rig, {"forarm_r": "NoSuch"}, "b.toml")
