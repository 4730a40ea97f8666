"""`mocap decode`: outputs, segments as one stream, and one-line errors for bad input."""
from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pytest

from processing.capture import read_capture
from processing.cli import main
from processing.simulate import LineInSettings, render_recording
from processing.wav import write_wav


@pytest.fixture(scope="module")
def rec():
    return render_recording(LineInSettings(duration_s=5, seed=3, hp_corner_hz=(10, 10)))


@pytest.fixture
def wav(tmp_path, rec):
    p = tmp_path / "take.wav"
    write_wav(p, rec.fs, rec.audio)
    return p


def run(capsys, *argv):
    code = main(["decode", *map(str, argv)])
    out = capsys.readouterr()
    return code, out.err


def test_csv_and_binary_agree(tmp_path, wav, capsys):
    code, err = run(capsys, wav, "-o", tmp_path / "c.csv")
    assert code == 0 and "frames" in err
    assert run(capsys, wav, "-o", tmp_path / "c.npz", "-q")[0] == 0
    a, meta = read_capture(tmp_path / "c.csv")
    b, _ = read_capture(tmp_path / "c.npz")
    assert len(a) > 250 and np.array_equal(a.seq, b.seq)
    assert np.allclose(a.values, b.values, atol=1e-6)
    header = [ln for ln in (tmp_path / "c.csv").read_text().splitlines() if not ln.startswith("#")][0]
    assert header.startswith("seq,time_s,s1_x,s1_y,s1_z,s2_x") and ",s5_z,locked,clipped" in header
    assert meta["sample_rate_hz"] == 48000


def test_segments_decode_as_one_stream(tmp_path, rec, wav, capsys):
    cuts = [40_000, 97_123, 160_001]  # mid-cycle, so frames span the boundaries
    names = []
    for i, part in enumerate(np.split(rec.audio, cuts)):
        names.append(tmp_path / f"seg{i}.wav")
        write_wav(names[-1], rec.fs, part)
    run(capsys, wav, "-o", tmp_path / "whole.npz", "-q")
    run(capsys, *names, "-o", tmp_path / "parts.npz", "-q")
    assert read_capture(tmp_path / "whole.npz")[0].equals(read_capture(tmp_path / "parts.npz")[0])


def test_sidecar_places_the_samples_lost_between_segments(tmp_path, rec, capsys):
    a, b = rec.audio[:120_000], rec.audio[150_000:]
    write_wav(tmp_path / "s0.wav", rec.fs, a)
    write_wav(tmp_path / "s1.wav", rec.fs, b)
    (tmp_path / "s0.json").write_text(json.dumps({"first_frame": 0}))
    (tmp_path / "s1.json").write_text(json.dumps({"first_frame": 150_000}))
    run(capsys, tmp_path / "s0.wav", tmp_path / "s1.wav", "-o", tmp_path / "g.npz", "-q")
    frames, _ = read_capture(tmp_path / "g.npz")
    run(capsys, tmp_path / "s0.wav", "-o", tmp_path / "w.npz", "-q")
    late = frames.time_s > 150_000 / rec.fs + 0.05
    assert frames.time_s[late][0] > 3.1  # times stay on the stream's clock across the gap
    jump = np.diff(frames.seq).max()
    assert 25 <= jump <= 40  # about 0.625 s of cycles counted as lost


def bad_files(tmp_path, rec):
    fs = rec.fs
    p = {}
    p["not a WAV"] = tmp_path / "notes.wav"
    p["not a WAV"].write_text("hello")
    p["mono"] = tmp_path / "mono.wav"
    write_wav(p["mono"], fs, rec.audio[:, 0])
    p["8-bit"] = tmp_path / "8bit.wav"
    data = bytes(1000)
    p["8-bit"].write_bytes(b"RIFF" + struct.pack("<I", 36 + len(data)) + b"WAVE" + b"fmt "
                           + struct.pack("<IHHIIHH", 16, 1, 2, fs, fs * 2, 2, 8)
                           + b"data" + struct.pack("<I", len(data)) + data)
    good = tmp_path / "good.wav"
    write_wav(good, fs, rec.audio)
    p["truncated header"] = tmp_path / "hdr.wav"
    p["truncated header"].write_bytes(good.read_bytes()[:30])
    p["silent"] = tmp_path / "silent.wav"
    write_wav(p["silent"], fs, np.zeros((fs * 4, 2)))
    p["no sync"] = tmp_path / "noise.wav"
    write_wav(p["no sync"], fs, np.random.default_rng(0).normal(0, 0.1, (fs * 4, 2)))
    p["nonexistent"] = tmp_path / "nowhere.wav"
    return p


EXPECTED = {
    "not a WAV": "not a WAV file", "mono": "1 channel(s); expected a stereo",
    "8-bit": "8-bit WAV", "truncated header": "truncated WAV header",
    "silent": "silent",
    "no sync": "no sync signal on either channel", "nonexistent": "no such file",
}


@pytest.mark.parametrize("kind", list(EXPECTED))
def test_bad_input_is_one_line(tmp_path, rec, capsys, kind):
    path = bad_files(tmp_path, rec)[kind]
    code, err = run(capsys, path, "-o", tmp_path / "out.csv")
    assert code != 0
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert EXPECTED[kind] in lines[0] and str(path.name) in lines[0]
    assert not (tmp_path / "out.csv").exists()


RECORDINGS = Path(__file__).resolve().parents[3] / "shared" / "data" / "recordings"


@pytest.mark.skipif(not (RECORDINGS / "r04_hp3_96k24.wav").exists(), reason="../shared/data absent")
@pytest.mark.parametrize("name, keep", [("r01_dc_48k16.wav", 0.6), ("r04_hp3_96k24.wav", 0.35)])
def test_a_wav_cut_short_decodes_what_is_there_with_one_warning(tmp_path, capsys, name, keep):
    """A recorder that lost power, a copy cut short mid-frame: the whole frames there are decoded,
    exactly as the same leading part of the intact file, and one warning line names the file and
    both counts (it was refused: `truncated WAV data`). A header cut short is still refused."""
    from processing.core.wavheader import wav_header
    from processing.wav import read_info
    src = RECORDINGS / name
    info = read_info(src)
    raw = src.read_bytes()
    held = int(info.n_frames * keep)
    cut = tmp_path / name
    cut.write_bytes(raw[: info.data_offset + held * info.frame_bytes + info.frame_bytes // 2])  # mid-frame
    lead = tmp_path / "lead.wav"
    tag = 3 if info.is_float else 1
    lead.write_bytes(wav_header(info.rate, info.channels, info.bits, tag, held)
                     + raw[info.data_offset: info.data_offset + held * info.frame_bytes])
    code, err = run(capsys, cut, "-o", tmp_path / "cut.npz", "-q")
    assert code == 0
    assert err.strip().splitlines() == [f"warning: {cut}: truncated WAV data (header claims {info.n_frames} "
                                        f"frames, file holds {held}); reading the {held} whole frames there"]
    assert run(capsys, lead, "-o", tmp_path / "lead.npz", "-q") == (0, "")
    a, meta_a = read_capture(tmp_path / "cut.npz")
    b, meta_b = read_capture(tmp_path / "lead.npz")
    assert len(a) > 100 and a.equals(b) and np.array_equal(a.time_s, b.time_s)
    assert meta_a["duration_s"] == meta_b["duration_s"] == round(held / info.rate, 6)
    cut.write_bytes(raw[:12])
    code, err = run(capsys, cut, "-o", tmp_path / "x.npz")
    assert code == 2 and err.strip() == f"mocap decode: error: {cut}: truncated WAV header (no 'fmt ' chunk)"
