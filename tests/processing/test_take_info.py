"""`mocap take-info`: a take's BVH clock, markers and sensor curves as JSON (for the Blender add-on)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from processing.bvh import read_bvh
from processing.cli import main
from processing.motions import builtin


@pytest.fixture(scope="module")
def take(tmp_path_factory):
    from processing.simulate import render_range, render_take

    base = tmp_path_factory.mktemp("info")
    render_range(board_seed=3).write(base, "range")
    assert main(["calibrate-range", str(base / "range.wav"), "-o", str(base / "board.toml")]) == 0
    render_take(builtin("arm-wave"), speed=0.5, board_seed=3).write(base / "src", "rec")
    t = base / "take"
    t.mkdir()
    (t / "rec.wav").symlink_to(base / "src" / "rec.wav")
    (t / "take.toml").write_text('range = "../board.toml"\n[export]\nfps = 25\n')
    assert main(["take-info", str(t), "-o", str(base / "info.json")]) == 0
    return json.loads((base / "info.json").read_text()), json.loads((base / "src" / "rec.truth.json").read_text())


def test_the_bvh_clock_matches_the_file(take):
    info, _ = take
    m = read_bvh(info["bvh"])
    assert info["frames"] == m.n_frames and info["fps"] == 25 and m.frame_time == pytest.approx(1 / 25)
    assert 0 <= info["bvh_t0_s"] < 0.05  # the first captured frame
    assert all(len(s["accel_minus_1g"]) == m.n_frames == len(s["elevation_deg"]) for s in info["sensors"])
    assert [s["bone"] for s in info["sensors"]] == ["upper_arm_r", "forearm_r", "upper_arm_l", "thigh_r", "shin_r"]
    w2e = np.array(info["world_to_export"])
    assert np.allclose(w2e @ [0, 0, 1], [0, 1, 0]) and info["units_per_m"] == 100  # full_body: Y up, cm


def test_markers_hold_the_poses_and_the_start_of_the_motion(take):
    info, truth = take
    mk = info["markers"]
    # the found intervals lie inside the truth's holds (pose A 0-2.0 s, pose B 3.1-5.0 s at least)
    assert 0 <= mk["pose_a"][0] < mk["pose_a"][1] <= 2.0 and 3.1 <= mk["pose_b"][0] < mk["pose_b"][1]
    # motion start: where some true limb direction first leaves its pose-B value by 1 degree
    t = np.array(truth["time_s"])
    d = np.array(truth["direction"])
    ref = d[np.searchsorted(t, truth["pose_b_s"][1])]
    angle = np.degrees(np.arccos(np.clip(np.einsum("tkc,kc->tk", d, ref), -1, 1))).max(1)
    left = t[np.flatnonzero((t > truth["pose_b_s"][1]) & (angle > 1.0))[0]]
    assert mk["pose_b"][1] < mk["motion_start"] and abs(mk["motion_start"] - left) < 0.2


def test_sensor_curves_follow_the_truth(take):
    info, truth = take
    ft = info["bvh_t0_s"] + np.arange(info["frames"]) / info["fps"]
    t = np.array(truth["time_s"])
    d = np.array(truth["direction"])
    for k, s in enumerate(info["sensors"]):
        true_el = np.degrees(np.arcsin(np.interp(ft, t, d[:, k, 2])))
        assert np.sqrt(np.mean((np.array(s["elevation_deg"]) - true_el) ** 2)) < 3.0, s["sensor"]
        acc = np.array(s["accel_minus_1g"])
        held = (ft > info["markers"]["pose_a"][0]) & (ft < info["markers"]["pose_a"][1])
        assert np.abs(acc[held]).max() < 0.02  # still: |a| is 1 g
    waving = np.abs(np.array(info["sensors"][1]["accel_minus_1g"]))  # the forearm swings
    assert waving[ft > info["markers"]["motion_start"]].max() > 0.05


def test_not_a_take_folder(tmp_path, capsys):
    assert main(["take-info", str(tmp_path / "nope"), "-o", str(tmp_path / "i.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a take folder" in err[0] and not (tmp_path / "i.json").exists()


def test_an_output_in_a_missing_folder_is_named_before_processing(tmp_path, capsys):
    """It processed the take, then said 'nodir/i.json.tmp: No such file or directory'."""
    out = tmp_path / "nodir" / "i.json"
    assert main(["take-info", str(tmp_path / "nope"), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{out}: no folder {out.parent} to write it in" in err and ".tmp" not in err
