"""`mocap level-check`: on every shared recording it finds the sync, the rate, the corner and
the polarity, and reports r09's clipping and r07's sync loss and gaps where they are; the
missing-signal detector and the level figures on synthetic input; refusals pinned."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, strategies as st

from processing.cli import main
from processing.errors import InputError
from processing.levelcheck import (CLIP_LEVEL, channel_levels, check_levels, level_check_file,
                                   missing_signal, runs)
from processing.wav import write_wav

REPO = Path(__file__).resolve().parents[2]
RECORDINGS = REPO.parent / "shared" / "data" / "recordings"
NAMES = sorted(p.stem for p in RECORDINGS.glob("r*.wav")) if RECORDINGS.is_dir() else []
needs_data = pytest.mark.skipif(not NAMES, reason="../shared/data/recordings absent")


def truth(name):
    render = json.loads((RECORDINGS / f"{name}.json").read_text())["render"]
    t = np.genfromtxt(RECORDINGS / f"{name}.truth.csv", delimiter=",", names=True)
    ok = np.diff(t["seq"]) == 1
    return render, float(np.median(1 / np.diff(t["time_s"])[ok]))


@pytest.fixture(scope="module")
def reports():
    return {n: level_check_file(RECORDINGS / f"{n}.wav", seconds=0) for n in NAMES}


@needs_data
@pytest.mark.parametrize("name", NAMES)
def test_every_recording_sync_rate_corner_polarity(reports, name):
    r = reports[name]
    render, rate = truth(name)
    assert r.sync_channel == (0 if render.get("swap") else 1)
    assert r.channels[r.sync_channel].role == "sync"
    assert r.inverted is bool(render.get("invert", False))
    assert r.cycle_hz == pytest.approx(rate, rel=0.005)
    mux_fc, sync_fc = render["hp_fc"] or (0.0, 0.0)  # (multiplexer, sync) before any swap
    assert r.corner_hz == pytest.approx(mux_fc, rel=0.15, abs=0.2)
    assert r.sync_corner_hz == pytest.approx(sync_fc, rel=0.05, abs=0.2)
    assert r.seconds == pytest.approx(json.loads((RECORDINGS / f"{name}.json").read_text())
                                      ["duration_s"], abs=0.2)


@needs_data
@pytest.mark.parametrize("name", NAMES)
def test_problems_only_where_the_recording_has_them(reports, name):
    r = reports[name]
    clip = [p for p in r.problems if p.startswith("clipping")]
    assert bool(clip) == (name == "r09_clipping"), r.problems
    assert bool(r.sync_missing) == (name == "r07_gaps_syncloss"), r.sync_missing
    if name not in ("r07_gaps_syncloss", "r09_clipping"):
        assert r.ok, r.problems


@needs_data
def test_r09_clipping_is_reported_on_the_multiplexer_channel(reports):
    r = reports["r09_clipping"]
    mux = r.channels[1 - r.sync_channel]
    assert mux.clipped_samples > 0 and mux.peak >= CLIP_LEVEL
    assert r.channels[r.sync_channel].clipped_samples == 0
    assert r.clipped_cycles > 0
    assert r.problems[0].startswith("clipping: ") and "left (multiplexer)" in r.problems[0]


@needs_data
def test_r07_sync_loss_and_gaps_where_they_were_rendered(reports):
    r = reports["r07_gaps_syncloss"]
    render = json.loads((RECORDINGS / "r07_gaps_syncloss.json").read_text())["render"]
    (t0, d0), = render["sync_loss"]
    (iv,) = r.sync_missing
    assert iv.start_s == pytest.approx(t0, abs=0.01) and iv.duration_s == pytest.approx(d0, abs=0.02)
    assert [(round(g.start_s, 2), round(g.duration_s, 2)) for g in r.silence] == \
        [tuple(g) for g in render["gaps"]]
    assert any(p.startswith("sync missing for 0.50 s from 5.00 s") for p in r.problems)


@needs_data
def test_default_reads_five_seconds_and_cli_exit_status(capsys):
    assert main(["level-check", str(RECORDINGS / "r01_dc_48k16.wav")]) == 0
    out = capsys.readouterr().out
    assert ": 5.0 s, 48000 Hz int16" in out and "ok: levels and sync look right" in out
    assert main(["level-check", str(RECORDINGS / "r09_clipping.wav"), "--json"]) == 1
    d = json.loads(capsys.readouterr().out)
    assert d["ok"] is False and d["channels"][0]["clipped_samples"] > 0


# -- synthetic -----------------------------------------------------------------------------

def board_like(fs=48000, seconds=4.0, cycle_hz=60.0, amp=0.4, seed=0):
    """Staircase of random levels on the left, the slot counter's MSB on the right."""
    rng = np.random.default_rng(seed)
    n = int(fs * seconds)
    slot = (np.arange(n) * cycle_hz * 16 / fs).astype(int)
    levels = rng.uniform(-amp, amp, slot.max() + 1)
    x = np.column_stack([levels[slot], np.where(slot % 16 < 8, -0.25, 0.25)])
    return x + rng.normal(0, 1e-4, x.shape), fs  # a little hiss, as every card has


def test_synthetic_board_signal_silence_and_sync_loss():
    x, fs = board_like()
    x[int(1.0 * fs): int(1.3 * fs)] = 0  # a gap
    x[int(2.0 * fs): int(2.6 * fs), 1] = 0  # the sync channel unplugged
    silence, gone = missing_signal(x, fs, 1)
    assert [(round(i.start_s, 3), round(i.duration_s, 3)) for i in silence] == [(1.0, 0.3)]
    assert [(round(i.start_s, 3), round(i.duration_s, 3)) for i in gone] == [(2.0, 0.6)]


def test_no_sync_is_the_first_thing_to_fix():
    x, fs = board_like()
    x[:, 1] = 0
    r = check_levels(x, fs)
    assert r.sync_channel is None
    assert any(p.startswith("no sync found on either channel") for p in r.problems)


def test_quiet_input_asks_for_more_gain():
    x, fs = board_like(amp=0.04)
    x[:, 1] *= 0.1
    r = check_levels(x, fs)
    assert r.sync_channel is not None, r
    assert any("raise the capture gain" in p for p in r.problems), r.problems


def test_channel_levels_exact():
    x = np.array([[0.5, -1.0], [-0.25, 0.9999], [0.0, 0.2]])
    left, right = channel_levels(x)
    assert (left.peak, left.swing, left.clipped_samples) == (0.5, 0.75, 0)
    assert (right.peak, right.clipped_samples) == (1.0, 2)
    assert left.peak_dbfs == pytest.approx(-6.0206, abs=1e-4)


@given(st.lists(st.booleans(), max_size=60))
def test_runs_cover_exactly_the_true_windows(mask):
    got = np.zeros(len(mask), bool)
    for iv in runs(np.array(mask, bool), 0.5):
        a, n = round(iv.start_s / 0.5), round(iv.duration_s / 0.5)
        assert n > 0 and not got[a: a + n].any()
        got[a: a + n] = True
    assert got.tolist() == list(mask)


def test_refusals_are_one_line(tmp_path, capsys):
    mono = tmp_path / "mono.wav"
    write_wav(mono, 48000, np.zeros((48000, 1)))
    with pytest.raises(InputError, match=r"mono\.wav: 1 channel\(s\); expected a stereo line-in"):
        level_check_file(mono)
    short = tmp_path / "short.wav"
    write_wav(short, 48000, np.zeros((4800, 2)))
    with pytest.raises(InputError, match=r"short\.wav: 0\.10 s of audio; expected at least 0\.5 s"):
        level_check_file(short)
    with pytest.raises(InputError, match=r"--seconds -1\.0: expected a positive number"):
        level_check_file(short, -1.0)
    assert main(["level-check", str(tmp_path / "nope.wav")]) == 2
    assert capsys.readouterr().err.strip() == f"mocap level-check: error: {tmp_path / 'nope.wav'}: no such file"


@pytest.mark.skipif(not (RECORDINGS / "r01_dc_48k16.wav").exists(), reason="../shared/data not present")
def test_a_wav_shorter_than_its_header_is_a_problem(tmp_path):
    """It read 'ok: levels and sync look right' on a file short of what was recorded."""
    cut = tmp_path / "cut.wav"
    cut.write_bytes((RECORDINGS / "r01_dc_48k16.wav").read_bytes()[:600_000])
    r = level_check_file(cut)
    assert not r.ok and len(r.problems) == 1
    assert r.problems[0].startswith("truncated WAV data (header claims") and "mocap decode decodes only what is there" in r.problems[0]
    assert level_check_file(RECORDINGS / "r01_dc_48k16.wav").ok
