"""Polarity and channel order from all the evidence (core/polarity.py), on
simulated recordings where inputs, a sensor or the whole board never move,
and on takes that start with the standard poses; both polarities, swapped
channels, with and without the board's range calibration."""
from __future__ import annotations

import numpy as np
import pytest

from processing.core.decoder import DecoderSettings, StreamDecoder, decode
from processing.core.frames import Frames
from processing.decode import polarity_line

from decode_score import score
from polarity_scenes import render_scene, still_scene, true_calibration

SCENE_S = 8.0


def _decode(audio, **kw):
    d = StreamDecoder(DecoderSettings(sample_rate_hz=48000, **kw))
    return Frames.concat([d.feed(audio), d.flush()]), d.status()


def _all_ways(audio, board, s):
    """Offline and streaming, without and with the range calibration."""
    cal = true_calibration(board, s)
    return {(off, c is not None): _decode(audio, offline=off, calibration=c)
            for off in (True, False) for c in (None, cal)}


def _check_right(scene, invert, swap, truth):
    audio, truth_, board, s = scene
    for (off, with_cal), (frames, st) in _all_ways(audio, board, s).items():
        how = f"offline={off} calibration={with_cal}: {polarity_line(st)}"
        assert st.inverted == invert and st.polarity_certain, how
        assert st.sync_channel == (0 if swap else 1), how
        assert not frames.polarity_uncertain.any(), how
        if off and not with_cal:
            sc = score(frames, truth_)
            assert sc["rms_pct"] < 0.1 and sc["coverage"] > 0.95, sc


# Every input in turn never moves; polarity and channel order vary with it, and
# input 7 (s3 y, the reference's mirror image, where the old test was blind) in all four.
INPUT_CASES = [(k, k % 2 == 1, k % 4 >= 2) for k in range(15)] + [(7, False, False), (7, True, False),
                                                                   (7, False, True)]


@pytest.mark.parametrize("k,invert,swap", INPUT_CASES)
def test_each_input_never_moving(k, invert, swap):
    scene = render_scene(still_scene(SCENE_S, still_inputs=(k,), seed=k), invert=invert, swap=swap, seed=k)
    _check_right(scene, invert, swap, scene[1])


@pytest.mark.parametrize("sensor,invert,swap", [(0, True, False), (1, False, True), (2, False, False),
                                                (2, True, True), (3, True, False), (4, False, False)])
def test_one_whole_sensor_never_moves(sensor, invert, swap):
    scene = render_scene(still_scene(SCENE_S, still_sensors=(sensor,), seed=20 + sensor), invert=invert,
                         swap=swap, seed=20 + sensor)
    _check_right(scene, invert, swap, scene[1])


@pytest.mark.parametrize("invert", [False, True])
def test_a_board_that_never_moves_is_uncertain_and_names_the_setting(invert):
    audio, _, board, s = render_scene(still_scene(6.0, still_sensors=range(5), seed=31), invert=invert, seed=31)
    for off in (True, False):
        frames, st = _decode(audio, offline=off)
        assert not st.polarity_certain and st.inverted is False  # the prior
        assert frames.polarity_uncertain.all()
        line = polarity_line(st)
        assert "uncertain" in line and '[decode] inverted = "yes" or "no"' in line and "--inverted" in line
    # The board's range calibration tells: at rest |f| is 1 g only the right way round.
    frames, st = _decode(audio, offline=True, calibration=true_calibration(board, s))
    assert st.inverted == invert and st.polarity_certain
    # And a calibration file's memory of its recorder is the prior.
    _, st = _decode(audio, offline=True, prior_inverted=True)
    assert st.inverted is True and not st.polarity_certain


@pytest.mark.parametrize("invert,swap", [(True, False), (False, True)])
def test_takes_starting_with_the_standard_poses(invert, swap):
    from processing.motions import reach
    from processing.simulate import LineInSettings, render_take

    take = render_take(reach(3.0), speed=1.0, settings=LineInSettings(invert=invert, swap=swap))
    _check_right((take.audio, take.truth, take.board, take.settings), invert, swap, take.truth)


def test_streaming_flags_frames_until_the_evidence_comes_and_counts_the_reversal():
    """Inverted, the board still for 6 s, then moving: streaming lets the prior's
    frames out flagged after its first 3 s, then switches once, visibly."""
    audio, truth, _, _ = render_scene(still_scene(10.0, seed=41, start_still_s=6.0), invert=True, seed=41)
    d = StreamDecoder(DecoderSettings(sample_rate_hz=48000, batch_s=0.0))
    parts, seen = [], []
    for block in np.array_split(audio, 100):
        parts.append(d.feed(block))
        seen.append(d.status())
    parts.append(d.flush())
    frames, st = Frames.concat(parts), d.status()
    assert st.inverted is True and st.polarity_certain and st.polarity_reversals == 1
    assert any(s.polarity_reversals == 0 and s.frames > 0 and not s.polarity_certain for s in seen)
    flagged = frames.polarity_uncertain
    assert flagged.any() and not flagged[-60:].any()
    assert frames.time_s[flagged].max() < frames.time_s[~flagged].min()  # flagged ones come first
    assert np.all(np.diff(frames.seq) >= 1)
    good = frames[~flagged]
    assert score(good, truth)["rms_pct"] < 0.1
    # Offline, the same recording is decided on the whole of it: no frame flagged.
    off, st = _decode(audio, offline=True)
    assert st.inverted is True and not off.polarity_uncertain.any() and st.polarity_reversals == 0


@pytest.mark.parametrize("invert", [False, True])
def test_offline_keeps_an_early_certain_verdict_the_whole_recording_still_leans_to(invert):
    """A tumbling board with gaps, a drop and a sync loss: the reference evidence
    over the whole of it ends just under the margin, still leaning the right way."""
    from processing.simulate import LineInSettings, render_recording
    s = LineInSettings(duration_s=8, seed=7, hp_corner_hz=(12, 9), gain_fs_per_v=0.9, hum_fs=0.004, invert=invert,
                       gaps=((1.5, 0.03, "silence"), (3.9, 0.01, "drop")), sync_loss=((2.5, 0.3),))
    rec = render_recording(s)
    frames, st = _decode(rec.audio, offline=True)
    assert st.inverted == invert and st.polarity_certain and not frames.polarity_uncertain.any()
    assert score(frames, rec.truth)["rms_pct"] < 0.1
