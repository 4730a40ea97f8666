"""Recorder faults (SIGNAL.md, "What the recorder adds") and how the truth marks them."""
from __future__ import annotations

import numpy as np
import pytest

from processing.simulate import LineInSettings, render_recording

BASE = dict(seed=11, duration_s=4.0, hp_corner_hz=(9.0, 9.0))


def test_inversion_and_swap_change_the_audio_not_the_truth():
    plain = render_recording(LineInSettings(fmt="float32", **BASE))
    inv = render_recording(LineInSettings(fmt="float32", invert=True, **BASE))
    swp = render_recording(LineInSettings(fmt="float32", swap=True, **BASE))
    np.testing.assert_array_equal(inv.audio, -plain.audio)
    np.testing.assert_array_equal(swp.audio, plain.audio[:, ::-1])
    for r in (inv, swp):
        np.testing.assert_array_equal(r.truth.values, plain.truth.values)
        np.testing.assert_array_equal(r.truth.time_s, plain.truth.time_s)


def test_silence_gaps_are_zeros_and_their_cycles_lost():
    s = LineInSettings(gaps=[(1.0, 0.05, "silence"), (2.5, 0.2, "silence")], **BASE)
    rec = render_recording(s)
    assert rec.audio.shape[0] == 4 * 48000
    for t, d, _ in s.gaps:
        assert not rec.audio[int(t * 48000):int((t + d) * 48000)].any()
    tr = rec.truth
    period = np.median(np.diff(tr.time_s))
    for t, d, _ in s.gaps:
        hit = (tr.time_s < t + d) & (tr.time_s + period > t)
        assert tr.lost[hit].all() and hit.sum() >= round(d / period)
    assert tr.lost.sum() == sum(((tr.time_s < t + d) & (tr.time_s + np.r_[np.diff(tr.time_s), period] > t)).sum()
                                for t, d, _ in s.gaps)


def test_dropped_samples_shorten_the_file_and_shift_the_clock():
    kw = dict(BASE, fmt="float32")
    whole = render_recording(LineInSettings(**kw))
    rec = render_recording(LineInSettings(gaps=[(2.0, 0.031, "drop")], **kw))
    n_drop = round(0.031 * 48000)
    assert rec.audio.shape[0] == whole.audio.shape[0] - n_drop
    i0 = 2 * 48000
    np.testing.assert_array_equal(rec.audio[:i0], whole.audio[:i0])
    np.testing.assert_array_equal(rec.audio[i0:], whole.audio[i0 + n_drop:])
    tr = rec.truth
    np.testing.assert_array_equal(tr.seq, whole.truth.seq)  # seq counts the lost cycles
    after = whole.truth.time_s >= 2.031
    np.testing.assert_allclose(tr.time_s[after], whole.truth.time_s[after] - n_drop / 48000, atol=1e-12)
    assert 2 <= tr.lost.sum() <= 4 and not tr.lost[after & (whole.truth.time_s > 2.05)].any()
    inside = (whole.truth.time_s > 2.0) & (whole.truth.time_s < 2.031)
    np.testing.assert_allclose(tr.time_s[inside], 2.0, atol=1e-12)  # the cut's place on the recording
    assert np.all(np.diff(tr.time_s) >= 0)


def test_sync_loss_flattens_the_sync_channel_and_flags_its_cycles():
    rec = render_recording(LineInSettings(seed=3, duration_s=3.0, hp_corner_hz=None, hiss_fs=0.0,
                                          sync_loss=[(1.0, 0.5)]))
    sync = rec.audio[:, 1]
    assert np.abs(sync[int(1.01 * 48000):int(1.49 * 48000)]).max() < 1e-3
    assert np.median(np.abs(sync[int(1.6 * 48000):])) > 0.24  # back at +-sync_fs
    tr = rec.truth
    assert tr.sync_lost.sum() in range(29, 33) and not tr.lost.any()
    assert tr.time_s[tr.sync_lost].min() < 1.0 < tr.time_s[tr.sync_lost].min() + 0.02


def test_clipping_is_at_the_level_and_flagged_per_cycle():
    rec = render_recording(LineInSettings(seed=9, duration_s=4.0, hp_corner_hz=6.0, gain_fs_per_v=0.9, fmt="float32"))
    x = np.abs(rec.audio[:, 0])
    assert x.max() == 1.0
    tr = rec.truth
    assert 0 < tr.clipped.sum() < len(tr) / 2
    fs = rec.fs
    for k in np.flatnonzero(tr.clipped)[:5]:
        a, b = int(np.ceil(tr.time_s[k] * fs)), int(np.ceil(tr.time_s[k + 1] * fs))
        assert x[a:b].max() == 1.0
    clean = np.flatnonzero(~tr.clipped[:-1])
    a, b = np.ceil(tr.time_s[clean] * fs).astype(int), np.ceil(tr.time_s[clean + 1] * fs).astype(int)
    assert all(x[i:j].max() < 1.0 for i, j in zip(a, b))


@pytest.mark.parametrize("hz", [50.0, 60.0])
def test_hum_is_at_the_mains_frequency(hz):
    kw = dict(seed=2, duration_s=2.0, hp_corner_hz=None, fmt="float32")
    rec = render_recording(LineInSettings(hum_fs=0.01, hum_hz=hz, **kw))
    ref = render_recording(LineInSettings(**kw))
    d = (rec.audio - ref.audio)[:, 1].astype(float)
    spec = np.abs(np.fft.rfft(d))
    f = np.fft.rfftfreq(len(d), 1 / rec.fs)
    assert f[np.argmax(spec)] == pytest.approx(hz, abs=0.5)
    assert np.abs(d).max() == pytest.approx(0.01 * 1.3, rel=0.1)


def test_dc_offset_and_hiss_are_as_set():
    kw = dict(seed=2, duration_s=2.0, fmt="float32", hiss_fs=0.0)
    ref = render_recording(LineInSettings(**kw))
    rec = render_recording(LineInSettings(**{**kw, "hiss_fs": 0.002}, dc_offset_fs=(0.01, -0.02)))
    d = (rec.audio - ref.audio).astype(float)
    np.testing.assert_allclose(d.mean(axis=0), [0.01, -0.02], atol=2e-4)
    np.testing.assert_allclose(d.std(axis=0), [0.002, 0.002], rtol=0.05)
