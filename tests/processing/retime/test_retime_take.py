"""`mocap retime --take`: a take folder rendered by the simulator (pose A, pose B, then the
motion), decoded and calibrated by the pipeline; keys from the same motion on a warped timing."""
import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from processing.calibfile import write_board
from processing.cli import main
from processing.commands.calibrate_range import calibrate
from processing.core.decoder import DecoderSettings, decode
from processing.motions import DEFAULT_BONES, arm_wave
from processing.retime.keys import Channel, KeyedAnimation, read_keys, write_keys
from processing.simulate import render_range, render_take
from processing.simulate.scenes import TakeTimeline

from retime_synth import warp


@pytest.fixture(scope="module")
def take(tmp_path_factory):
    d = tmp_path_factory.mktemp("take")
    motion = arm_wave(4.0)
    tl = TakeTimeline()
    # s2 rides the right forearm at its far end: the RightHand joint, the keyed object
    render_take(motion, list(DEFAULT_BONES), fraction=(0.6, 1.0, 0.6, 0.6, 0.6), timeline=tl).write(d, "take")
    rng_rec = render_range(board_seed=7)
    write_board(d / "board.toml", calibrate(decode(rng_rec.audio, DecoderSettings(sample_rate_hz=rng_rec.fs))),
                "render_range(7)")
    (d / "take.toml").write_text('range = "board.toml"\nrig = "full_body"\n')
    pos, _ = motion.world_transforms()
    hand = pos[:, motion.index("RightHand")] * 0.01  # cm -> m
    T = motion.duration_s
    tt = np.linspace(0, T, 2001)
    ss = warp(tt, T, a=(0.25, -0.1, 0.05), scale=0.9)
    key_s = np.arange(0, ss[-1], 0.1)
    true_t = np.interp(key_s, ss, tt)
    p = CubicSpline(motion.times, hand, axis=0)(true_t)
    chans = {c: Channel(key_s, p[:, i]) for i, c in enumerate(("location_x", "location_y", "location_z"))}
    write_keys(d / "keys.json", KeyedAnimation({"hand": chans}, unit_m=1.0, up="y"))
    span = f"{tl.motion_start - 0.4}:{tl.motion_start + T + 0.4}"
    return d, true_t + tl.motion_start, span


def test_retimes_to_a_rendered_take(take):
    d, truth, span = take
    assert main(["retime", str(d / "keys.json"), "--object", "hand", "--take", str(d), "--sensor", "forearm_r",
                 "--span", span, "-o", str(d / "out.json")]) == 0
    moved = read_keys(d / "out.json").objects["hand"]["location_x"].times
    err = np.abs(moved - truth) * 60
    assert np.median(err) < 2 and np.percentile(err, 95) < 8


def test_without_a_span_the_take_is_matched_from_its_motions_start(take, capsys):
    """No --span matched the keys across the calibration poses too (a simulated bandai2 take: 125
    frames median off); from --open before where the actor leaves pose B (here the arm-wave starts
    from pose B itself, and the still test sees it leave at 6.55 s)."""
    d, truth, _ = take
    assert main(["retime", str(d / "keys.json"), "--object", "hand", "--take", str(d), "--sensor", "forearm_r",
                 "-o", str(d / "nospan.json")]) == 0
    said = capsys.readouterr().out
    moved = read_keys(d / "nospan.json").objects["hand"]["location_x"].times
    err = np.abs(moved - truth) * 60
    # the take's 1 s still tail is in the default span, and sparse keys are not held there
    # (docs/RETIMING.md, Ends): their last keys drift into it; the rest is as with a span
    assert np.median(err) < 2 and np.percentile(err[: len(err) * 3 // 4], 95) < 8
    assert "retime: no --span: the take from 6.05 s (0.5 s before the actor leaves pose B) to its end" in said


def test_a_sensor_the_take_does_not_have(take, capsys):
    d, _, span = take
    assert main(["retime", str(d / "keys.json"), "--object", "hand", "--take", str(d), "--sensor", "hand_r",
                 "-o", str(d / "x.json")]) == 2
    err = capsys.readouterr().err
    assert "sensor 'hand_r' is not in take" in err and "forearm_r" in err


def test_peaks_of_a_take_live_in_its_edits_file(take, capsys):
    import tomllib

    d, _, span = take
    base = ["retime", str(d / "keys.json"), "--object", "hand", "--take", str(d), "--sensor", "s2",
            "--span", span, "--method", "peaks", "--pairing", "in-order", "-o", str(d / "p.json")]
    main(base)  # detects the peaks and stores them, whether or not the map is then accepted
    edits = tomllib.loads((d / "edits.toml").read_text())
    assert edits["retime"]["sensor"] == "s2" and edits["retime"]["object_peaks_s"]
    # the user keeps one pair only: the re-run uses it (a pure shift of the keys)
    obj, sen = edits["retime"]["object_peaks_s"][0], edits["retime"]["sensor_peaks_s"][0]
    text = (d / "edits.toml").read_text()
    import re
    text = re.sub(r"object_peaks_s = \[[^\]]*\]", f"object_peaks_s = [{obj}]", text)
    text = re.sub(r"sensor_peaks_s = \[[^\]]*\]", f"sensor_peaks_s = [{sen}]", text)
    (d / "edits.toml").write_text(text)
    capsys.readouterr()
    assert main(base) == 0
    moved = read_keys(d / "p.json").objects["hand"]["location_x"].times
    orig = read_keys(d / "keys.json").objects["hand"]["location_x"].times
    assert np.allclose(moved - orig, sen - obj, atol=1e-6)


def test_a_span_reaching_past_the_take_is_said(take, capsys):
    """`--span 6:99` on a take that ends near 12 s was cut to the take without a word; the match
    runs over what there is and the line says so."""
    d, _, span = take
    t0 = float(span.split(":")[0])
    assert main(["retime", str(d / "keys.json"), "--object", "hand", "--take", str(d), "--sensor", "forearm_r",
                 "--span", f"{t0:g}:99", "-o", str(d / "long.json")]) == 0
    said = capsys.readouterr().out
    assert f"retime: --span {t0:g}:99 reaches past the performance" in said and "matched over" in said
    capsys.readouterr()
    assert main(["retime", str(d / "keys.json"), "--object", "hand", "--take", str(d), "--sensor", "forearm_r",
                 "--span", span, "-o", str(d / "inside.json")]) == 0
    assert "reaches past" not in capsys.readouterr().out
