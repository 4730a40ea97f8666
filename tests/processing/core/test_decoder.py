"""The decoder against the contract (SIGNAL.md): shared recordings, a sweep of
the simulator over the whole range SIGNAL.md allows, and streaming = batch."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from processing.core.decoder import DecoderSettings, StreamDecoder, decode
from processing.core.frames import Frames
from processing.simulate import LineInSettings, render_recording
from processing.simulate.sweep import signal_range_settings
from processing.wav import read_wav

from decode_score import CsvTruth, score

RECORDINGS = Path(__file__).resolve().parents[3] / ".." / "shared" / "data" / "recordings"
NAMES = ["r01_dc_48k16", "r02_hp10_48k16", "r03_hp25_44k1", "r04_hp3_96k24", "r05_inverted_float",
         "r06_swapped_hum", "r07_gaps_syncloss", "r08_dropped_samples", "r09_clipping", "r10_slow_drift"]

# The acceptance figures of the signal core.
MAX_RMS_PCT = 0.1
MIN_COVERAGE = 0.99
MAX_TIME_RMS_US = 20.0


def check(frames, truth):
    s = score(frames, truth)
    assert s["rms_pct"] <= MAX_RMS_PCT, s
    assert s["coverage"] >= MIN_COVERAGE, s
    assert s["time_rms_us"] <= MAX_TIME_RMS_US, s
    assert s["silent_bad"] == 0, s
    assert s["unmatched"] == 0, s
    return s


@pytest.mark.parametrize("name", NAMES)
def test_shared_recordings(name):
    wav = RECORDINGS / f"{name}.wav"
    if not wav.exists():
        pytest.skip("../shared/data/recordings is not beside the repository")
    fs, x = read_wav(wav)
    d = StreamDecoder(DecoderSettings(sample_rate_hz=fs))  # told nothing else
    frames = Frames.concat([d.feed(x), d.flush()])
    check(frames, CsvTruth(RECORDINGS / f"{name}.truth.csv"))
    st_ = d.status()
    assert st_.inverted == ("inverted" in name)
    assert st_.sync_channel == (0 if "swapped" in name else 1)


SWEEP = [
    dict(fs=44100, hp_corner_hz=(25, 20), cycle_hz=57),
    dict(fs=48000, hp_corner_hz=(30, 30), cycle_hz=50),
    dict(fs=48000, hp_corner_hz=(1, 1), cycle_hz=70, fmt="int24"),
    dict(fs=88200, hp_corner_hz=(15, 5), cycle_hz=65, fmt="float32"),
    dict(fs=96000, hp_corner_hz=None, cycle_hz=52),
    dict(hp_corner_hz=(10, 10), invert=True, swap=True),
    dict(hp_corner_hz=(10, 10), hum_fs=0.01, hum_hz=60),
    dict(fs=44100, hp_corner_hz=(20, 20), hum_fs=0.005, hum_hz=50, invert=True),
    dict(hp_corner_hz=(10, 10), drift_per_s=0.005, wobble=0.02),
    dict(hp_corner_hz=(10, 10), gaps=((2.0, 0.05, "silence"), (4.0, 0.02, "drop")),
         sync_loss=((5.0, 0.4),)),
    dict(hp_corner_hz=(6, 6), gain_fs_per_v=1.0),  # clips
    dict(hp_corner_hz=(10, 10), dc_offset_fs=(0.01, -0.02), hiss_fs=5e-4),
    dict(hp_corner_hz=(10, 10), start_phase=0.37, jitter=0.002),
]


@pytest.mark.parametrize("case", range(len(SWEEP)))
def test_simulator_sweep(case):
    rec = render_recording(LineInSettings(duration_s=6, seed=100 + case, **SWEEP[case]))
    frames = decode(rec.audio, DecoderSettings(sample_rate_hz=rec.fs))
    check(frames, rec.truth)
    if rec.truth.clipped.any():
        near = np.isin(np.round(frames.time_s, 3), np.round(rec.truth.time_s[rec.truth.clipped], 3))
        assert frames.clipped[near].all()


@pytest.mark.parametrize("seed", range(8))
def test_random_draws_over_the_whole_signal_range(seed):
    """Rate, format, corners, cycle rate and drift, polarity, channel order,
    hum, hiss, DC offset, gain, and sometimes a gap, a drop and a sync loss."""
    rec = render_recording(signal_range_settings(seed, duration_s=6))
    check(decode(rec.audio, DecoderSettings(sample_rate_hz=rec.fs)), rec.truth)


@pytest.fixture(scope="module")
def faulty():
    s = LineInSettings(duration_s=5, seed=7, hp_corner_hz=(12, 9), gain_fs_per_v=0.9, hum_fs=0.004,
                       gaps=((1.5, 0.03, "silence"), (3.9, 0.01, "drop")), sync_loss=((2.5, 0.3),))
    rec = render_recording(s)
    return rec, decode(rec.audio, DecoderSettings(sample_rate_hz=rec.fs, analysis_s=1.0))


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cuts=st.lists(st.integers(0, 5 * 48000), max_size=60),
       batch_s=st.sampled_from([0.0, 0.01, 0.25]))
def test_any_chunking_gives_the_batch_frames(faulty, cuts, batch_s):
    rec, batch = faulty
    d = StreamDecoder(DecoderSettings(sample_rate_hz=rec.fs, analysis_s=1.0, batch_s=batch_s))
    parts = [d.feed(c) for c in np.split(rec.audio, sorted(cuts))] + [d.flush()]
    assert Frames.concat(parts).equals(batch)


@pytest.fixture(scope="module")
def faulty_int16(faulty):
    rec, _ = faulty
    pcm = np.clip(np.round(rec.audio * 32768), -32768, 32767).astype(np.int16)
    return rec.fs, pcm, decode(pcm / np.float32(32768), DecoderSettings(sample_rate_hz=rec.fs, analysis_s=1.0))


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cuts=st.lists(st.integers(0, 5 * 48000), max_size=30), batch_s=st.sampled_from([0.0, 0.25]))
def test_int16_blocks_give_the_frames_of_their_float_values(faulty_int16, cuts, batch_s):
    """Integer PCM is split and scaled on the way in (and the buffer's memory
    reused from block to block): the frames are those of the same samples as floats."""
    fs, pcm, want = faulty_int16
    d = StreamDecoder(DecoderSettings(sample_rate_hz=fs, analysis_s=1.0, batch_s=batch_s))
    parts = [d.feed(c) for c in np.split(pcm, sorted(cuts))] + [d.flush()]
    assert Frames.concat(parts).equals(want)
    assert d.status().peak == float(np.abs(pcm.astype(np.float32) / 32768).max())


def test_known_gap_advances_seq(faulty):
    rec, batch = faulty
    cut = slice(int(3.0 * rec.fs), int(3.2 * rec.fs))  # after acquisition
    d = StreamDecoder(DecoderSettings(sample_rate_hz=rec.fs, analysis_s=1.0))
    parts = [d.feed(rec.audio[: cut.start]), d.feed_gap(cut.stop - cut.start),
             d.feed(rec.audio[cut.stop:]), d.flush()]
    frames = Frames.concat(parts)
    assert not np.any((frames.time_s > cut.start / rec.fs - 0.001) & (frames.time_s < cut.stop / rec.fs - 0.016))
    later = frames.time_s > 3.2
    j = np.searchsorted(batch.time_s, frames.time_s[later] - 1e-4)
    assert np.allclose(batch.time_s[j], frames.time_s[later], atol=1e-4)
    assert np.array_equal(frames.seq[later], batch.seq[j])
    assert d.status().cycles_lost >= 12


def test_frames_carry_the_faults(faulty):
    rec, frames = faulty
    assert frames.clipped.any()
    gap = (frames.time_s > 1.49) & (frames.time_s < 1.53)
    assert not gap.any()  # no frame built from samples on both sides of the silence
    assert np.all(np.diff(frames.seq) >= 1)
    assert np.diff(frames.seq).max() > 1


def test_resynchronises_within_two_cycles(faulty):
    rec, frames = faulty
    back = 2.5 + 0.3
    after = frames.time_s[(frames.time_s > back) & frames.good]
    assert after.size and after[0] - back < 2.5 / 60


@pytest.mark.parametrize("fmt", ["float32", "int16"])
def test_a_noise_free_recording_is_not_taken_for_gaps(fmt, recwarn):
    """A perfectly quiet recorder holds each level exactly; that is no filled gap."""
    rec = render_recording(LineInSettings(duration_s=4, hiss_fs=0.0, board_noise_v=0.0,
                                          glitch_prob=0.0, fmt=fmt))
    frames = decode(rec.audio, DecoderSettings(sample_rate_hz=rec.fs))
    assert len(frames) >= len(rec.truth.seq) - 2
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cuts=st.lists(st.integers(0, 5 * 48000), max_size=40), batch_s=st.sampled_from([0.0, 0.25]),
       offline=st.booleans())
def test_any_chunking_gives_the_batch_frames_while_the_polarity_is_open(cuts, batch_s, offline, still_start):
    """Both hypotheses tracked until the board moves (4 s in): any split still gives
    the batch frames, flags and all, streaming and offline."""
    audio, batch = still_start[offline]
    d = StreamDecoder(DecoderSettings(sample_rate_hz=48000, batch_s=batch_s, offline=offline))
    parts = [d.feed(c) for c in np.split(audio, sorted(cuts))] + [d.flush()]
    assert Frames.concat(parts).equals(batch)


@pytest.fixture(scope="module")
def still_start():
    from polarity_scenes import render_scene, still_scene
    audio, *_ = render_scene(still_scene(6.0, seed=9, start_still_s=4.0), invert=True, seed=9)
    out = {off: (audio, decode(audio, DecoderSettings(sample_rate_hz=48000, offline=off))) for off in (False, True)}
    assert out[False][1].polarity_uncertain.any() and not out[True][1].polarity_uncertain.any()
    return out
