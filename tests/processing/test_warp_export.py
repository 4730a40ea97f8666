"""Warp constraints hold at the BVH frames they name, whatever the capture and export rates
(issue 14 point 4), and `mocap warp` keys them by BVH frame (--frame, contradictions refused)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from processing.bvh import read_bvh
from processing.cli import main
from processing.directions import Directions, write_directions
from processing.edits import Edits, parse_edits, save_edits
from processing.rig import load_rig

REPO = Path(__file__).resolve().parents[2]
TAKES = REPO.parent / "shared" / "data" / "takes"


def angle(a, b) -> float:
    return float(np.arctan2(np.linalg.norm(np.cross(a, b)), np.dot(a, b)))


def arm_motion(rate_hz: float, seconds: float, seed: int) -> Directions:
    """An arm (sensors s1..s3) moving smoothly, sampled unevenly at about `rate_hz`, the capture
    starting a little after 0 s as a take does."""
    rng = np.random.default_rng(seed)
    n = int(seconds * rate_hz)
    t = 0.013 + np.cumsum(rng.uniform(0.9, 1.1, n) / rate_hz)
    p = rng.uniform(-1, 1, (5, 4))
    elev = p[:, 0] + 0.7 * np.sin(2 * np.pi * (0.4 + 0.3 * abs(p[:, 1])) * t[:, None] + 3 * p[:, 2])
    azim = -1.2 + 0.6 * np.sin(1.3 * t[:, None] + 3 * p[:, 3])
    d = np.stack([np.cos(elev) * np.cos(azim), np.cos(elev) * np.sin(azim), np.sin(elev)], axis=-1)
    tilt = Rotation.from_rotvec(np.stack([0.3 * np.sin(t[:, None] * (1 + p[:, 0])), elev * 0, elev * 0], -1)
                                .reshape(-1, 3))
    quat = tilt.as_quat()[:, [3, 0, 1, 2]].reshape(n, 5, 4)
    return Directions(seq=np.arange(n), time_s=t, direction=d, dyn=np.zeros((n, 5)), quat=quat)


def bvh_direction(motion, rig, bone: str, frame: int) -> np.ndarray:
    """World direction (z up) of a rig bone at a BVH frame, through our reader's kinematics."""
    _, quats = motion.world_transforms()
    rest = rig.export_axes @ rig.bones[rig.index(bone)].rest
    return rig.export_axes.T @ Rotation.from_quat(quats[frame, motion.index(bone)]).apply(rest)


@pytest.mark.parametrize("fps, rate_hz", [(30, 59.7), (24, 57.0), (60, 62.0), (25, 60.3)])
def test_constraints_hold_at_the_bvh_frame_they_name(tmp_path, fps, rate_hz):
    rig = load_rig("arm")
    d = arm_motion(rate_hz, 6.0, seed=fps)
    t0 = d.time_s[0]
    write_directions(tmp_path / "d.csv", d)
    rng = np.random.default_rng(fps)
    # Times anywhere between frames (up to half a BVH frame off), both modes, with/without radius.
    wanted = [("upper_arm_r", 0.7, "offset", 0.5), ("forearm_r", 0.7, "scale", 0.5),
              ("forearm_r", 2.9, "offset", None), ("hand_r", 4.1, "offset", 0.8), ("upper_arm_r", 5.2, "scale", 1.0)]
    entries, frames = [], []
    for bone, t, mode, radius in wanted:
        frame = int(round((t - t0) * fps))
        at = t0 + frame / fps + rng.uniform(-0.45, 0.45) / fps
        e = {"bone": bone, "at": float(at), "dir": rng.normal(size=3).tolist(), "mode": mode}
        if radius:
            e["radius"] = radius
        entries.append(e)
        frames.append(frame)
    # ... and a position for the hand's end, checked as a direction from the warped wrist.
    entries.append({"bone": "hand_r", "at": float(t0 + 2.0), "pos": [0.25, -0.35, 1.30], "radius": 0.6})
    frames.append(2 * fps)
    save_edits(tmp_path / "edits.toml", parse_edits({"warp": entries}))
    assert main(["export", str(tmp_path / "d.csv"), "--rig", "arm", "-o", str(tmp_path / "w.bvh"),
                 "--fps", str(fps), "--edits", str(tmp_path / "edits.toml")]) == 0
    m = read_bvh(tmp_path / "w.bvh")
    pos, _ = m.world_transforms()
    for e, frame in zip(entries, frames):
        got = bvh_direction(m, rig, e["bone"], frame)
        if "dir" in e:
            target = np.asarray(e["dir"])
        else:
            start = rig.export_axes.T @ pos[frame, m.index(e["bone"])] / rig.units_per_m
            target = np.asarray(e["pos"]) - start
        assert angle(got, target) <= 1e-6, (e, frame)
    # Without edits the same file is written as before the warp existed: nothing else moved.
    assert main(["export", str(tmp_path / "d.csv"), "--rig", "arm", "-o", str(tmp_path / "plain.bvh"),
                 "--fps", str(fps)]) == 0
    plain = read_bvh(tmp_path / "plain.bvh")
    assert plain.n_frames == m.n_frames
    far = np.abs(m.times + t0 - 1.0).argmin()  # outside both of the hand's regions
    assert np.allclose(bvh_direction(plain, rig, "hand_r", far), bvh_direction(m, rig, "hand_r", far), atol=1e-9)


def test_the_capture_frame_csvs_get_the_same_warp(tmp_path):
    """positions.csv/bones.csv stay at the capture's frames: the curves solved at the BVH frame,
    evaluated there, so near the constraint they agree with the BVH to the interpolation."""
    from processing.take import export_poses

    rig = load_rig("arm")
    d = arm_motion(60.0, 4.0, seed=3)
    edits = parse_edits({"warp": [{"bone": "forearm_r", "at": 2.0, "dir": [0.0, 0.0, 1.0], "radius": 0.5}]})
    pose, uniform, _ = export_poses(d, rig, edits, 30)
    assert np.array_equal(pose.times_s, d.time_s)
    k = int(np.argmin(np.abs(pose.times_s - 2.0)))
    f = int(np.argmin(np.abs(uniform.times_s - 2.0)))
    assert angle(uniform.directions[f, 1], [0, 0, 1]) <= 1e-9
    assert angle(pose.directions[k, 1], [0, 0, 1]) < 0.02  # within a capture frame of the key
    far = pose.times_s < 1.4
    plain, _, _ = export_poses(d, rig, Edits(), 30)
    assert np.allclose(pose.rotations[far], plain.rotations[far], rtol=0, atol=1e-12)


@pytest.fixture
def processed(tmp_path):
    """A take folder that `mocap warp` sees as processed: the arm rig, 30 fps, out/directions.csv."""
    (tmp_path / "take.toml").write_text('rig = "arm"\n[export]\nfps = 30\n')
    (tmp_path / "out").mkdir()
    d = arm_motion(60.0, 3.0, seed=1)
    write_directions(tmp_path / "out" / "directions.csv", d)
    return tmp_path


def test_frame_option_stores_t0_plus_frame_over_fps(processed, capsys):
    from processing.directions import read_directions
    from processing.edits import load_edits

    t0 = read_directions(processed / "out" / "directions.csv").time_s[0]
    assert main(["warp", str(processed), "--bone", "forearm_r", "--frame", "45", "--dir", "0,0,1"]) == 0
    (c,) = load_edits(processed / "edits.toml").warp_constraints()
    assert c.at_s == pytest.approx(t0 + 45 / 30, abs=1e-12)
    assert main(["warp", str(processed), "--bone", "forearm_r", "--frame", "900", "--dir", "0,0,1"]) == 2
    assert "--frame 900: the take's BVH has frames 0–89 at 30 fps" in capsys.readouterr().err


def test_frame_option_needs_the_processed_take(tmp_path, capsys):
    (tmp_path / "take.toml").write_text('rig = "arm"\n')
    assert main(["warp", str(tmp_path), "--bone", "hand_r", "--frame", "3", "--dir", "0,0,1"]) == 2
    err = capsys.readouterr().err
    assert "process the take first" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "edits.toml").exists()


def test_a_radius_shorter_than_a_bvh_frame_is_refused_when_added(tmp_path, capsys):
    """It was stored, and `mocap process` then stopped on it (docs/WARPING.md: a radius is at least
    one BVH frame); the take's [export] fps sets the frame."""
    (tmp_path / "take.toml").write_text('rig = "arm"\n[export]\nfps = 60\n')
    base = ["warp", str(tmp_path), "--bone", "hand_r", "--at", "1", "--dir", "0,0,1", "--radius"]
    assert main([*base, "0.01"]) == 2
    err = capsys.readouterr().err
    assert "--radius 0.01: shorter than one BVH frame (0.0167 s at 60 fps)" in err and err.count("\n") == 1
    assert not (tmp_path / "edits.toml").exists()
    assert main([*base, "0.02"]) == 0


@pytest.mark.parametrize("second", [["--at", "{t1}"], ["--frame", "30"], ["--at", "{t2}"]])
def test_a_second_constraint_on_the_same_bone_and_frame_is_refused(processed, capsys, second):
    """Same BVH frame (30 at 30 fps: t0 + 1 s), by time a little off or by frame number."""
    from processing.directions import read_directions

    t0 = read_directions(processed / "out" / "directions.csv").time_s[0]
    first = ["warp", str(processed), "--bone", "forearm_r", "--at", f"{t0 + 1.0:.7f}", "--dir", "1,0,0"]
    assert main(first) == 0
    before = (processed / "edits.toml").read_bytes()
    args = [a.format(t1=f"{t0 + 1.0 + 0.4 / 30:.7f}", t2=f"{t0 + 1.0 - 0.4 / 30:.7f}") for a in second]
    capsys.readouterr()
    assert main(["warp", str(processed), "--bone", "forearm_r", *args, "--dir", "0,1,0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "constraint 1 (forearm_r at" in err and "already acts on bone forearm_r at BVH frame 30" in err
    assert (processed / "edits.toml").read_bytes() == before
    # Another bone on that frame, or the same bone a frame later, is fine.
    assert main(["warp", str(processed), "--bone", "hand_r", *args, "--dir", "0,1,0"]) == 0
    assert main(["warp", str(processed), "--bone", "forearm_r", "--frame", "31", "--dir", "0,1,0"]) == 0


@pytest.mark.skipif(not (TAKES / "board7_take_walk_natural.wav").exists(), reason="../shared/data not present")
def test_the_reported_walk_take_meets_its_constraint_at_bvh_frame_150(tmp_path):
    """Issue 14's reproduction: 1.9e-3 rad at BVH frame 150 before."""
    mocap = [sys.executable, "-m", "processing.cli"]

    def run(*argv):
        subprocess.run([*mocap, *map(str, argv)], cwd=tmp_path, check=True, capture_output=True)

    run("calibrate-range", TAKES / "board7_range.wav", "-o", "b7.toml")
    run("take-init", "T", TAKES / "board7_take_walk_natural.wav", "--range", "b7.toml", "--rig", "full_body",
        "--fps", "30")
    run("process", "-q", "T")
    run("warp", "T", "--bone", "forearm_r", "--at", "5.0166593", "--dir", "1,0,0", "--radius", "0.5")
    run("process", "-q", "T")
    rig = load_rig("full_body")
    m = read_bvh(tmp_path / "T" / "out" / "take.bvh")
    assert angle(bvh_direction(m, rig, "forearm_r", 150), [1, 0, 0]) <= 1e-6


@pytest.mark.parametrize("toml, says", [('rig = 5\n', "rig must be a string, got 5"),
                                        ('rgi = "arm"\n', "unknown key 'rgi'")])
def test_warp_checks_take_toml_as_process_does(tmp_path, capsys, toml, says):
    """rig = 5 was a TypeError traceback; a misspelt key added the constraint on the default rig."""
    (tmp_path / "take.toml").write_text(toml)
    assert main(["warp", str(tmp_path), "--bone", "hand_r", "--at", "1", "--dir", "0,0,1"]) == 2
    err = capsys.readouterr().err
    assert f"{tmp_path / 'take.toml'}: {says}" in err and err.count("\n") == 1
    assert not (tmp_path / "edits.toml").exists()


def test_bones_flag_marks_dynamic_and_bridged_readings():
    """bones.csv's flag: the sensor's dyn over the file's `dyn_flag_g`, or its confidence 0 (a
    saturated reading bridged from its neighbours, whose dyn may look calm)."""
    from processing.take import export_poses

    rig = load_rig("arm")
    d = arm_motion(60.0, 2.0, seed=4)
    d.meta = {"dyn_flag_g": 0.05}
    d.dyn[10, 0] = 0.2  # s1: dynamic
    d.conf = np.ones_like(d.dyn)
    d.conf[20, 1] = 0.0  # s2: saturated, bridged; its dyn stays 0
    _, _, flags = export_poses(d, rig, Edits(), 30)
    by_sensor = {bone.sensor: flags[:, b] for b, bone in enumerate(rig.bones) if bone.sensor}
    assert np.flatnonzero(by_sensor["s1"]).tolist() == [10]
    assert np.flatnonzero(by_sensor["s2"]).tolist() == [20]
    assert not by_sensor["s3"].any()
