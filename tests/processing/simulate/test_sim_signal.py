"""The simulator's signal against SIGNAL.md: levels, timing, coupling, formats."""
from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from processing.core.layout import N_SLOTS
from processing.errors import MocapError
from processing.simulate import LineInSettings, render_recording
from processing.simulate import recorder
from processing.simulate.board import ZERO_G_V
from processing.simulate.timing import cycle_rate_hz
from processing.wav import read_wav

CLEAN = dict(hp_corner_hz=None, hiss_fs=0.0, board_noise_v=0.0, glitch_prob=0.0, fmt="float32")


def slot_average(audio: np.ndarray, fs: int, time_s: np.ndarray, middle=(0.35, 0.9)) -> np.ndarray:
    """A trivial decoder that knows the true cycle starts: mean of each slot's middle, minus slot 15."""
    x = np.concatenate(([0.0], np.cumsum(audio[:, 0], dtype=float)))
    start, length = time_s[:-1], np.diff(time_s)
    out = np.empty((len(start), N_SLOTS))
    for j in range(N_SLOTS):
        a = np.ceil((start + (j + middle[0]) * length / N_SLOTS) * fs).astype(int)
        b = np.floor((start + (j + middle[1]) * length / N_SLOTS) * fs).astype(int) + 1
        out[:, j] = (x[b] - x[a]) / (b - a)
    return out[:, :15] - out[:, 15:]


@pytest.mark.parametrize("fs", [44100, 48000, 88200, 96000])
def test_dc_clean_truth_is_what_a_slot_average_reads(fs):
    rec = render_recording(LineInSettings(fs=fs, seed=2, cycle_hz=57.0, duration_s=3.0, **CLEAN))
    err = slot_average(rec.audio, fs, rec.truth.time_s) - rec.truth.values[:-1]
    swing = np.ptp(rec.truth.values)
    assert swing > 0.5  # the values use a good part of the range
    assert np.abs(err).max() < 2e-4 * swing


def test_sync_edges_fall_at_the_truth_cycle_starts():
    rec = render_recording(LineInSettings(fs=44100, seed=4, duration_s=3.0, **CLEAN))
    sync = rec.audio[:, 1].astype(float)
    hi = sync > 0
    i = np.flatnonzero(hi[:-1] & ~hi[1:])
    edges = (i + sync[i] / (sync[i] - sync[i + 1])) / rec.fs  # linear interpolation of the crossing
    t = rec.truth.time_s
    near = edges[np.argmin(np.abs(edges[:, None] - t[None]), axis=0)]
    assert np.abs(near - t).max() < 0.25 / rec.fs  # sub-sample: the edge itself carries the timing
    rises = np.flatnonzero(~hi[:-1] & hi[1:]) / rec.fs
    mid = t[:-1] + 0.5 * np.diff(t)  # slot 8 starts half a cycle in (to within the slot jitter)
    assert np.abs(rises[np.argmin(np.abs(rises[:, None] - mid[None]), axis=0)] - mid).max() < 2 / rec.fs


def test_cycle_times_follow_the_configured_rate():
    steady = render_recording(LineInSettings(cycle_hz=57.0, drift_per_s=0, wobble=0, jitter=0, duration_s=2.0))
    np.testing.assert_allclose(np.diff(steady.truth.time_s), 1 / 57.0, rtol=1e-9)
    s = LineInSettings(cycle_hz=52.0, drift_per_s=0.005, wobble=0.02, jitter=0.0005, duration_s=20.0, seed=10,
                       hp_corner_hz=None, fs=44100, adc_oversample=1)
    t = render_recording(s).truth.time_s
    rate = 1 / np.diff(t)
    # The wobble's phase is random: the rate stays inside the drift-and-wobble envelope, and its
    # 20-s trend is the drift (the wobble's 7-s period averages out over a long fit).
    mid = t[:-1] + np.diff(t) / 2
    lo = 52.0 * (1 + 0.005 * mid) * (1 - 0.02) * (1 - 0.002)
    hi = 52.0 * (1 + 0.005 * mid) * (1 + 0.02) * (1 + 0.002)
    assert np.all((rate > lo) & (rate < hi))
    assert np.ptp(rate) > 52.0 * 0.09  # the drift really moved it ~10 % over 20 s
    slope = np.polyfit(mid, rate, 1)[0]
    assert slope == pytest.approx(52.0 * 0.005, rel=0.25)
    np.testing.assert_allclose(cycle_rate_hz(np.array([0.0, 10.0]), 60, 0.001, 0, 1, 0), [60.0, 60.6])


def test_jitter_is_per_cycle_and_small():
    t = render_recording(LineInSettings(drift_per_s=0, wobble=0, jitter=0.005, duration_s=4.0)).truth.time_s
    period = np.diff(t)
    assert 0 < np.std(period) * 60 < 0.005  # +-0.5 %: steady within a cycle (16 slot jitters average)


@pytest.mark.parametrize("fc", [1.0, 10.0, 30.0])
def test_ac_coupling_is_first_order_with_the_given_corner(fc):
    fs = 48000
    s = LineInSettings(fs=fs, hp_corner_hz=(fc, None), adc_oversample=1, hiss_fs=0.0)
    n = fs // 2
    step = np.r_[np.zeros(100), np.ones(n - 100)]
    x, _ = recorder.record(recorder.line_level(ZERO_G_V + step / s.gain_fs_per_v * 0.5, 0.1 * step, s), s,
                           np.random.default_rng(0), 0.0)
    t = (np.arange(n - 100)) / fs
    np.testing.assert_allclose(x[100:, 0], 0.5 * np.exp(-2 * np.pi * fc * t), atol=2e-3 * 0.5)
    np.testing.assert_allclose(x[100:, 1], 0.1, atol=1e-12)  # None: DC-coupled
    # Its magnitude response: -3 dB at the corner, first-order slope below.
    w, h = signal.sosfreqz(recorder.coupling_sos(fc, fs), worN=[fc / 10, fc, fc * 10], fs=fs)
    np.testing.assert_allclose(np.abs(h), [0.1 / np.sqrt(1.01), 1 / np.sqrt(2), 10 / np.sqrt(101)], rtol=1e-3)


def test_ac_coupled_recording_droops_but_the_truth_does_not_change():
    kw = dict(seed=3, duration_s=3.0, hiss_fs=0.0)
    dc = render_recording(LineInSettings(hp_corner_hz=None, **kw))
    ac = render_recording(LineInSettings(hp_corner_hz=(25.0, 20.0), **kw))
    np.testing.assert_array_equal(dc.truth.values, ac.truth.values)
    err_dc = slot_average(dc.audio, dc.fs, dc.truth.time_s) - dc.truth.values[:-1]
    err_ac = slot_average(ac.audio, ac.fs, ac.truth.time_s) - ac.truth.values[:-1]
    swing = np.ptp(dc.truth.values)
    assert np.sqrt(np.mean(err_ac ** 2)) > 0.02 * swing > 100 * np.sqrt(np.mean(err_dc ** 2))
    assert abs(np.mean(ac.audio[:, 0])) < 0.01  # no DC passes


@pytest.mark.parametrize("fmt, bits", [("int16", 16), ("int24", 24), ("float32", 32)])
def test_written_wav_is_the_audio_and_the_truth_csv_matches(tmp_path, fmt, bits):
    rec = render_recording(LineInSettings(fmt=fmt, fs=88200, duration_s=1.0, seed=1))
    paths = rec.write(tmp_path, "r")
    fs, x = read_wav(paths["wav"])
    assert fs == 88200 and x.shape == rec.audio.shape
    np.testing.assert_array_equal(x, rec.audio)
    rows = np.loadtxt(paths["truth_csv"], delimiter=",", skiprows=1)
    header = paths["truth_csv"].read_text().splitlines()[0]
    assert header == "seq,time_s,lost,sync_lost,clipped," + ",".join(f"v{i}" for i in range(1, 16))
    np.testing.assert_array_equal(rows[:, 0], rec.truth.seq)
    np.testing.assert_allclose(rows[:, 1], rec.truth.time_s, atol=1e-9)
    np.testing.assert_allclose(rows[:, 5:], rec.truth.values, atol=1e-9)
    assert '"fs": 88200' in paths["json"].read_text()


def test_same_seed_same_render_other_seed_other_render():
    a = render_recording(LineInSettings(seed=5, duration_s=1.0))
    b = render_recording(LineInSettings(seed=5, duration_s=1.0))
    c = render_recording(LineInSettings(seed=6, duration_s=1.0))
    np.testing.assert_array_equal(a.audio, b.audio)
    assert not np.array_equal(a.truth.values, c.truth.values)


@pytest.mark.parametrize("phase, msb_high", [(0.4, False), (0.6, True)])
def test_start_phase_starts_mid_cycle_and_seq_0_is_the_first_whole_cycle(phase, msb_high):
    rec = render_recording(LineInSettings(start_phase=phase, cycle_hz=60.0, drift_per_s=0, wobble=0, jitter=0,
                                          duration_s=1.0, **CLEAN))
    assert rec.truth.time_s[0] == pytest.approx((1 - phase) / 60.0, abs=1e-9)
    assert (rec.audio[0, 1] > 0) == msb_high  # slot 16 x phase: the MSB is high in slots 8-15
    assert rec.truth.time_s[-1] + 1 / 60.0 <= 1.0 + 1e-9  # only whole cycles in the truth


def test_10_seconds_at_44k1_fractional_slots_cover_the_recording():
    rec = render_recording(LineInSettings(fs=44100, cycle_hz=60.0, duration_s=10.0))
    assert rec.audio.shape == (441000, 2)
    assert 44100 / (60 * 16) == pytest.approx(45.9375)
    assert len(rec.truth) in (598, 599, 600, 601, 602)
    assert np.all(np.diff(rec.truth.seq) == 1)


@pytest.mark.parametrize("kw, message", [
    (dict(fmt="int8"), "fmt must be one of int16, int24, float32, got 'int8'"),
    (dict(hp_corner_hz=(10, 0)), "hp_corner_hz must be None or in (0, fs/4) Hz, got 0"),
    (dict(hp_corner_hz="x"), "hp_corner_hz must be one number, None, or a (left, right) pair"),
    (dict(cycle_hz=5), "cycle_hz must be in 20..200 Hz (SIGNAL.md: 50-70), got 5"),
    (dict(gaps=[(1.0, 0.1, "pause")]), "gap mode must be 'silence' or 'drop', got 'pause'"),
    (dict(gaps=[(1.0, 0.1)]), "gaps must be (start_s, duration_s, 'silence'|'drop') triples"),
    (dict(sync_loss=[(1.0, -1)]), "a sync loss needs start_s >= 0 and duration_s > 0"),
    (dict(fs=44100.5), "fs must be a whole number of Hz"),
    (dict(start_phase=1.0), "start_phase must be in [0, 1), got 1.0"),
])
def test_bad_settings_are_one_line_errors(kw, message):
    with pytest.raises(MocapError) as e:
        LineInSettings(**kw)
    assert message in str(e.value) and "\n" not in str(e.value)


def test_sweep_settings_stay_inside_signal_md():
    from processing.simulate import signal_range_settings
    draws = [signal_range_settings(k, duration_s=10) for k in range(300)]
    for s in draws:
        assert s.fs in (44100, 48000, 88200, 96000) and s.fmt in ("int16", "int24", "float32")
        assert 50 <= s.cycle_hz <= 70 and 50 <= s.cycle_hz * (1 + s.drift_per_s * 10) <= 70
        assert abs(s.drift_per_s) <= 0.005
        assert all(fc is None or 1 <= fc <= 30 for fc in s.hp_corner_hz)
    assert {s.invert for s in draws} == {True, False} and {s.swap for s in draws} == {True, False}
    assert any(s.gaps for s in draws) and any(s.sync_loss for s in draws)
    assert any(None in s.hp_corner_hz for s in draws)


def test_a_swept_render_has_a_consistent_truth():
    from processing.simulate import signal_range_settings
    s = signal_range_settings(0, duration_s=4)
    rec = render_recording(s)
    tr = rec.truth
    assert np.all(np.diff(tr.seq) == 1) and np.all(np.diff(tr.time_s) >= 0)
    assert tr.lost.any() == bool(s.gaps) and tr.sync_lost.any() == bool(s.sync_loss)
    n_drop = sum(round((t + d) * s.fs) - round(t * s.fs) for t, d, m in s.gaps if m == "drop")
    assert len(rec.audio) == round(4 * s.fs) - n_drop


def test_rendering_in_blocks_does_not_change_the_audio(monkeypatch):
    from processing.simulate import render
    s = LineInSettings(seed=8, duration_s=1.0, fmt="float32", sync_loss=[(0.3, 0.2)], glitch_prob=0.2)
    whole = render_recording(s)
    monkeypatch.setattr(render, "BLOCK", 12345)
    np.testing.assert_array_equal(render_recording(s).audio, whole.audio)
