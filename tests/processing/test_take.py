"""The take workflow (processing/take.py, edits.py, `mocap process`, `mocap export`)."""
from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from processing.bvh import bvh_to_world, read_bvh
from processing.cli import main
from processing.directions import read_directions
from processing.edits import Edits, load_edits, save_edits
from processing.errors import InputError
from processing.motions import builtin, DEFAULT_BONES
from processing.take import load_take, process_take
from processing.wav import write_wav
from test_take_init import write_board  # noqa: E402

SPEED = 0.25  # slow-motion acting
TAKES = Path(__file__).resolve().parents[3] / "shared" / "data" / "takes"


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """A range recording, its board calibration, and a slow take of a vertical-plane motion."""
    from processing.simulate import render_range, render_take
    base = tmp_path_factory.mktemp("takes")
    render_range().write(base, "range")
    assert main(["calibrate-range", str(base / "range.wav"), "-o", str(base / "board.toml")]) == 0
    render_take(builtin("reach"), speed=SPEED).write(base / "src", "rec")
    return base


@pytest.fixture
def take(rendered, tmp_path):
    t = tmp_path / "take"
    t.mkdir()
    (t / "rec.wav").symlink_to(rendered / "src" / "rec.wav")
    shutil.copy(rendered / "board.toml", tmp_path / "board.toml")
    (t / "take.toml").write_text('range = "../board.toml"\nrig = "full_body"\n[export]\nfps = 30\n')
    return t


def _source_directions(times_s, timeline_start):
    """The source motion's bone directions (world frame) at take times: its own FK, not the
    simulator's truth file."""
    m = builtin("reach")
    pos, _ = m.world_transforms()
    tau = np.clip((times_s - timeline_start) * SPEED, 0, m.times[-1])
    out = []
    for spec in DEFAULT_BONES:
        a, b = (m.index(n) for n in spec.split("->"))
        v = bvh_to_world(pos[:, b] - pos[:, a])
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        out.append(np.stack([np.interp(tau, m.times, v[:, k]) for k in range(3)], axis=1))
    return np.stack(out, axis=1)


def test_vertical_plane_motion_tracks_the_source_within_3cm(take, rendered):
    from processing.skeleton import solve_pose
    res = process_take(take, progress=None)
    truth = json.loads((rendered / "src" / "rec.truth.json").read_text())
    t = res.directions.time_s
    moving = t >= truth["motion_start_s"]
    src = _source_directions(t, truth["motion_start_s"])
    rig = res.pose.rig
    # Root and scale aligned: the source's directions on our rig's root and bone lengths.
    ref = solve_pose(rig, t, {f"s{k + 1}": src[:, k] for k in range(5)}).joint_positions()
    ours = res.pose.joint_positions()
    sensed = [1 + b for b, bone in enumerate(rig.bones) if bone.sensor]
    err = np.linalg.norm(ours[moving][:, sensed] - ref[moving][:, sensed], axis=2)
    assert np.sqrt(np.mean(err ** 2)) < 0.03


def test_rerun_uses_the_cache_and_heading_edits_recompute_only_the_export(take):
    first = process_take(take, progress=None)
    assert first.ran == ["decode", "calibrate", "orient", "export"]
    again = process_take(take, progress=None)
    assert again.ran == [] and again.cached == ["decode", "calibrate", "orient", "export"]
    before = first.pose.directions
    edits = load_edits(take / "edits.toml")
    edits.set_heading("upper_arm_r", [[0.0, 90.0]], "linear")
    save_edits(take / "edits.toml", edits)
    edited = process_take(take, progress=None)
    assert edited.ran == ["export"]
    b = first.pose.rig.index("upper_arm_r")
    after = edited.pose.directions
    # Turned 90 degrees about world z: x -> y, elevation unchanged; other bones untouched.
    np.testing.assert_allclose(after[:, b, 1], before[:, b, 0], atol=1e-6)
    np.testing.assert_allclose(after[:, b, 2], before[:, b, 2], atol=1e-9)
    other = first.pose.rig.index("thigh_r")
    np.testing.assert_allclose(after[:, other], before[:, other], atol=1e-12)
    motion = read_bvh(take / "out" / "take.bvh")
    assert motion.frame_time == pytest.approx(1 / 30)


def test_a_take_reusing_another_takes_session_is_not_redone_by_that_takes_edits(take, tmp_path, monkeypatch):
    """out/session.toml was rewritten (a new created_utc) on every export, so a heading key on the
    take whose session another take reuses made that one decode, calibrate, orient and export again."""
    process_take(take, progress=None)
    other = tmp_path / "other"
    other.mkdir()
    (other / "rec.wav").symlink_to((take / "rec.wav").resolve())
    (other / "take.toml").write_text('range = "../board.toml"\nsession = "../take/out/session.toml"\n')
    assert process_take(other, progress=None).ran == ["decode", "calibrate", "orient", "export"]
    session = (take / "out" / "session.toml").read_bytes()
    edits = load_edits(take / "edits.toml")
    edits.set_heading("upper_arm_r", [[0.0, 30.0]], "linear")
    save_edits(take / "edits.toml", edits)
    import processing.calibfile
    monkeypatch.setattr(processing.calibfile, "_now", lambda: "2031-01-01T00:00:00Z")  # a later run
    assert process_take(take, progress=None).ran == ["export"]
    assert (take / "out" / "session.toml").read_bytes() == session
    assert process_take(other, progress=None).ran == []
    (take / "take.toml").write_text('range = "../board.toml"\npose_method = "two"\n')
    process_take(take, progress=None)  # another calibration: the file follows it
    assert (take / "out" / "session.toml").read_bytes() != session
    assert "calibrate" in process_take(other, progress=None).ran


def test_a_deleted_cache_entry_or_output_is_recomputed_alone(take):
    process_take(take, progress=None)
    for p in (take / ".cache").glob("orient-*.npz"):
        p.unlink()
    assert process_take(take, progress=None).ran == ["orient"]
    (take / "out" / "take.bvh").unlink()
    assert process_take(take, progress=None).ran == ["export"]
    assert (take / "out" / "take.bvh").exists()


def test_a_damaged_cache_file_is_recomputed(take):
    process_take(take, progress=None)
    for p in (take / ".cache").glob("calibrate-*.npz"):
        p.write_bytes(b"not a zip")
    assert process_take(take, progress=None).ran == ["calibrate"]


def test_processed_take_bvh_matches_the_chain_in_bvhio(take):
    """With the sensors' tilts driving the twist, the BVH still reproduces our chain."""
    bvhio = pytest.importorskip("bvhio")
    from processing.export import resample
    from processing.skeleton import bone_starts
    res = process_take(take, progress=None)
    up = resample(res.pose, 30)
    rig = up.rig
    starts = bone_starts(rig, up.joint_positions())
    ref = bvhio.readAsHierarchy(str(take / "out" / "take.bvh"))
    joints = {j.Name: j for j, _, _ in ref.layout()}
    worst = 0.0
    for f in range(0, len(up.times_s), 7):
        ref.loadPose(f)
        for b, bone in enumerate(rig.bones):
            p = np.array(joints[bone.name].PositionWorld) / rig.units_per_m
            worst = max(worst, np.abs(p - rig.export_axes @ starts[f, b]).max())
    assert worst < 1e-3


def test_settings_changes_recompute_from_their_stage(take):
    process_take(take, progress=None)
    (take / "take.toml").write_text('range = "../board.toml"\nrig = "arm_leg"\n[orient]\nsmooth = [9, 3]\n')
    assert process_take(take, progress=None).ran == ["orient", "export"]


def test_export_command_applies_edits_to_a_directions_file(take, tmp_path, capsys):
    process_take(take, progress=None)
    edits = tmp_path / "edits.toml"
    save_edits(edits, Edits(headings={}, other={"note": {"who": "test"}}))
    e = load_edits(edits)
    e.set_heading("forearm_r", [[0.0, 0.0], [20.0, 45.0]], "cubic")
    save_edits(edits, e)
    out = tmp_path / "x.bvh"
    rc = main(["export", str(take / "out" / "directions.csv"), "--rig", "full_body", "-o", str(out),
               "--fps", "25", "--edits", str(edits), "--positions", str(tmp_path / "p.csv")])
    assert rc == 0
    assert read_bvh(out).frame_time == pytest.approx(1 / 25)
    assert (tmp_path / "p.csv").read_text().startswith("time_s,hips_x")
    # Unknown sections survive a load/save round trip.
    assert load_edits(edits).other == {"note": {"who": "test"}}


def _wav(path, seconds=0.1, rate=48000):
    write_wav(path, rate, np.zeros((int(seconds * rate), 2), np.float32))


def _sidecar(path, **kw):
    doc = {"version": 1, "segment": path.with_suffix(".wav").name, "stream": "s", "rate_hz": 48000,
           "channels": 2, "frames": 4800, "first_frame": 0, "index": 1, **kw}
    path.with_suffix(".json").write_text(json.dumps(doc))


def _folder(tmp_path):
    t = tmp_path / "bad"
    t.mkdir()
    write_board(tmp_path / "board.toml")
    (t / "take.toml").write_text('range = "../board.toml"\n')
    return t


def test_a_sidecar_contradicting_its_wav_is_named(tmp_path):
    t = _folder(tmp_path)
    _wav(t / "s-0001.wav")
    _sidecar(t / "s-0001.wav", rate_hz=44100)
    with pytest.raises(InputError, match=r"s-0001.json: sidecar says rate_hz = 44100 but s-0001.wav has 48000 Hz"):
        load_take(t)
    _sidecar(t / "s-0001.wav", frames=9999)
    with pytest.raises(InputError, match=r"sidecar says frames = 9999 but s-0001.wav has 4800 frames"):
        load_take(t)


def test_a_missing_segment_is_named(tmp_path, capsys):
    t = _folder(tmp_path)
    _wav(t / "s-0001.wav")
    _sidecar(t / "s-0001.wav")
    _sidecar(t / "s-0002.wav", index=2, first_frame=4800)  # its WAV is gone
    with pytest.raises(InputError, match=r"s-0002.wav: segment missing \(its sidecar s-0002.json is in the take\)"):
        load_take(t)
    (t / "s-0002.json").unlink()
    _wav(t / "s-0003.wav")
    _sidecar(t / "s-0003.wav", index=3, first_frame=9600)
    with pytest.raises(InputError, match="s-0003.wav: segment index 3 follows 1 .*a segment in between is missing"):
        load_take(t)
    _sidecar(t / "s-0003.wav", index=2, first_frame=100)
    with pytest.raises(InputError, match="s-0003.wav: starts at stream frame 100, inside s-0001.wav"):
        load_take(t)
    _sidecar(t / "s-0003.wav", index=2, first_frame=50000)  # a pause (full disk): allowed
    load_take(t)
    (t / "take.toml").write_text('range = "../board.toml"\nsegments = ["s-0001.wav", "s-0009.wav"]\n')
    assert main(["process", str(t)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith("s-0009.wav: segment listed in take.toml is missing") and "\n" not in err
    # listed out of order: was 's-0001.json: first_frame 0 overlaps the previous segment' when decoding
    (t / "take.toml").write_text('range = "../board.toml"\nsegments = ["s-0003.wav", "s-0001.wav"]\n')
    with pytest.raises(InputError, match=r"s-0001.wav \(segment 1\) is listed after s-0003.wav \(segment 2\): "
                                         "give the segments in recording order"):
        load_take(t)


def test_bad_take_files_give_one_line(tmp_path):
    t = _folder(tmp_path)
    _wav(t / "a.wav")
    (t / "take.toml").write_text('range = "../nothere.toml"\n')
    with pytest.raises(InputError, match="nothere.toml: the board's range calibration named in take.toml does not exist"):
        load_take(t)
    (t / "take.toml").write_text('range = "../board.toml"\nrgi = "arm"\n')
    with pytest.raises(InputError, match="unknown key 'rgi'"):
        load_take(t)
    (t / "take.toml").write_text('range = "../board.toml"\n[orient]\nsmooth = [4, 3]\n')
    with pytest.raises(InputError, match="smoothing width must be an odd number"):
        load_take(t)


@pytest.mark.parametrize("text, says", [
    ('[orient]\nmethod = "pich-roll"\n', "[orient] method = 'pich-roll'; expected \"pitch-roll\" or \"paper\""),
    ('[orient]\ndynamic = "compensated"\n', "[orient] dynamic = 'compensated'; expected \"joint\" or"),
    ('pose_method = "tow"\n', "pose_method = 'tow'; expected \"wahba\" or \"two\""),
    ('rig = 5\n', "rig must be a string, got 5"),
    ('session = 4\n', "session must be a string, got 4"),
    ('segments = "a.wav"\n', "segments must be a list of WAV names"),
    ('orient = 3\n', "orient must be a table [orient], got 3"),
])
def test_a_wrong_value_in_take_toml_is_named_when_the_take_loads(tmp_path, text, says):
    """Each was a traceback or an unnamed error after decoding (or, for a string of segments,
    'a: segment listed in take.toml is missing')."""
    t = _folder(tmp_path)
    _wav(t / "a.wav")
    (t / "take.toml").write_text('range = "../board.toml"\n' + text)
    with pytest.raises(InputError, match="take.toml: " + re.escape(says)):
        load_take(t)
    (t / "take.toml").write_text("range = 3\n")
    with pytest.raises(InputError, match="take.toml: range must be a string, got 3"):
        load_take(t)


def test_edits_file_validation(tmp_path):
    p = tmp_path / "edits.toml"
    p.write_text('[[heading]]\nbone = "a"\nkeys = [[1.0, 0.0], [0.5, 3.0]]\n')
    with pytest.raises(InputError, match="key times must be strictly increasing"):
        load_edits(p)
    p.write_text('[[heading]]\nbone = "a"\ninterp = "bezier"\nkeys = [[1.0, 0.0]]\n')
    with pytest.raises(InputError, match="interp must be one of linear, cubic"):
        load_edits(p)
    p.write_text('[[warp]]\nbone = "a"\nat = 1.0\n')
    with pytest.raises(InputError, match="give exactly one of 'dir' or 'pos'"):
        load_edits(p)
    p.write_text('[retime]\npeaks = [1.0, 2.0]\n[[heading]]\nbone = "a"\nkeys = [[1.0, 5.0]]\n'
                 '[[warp]]\nbone = "a"\nat = 1.0\ndir = [0, 0, 1]\n[mine]\nx = 1\n')
    e = load_edits(p)
    save_edits(p, e)
    p.with_name("x.toml").write_text('[retime]\nslow = "../walk_slow"\n')  # take.toml's key: was ignored
    with pytest.raises(InputError, match=r"x.toml: \[retime\] slow names the slow pass in the take's take.toml"):
        load_edits(p.with_name("x.toml"))
    again = load_edits(p)
    assert again.retime == {"peaks": [1.0, 2.0]} and again.other == {"mine": {"x": 1}}
    assert again.warp == e.warp and list(again.headings) == ["a"]


def test_take_init_makes_a_loadable_take_folder(tmp_path, capsys):
    src = tmp_path / "rec"
    src.mkdir()
    _wav(src / "s-0001.wav")
    _sidecar(src / "s-0001.wav")
    write_board(tmp_path / "board.toml")
    t = tmp_path / "take"
    assert main(["take-init", str(t), str(src / "s-0001.wav"), "--range", str(tmp_path / "board.toml"),
                 "--rig", "arm", "--fps", "25"]) == 0
    cfg = load_take(t)
    assert [p.name for p in cfg.segments] == ["s-0001.wav"] and cfg.rig == "arm" and cfg.fps == 25
    assert (t / "s-0001.json").exists() and cfg.range.resolve() == (tmp_path / "board.toml").resolve()
    assert main(["take-init", str(t), str(src / "s-0001.wav"), "--range", str(tmp_path / "board.toml")]) == 2
    assert "take.toml: already exists" in capsys.readouterr().err
    _sidecar(src / "s-0001.wav", channels=1)
    assert main(["take-init", str(tmp_path / "t2"), str(src / "s-0001.wav"), "--range",
                 str(tmp_path / "board.toml")]) == 2
    assert "sidecar says channels = 1 but s-0001.wav has 2 channels" in capsys.readouterr().err
    assert not (tmp_path / "t2" / "take.toml").exists()


def test_a_bad_rig_or_edit_stops_the_take_before_decoding(take, capsys):
    (take / "rig.toml").write_text('[[bone]]\nname = "a"\nparent = "a"\nlength_m = 0.3\nrest = [1, 0, 0]\n')
    (take / "take.toml").write_text('range = "../board.toml"\nrig = "rig.toml"\n')
    assert main(["process", str(take)]) == 2
    assert "bones form a cycle: a -> a" in capsys.readouterr().err
    assert not (take / ".cache").exists()
    (take / "take.toml").write_text('range = "../board.toml"\nrig = "arm"\n')
    (take / "edits.toml").write_text('[[heading]]\nbone = "thigh_r"\nkeys = [[0.0, 10.0]]\n')
    assert main(["process", str(take)]) == 2
    assert "[[heading]] for bone 'thigh_r': the rig 'arm' has no such bone" in capsys.readouterr().err


def test_plot_take_writes_the_three_pictures(take, tmp_path, capsys):
    assert main(["plot", str(take), "-o", str(tmp_path / "plots")]) == 0
    for name in ("raw", "elevation", "sticks"):
        png = tmp_path / "plots" / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_heading_command_keys_edits_and_keeps_other_sections(tmp_path, capsys):
    t = _folder(tmp_path)
    _wav(t / "a.wav")
    (t / "take.toml").write_text('range = "../board.toml"\nrig = "arm"\n')
    (t / "edits.toml").write_text('[retime]\npeaks = [1.5]\n')
    assert main(["heading", str(t), "--bone", "forearm_r", "--key", "1:10", "--key", "3:-20"]) == 0
    assert main(["heading", str(t), "--bone", "forearm_r", "--key", "3:-30", "--interp", "linear"]) == 0
    e = load_edits(t / "edits.toml")
    c = e.headings["forearm_r"]
    assert c.keys.tolist() == [[1.0, 10.0], [3.0, -30.0]] and c.interp == "linear"
    assert e.retime == {"peaks": [1.5]}
    assert main(["heading", str(t), "--bone", "elbow", "--key", "1:10"]) == 2
    assert "has no bone 'elbow'" in capsys.readouterr().err
    assert main(["heading", str(t), "--bone", "forearm_r", "--key", "1;10"]) == 2
    assert "--key expects TIME:DEGREES" in capsys.readouterr().err
    assert main(["heading", str(t), "--bone", "forearm_r", "--clear"]) == 0
    assert load_edits(t / "edits.toml").headings == {}
    capsys.readouterr()
    assert main(["heading", str(t), "--list"]) == 0  # printed nothing at all
    assert capsys.readouterr().out == f"{t / 'edits.toml'}: no heading keys\n"


def test_take_frames_shares_the_decode_cache(take):
    from processing.take import take_frames
    fr = take_frames(take)
    assert len(fr) > 1000 and len(list((take / ".cache").glob("decode-*.npz"))) == 1
    res = process_take(take, progress=None)
    assert "decode" in res.cached and res.frames.equals(fr)
    assert take_frames(take).equals(fr)


def test_a_take_wears_only_its_rigs_sensors(rendered, tmp_path, capsys):
    """The arm rig's three sensors worn, s4 and s5 left lying on the table: the take processes
    (every sensor had to do the poses); a rig that uses them is refused, with the take's own way
    to give the poses (take.toml's pose_a/pose_b, not mocap orient's --pose-a/--pose-b)."""
    from dataclasses import replace

    from processing.simulate import render as sim
    from processing.simulate.scenes import take_trajectory

    traj = take_trajectory(builtin("reach"), list(DEFAULT_BONES), 1.0)
    limb, pos = traj.limb.copy(), traj.position_m.copy()
    limb[:, 3:], pos[:, 3:] = limb[0, 3:], pos[0, 3:]
    traj = replace(traj, limb=limb, position_m=pos)
    st = replace(sim.LineInSettings(), duration_s=traj.duration_s)
    audio, truth = sim.render_linein(st, traj, sim.make_board(7))
    t = tmp_path / "arm3"
    t.mkdir()
    write_wav(t / "rec.wav", st.fs, audio)
    shutil.copy(rendered / "board.toml", tmp_path / "board.toml")
    (t / "take.toml").write_text('range = "../board.toml"\nrig = "arm"\n')
    assert main(["process", "-q", str(t)]) == 0
    # out/directions.csv gives no numbers for the sensors on the table (they read as still, confident)
    d = read_directions(t / "out" / "directions.csv")
    assert d.meta["unused_sensors"] == ["s4", "s5"] and np.isnan(d.conf[:, 3:]).all()
    assert np.isnan(d.direction[:, 3:]).all() and np.isfinite(d.direction[:, :3]).all()
    # nor do the plots draw them (from the cache, which keeps every sensor's estimate)
    import processing.plot.take as plot_take_module
    seen = []
    real = plot_take_module.plot_all
    plot_take_module.plot_all = lambda res, out: seen.append(res.directions) or real(res, out)
    try:
        assert main(["plot", str(t), "-o", str(tmp_path / "plots")]) == 0
    finally:
        plot_take_module.plot_all = real
    assert np.isnan(seen[0].direction[:, 3:]).all() and np.isfinite(seen[0].direction[:, :3]).all()
    assert (tmp_path / "plots" / "elevation.png").stat().st_size > 0
    (t / "take.toml").write_text('range = "../board.toml"\nrig = "full_body"\n')
    capsys.readouterr()
    assert main(["process", "-q", str(t)]) == 2
    err = capsys.readouterr().err
    assert "no later still pose that differs from it on every sensor" in err and "--pose-a" not in err
    assert f"give pose_a = [t0, t1] and pose_b = [t0, t1] (seconds) in {t / 'take.toml'}" in err
    # its session reused by a take whose rig uses s4: refused, not s4 at the identity mounting
    shutil.copy(t / "out" / "session.toml", tmp_path / "session.toml")
    (t / "take.toml").write_text('range = "../board.toml"\nrig = "full_body"\nsession = "../session.toml"\n')
    assert main(["process", "-q", str(t)]) == 2
    assert "session.toml: sensor 4 was not calibrated in that session" in capsys.readouterr().err
    # mocap orient, which has no rig: told which sensors are worn, as the take's rig tells it
    orient = ["orient", str(t / "rec.wav"), "--range", str(tmp_path / "board.toml"), "-o", str(tmp_path / "d.csv")]
    assert main(orient) == 2 and "--pose-a/--pose-b" in capsys.readouterr().err
    assert main(orient + ["--sensors", "s1,s2,s3"]) == 0
    out = capsys.readouterr().out
    assert "s1 " in out and "s3 " in out and "s4 " not in out
    d = read_directions(tmp_path / "d.csv")
    assert d.meta["unused_sensors"] == ["s4", "s5"] and np.isnan(d.quat[:, 3:]).all()
    assert main(orient + ["--sensors", "s1,s9"]) == 2
    assert "--sensors 's1,s9': expected distinct names from s1, s2, s3, s4, s5" in capsys.readouterr().err


def test_a_heading_key_outside_the_take_is_refused_once_it_is_processed(take, capsys):
    """`--key 999:30` (seconds for milliseconds, or another take's time) was stored and turned the
    whole take 30 degrees (a heading curve holds its end keys outside them); once the take is
    processed its clock is known, and such a key is one line, edits.toml untouched. A key at
    0 s, the recording's start, stays valid."""
    process_take(take, progress=None)
    before = (take / "edits.toml").read_text() if (take / "edits.toml").exists() else None
    capsys.readouterr()
    assert main(["heading", str(take), "--bone", "forearm_r", "--key", "999:30"]) == 2
    err = capsys.readouterr().err
    assert "--key 999:30" in err and "outside the take" in err and len(err.strip().splitlines()) == 1
    assert ((take / "edits.toml").read_text() if (take / "edits.toml").exists() else None) == before
    assert main(["heading", str(take), "--bone", "forearm_r", "--key", "0:90"]) == 0


def _processed(t, capsys):
    capsys.readouterr()
    code = main(["process", "-q", str(t)])
    return code, capsys.readouterr().err.strip().splitlines()


RANGE_SAYS = ("looks like a range recording (sensors 1, 2, 3, 4, 5 each held still with every axis up and down): "
              "use it with `mocap calibrate-range`; a take starts with pose A and pose B")


def test_a_range_recording_processed_as_a_take_is_refused(rendered, tmp_path, capsys):
    """A range recording is not a take: the pose search took two of its holds for poses A and B
    (ours: the next hold, 180 degrees away on a sensor, refused as "the sensor did not turn";
    board7's: a 'calibration' turning every sensor by 180 degrees, and a garbage BVH without a
    word). It is named as what it is, in one line, whatever the take says of its poses."""
    t = tmp_path / "r"
    t.mkdir()
    (t / "range.wav").symlink_to(rendered / "range.wav")
    shutil.copy(rendered / "board.toml", tmp_path / "board.toml")
    for extra in ("", 'pose_a = [0.5, 1.5]\npose_b = [2.4, 3.4]\n'):
        (t / "take.toml").write_text(f'range = "../board.toml"\nrig = "full_body"\n{extra}')
        code, err = _processed(t, capsys)
        assert code == 2 and err == [f"mocap process: error: r: range.wav {RANGE_SAYS}"]
        assert not (t / "out").exists()
    (t / "take.toml").write_text('range = "../board.toml"\nrig = "arm"\n')  # the arm's three sensors
    code, err = _processed(t, capsys)
    assert code == 2 and len(err) == 1 and "(sensors 1, 2, 3 each held still" in err[0]
    orient = ["orient", str(t / "range.wav"), "--range", str(tmp_path / "board.toml"), "-o", str(tmp_path / "d.csv")]
    assert main(orient) == 2
    assert capsys.readouterr().err.strip() == f"mocap orient: error: range.wav {RANGE_SAYS}"


@pytest.mark.skipif(not (TAKES / "board7_range.wav").exists(), reason="../shared/data absent")
def test_board7s_range_recording_is_refused_and_its_takes_are_not(tmp_path, capsys):
    """The independent simulator's range recording (its sensors held still in turn, so the pose
    search found A in the first 0.5 s and B 10.6 s later) is refused; every shared take, the
    broad motions and the slow passes with still pauses among them, still processes."""
    assert main(["calibrate-range", str(TAKES / "board7_range.wav"), "-o", str(tmp_path / "b.toml")]) == 0
    for wav in sorted(TAKES.glob("board7_*.wav")):
        t = tmp_path / wav.stem
        t.mkdir()
        (t / "rec.wav").symlink_to(wav)
        (t / "take.toml").write_text('range = "../b.toml"\nrig = "full_body"\n[orient]\ndynamic = "compensate"\n')
        code, err = _processed(t, capsys)
        if wav.stem == "board7_range":
            assert code == 2 and err == [f"mocap process: error: {t.name}: rec.wav {RANGE_SAYS}"]
        else:
            assert code == 0 and err == [], (wav.name, err)


def test_a_take_cut_short_processes_what_was_recorded_and_says_so_each_run(rendered, tmp_path, capsys):
    """A recorder that lost power mid-take: the take is what it holds (refused before: `truncated
    WAV data`), one warning line on every run, the decode cached or not, with -q too."""
    from processing.wav import read_info
    src = rendered / "src" / "rec.wav"
    info = read_info(src)
    held = int(info.n_frames * 0.8)
    t = tmp_path / "cut"
    t.mkdir()
    (t / "rec.wav").write_bytes(src.read_bytes()[: info.data_offset + held * info.frame_bytes + 1])
    shutil.copy(rendered / "board.toml", tmp_path / "board.toml")
    (t / "take.toml").write_text('range = "../board.toml"\nrig = "full_body"\n[orient]\ndynamic = "compensate"\n')
    says = [f"warning: {t / 'rec.wav'}: truncated WAV data (header claims {info.n_frames} frames, "
            f"file holds {held}); reading the {held} whole frames there"]
    for _ in range(2):
        assert _processed(t, capsys) == (0, says)
    res = process_take(t, progress=None, warn=lambda msg: None)
    assert res.cached == ["decode", "calibrate", "orient", "export"]
    assert abs(res.frames.time_s[-1] - held / info.rate) < 0.05
