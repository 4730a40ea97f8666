"""Start-up repair of what a crash left: headers fixed to the whole frames held, partial frames
cut, `.part` renamed, headerless files rebuilt from their sidecar or quarantined; never deleted."""
from __future__ import annotations

import json

from processing.wav import read_info
from recorderd.formats import FORMATS
from recorderd.segments import repair_dir
from recorderd.sidecar import write_sidecar
from processing.core.wavheader import wav_header
from recorderd_helpers import frame_index, ramp

S16 = FORMATS["S16_LE"]


def _seg(d, name, claimed, frames, extra=b"", side=True):
    p = d / name
    p.write_bytes(wav_header(48000, 2, S16.bits, S16.wav_tag, claimed) + ramp(frames) + extra)
    if side:
        write_sidecar(str(d / (name.split(".wav")[0] + ".json")),
                      {"format": "S16_LE", "rate_hz": 48000, "channels": 2, "first_frame": 0,
                       "overruns": [], "complete": False})
    return p


def test_repairs_part_files_and_lying_headers(tmp_path):
    _seg(tmp_path, "a-0001.wav.part", 0, 1000, extra=b"\x01")  # kill -9: header lagging, half a frame
    _seg(tmp_path, "a-0002.wav", 5000, 1200)  # power loss after rename: claims more than it holds
    _seg(tmp_path, "a-0003.wav", 700, 700)  # consistent: left alone
    actions = repair_dir(str(tmp_path))
    assert len(actions) == 2 and "header claimed 0 frames, file holds 1000" in actions[0]
    assert not list(tmp_path.glob("*.part"))
    for name, n in (("a-0001.wav", 1000), ("a-0002.wav", 1200), ("a-0003.wav", 700)):
        info = read_info(tmp_path / name)  # strict: header == contents
        assert info.n_frames == n and (tmp_path / name).stat().st_size == 44 + 4 * n
        with open(tmp_path / name, "rb") as f:
            f.seek(44)
            assert (frame_index(f.read()) == list(range(n))).all()
    side = json.loads((tmp_path / "a-0001.json").read_text())
    assert side["repaired"] == {"header_claimed_frames": 0, "file_held_frames": 1000}
    assert side["frames"] == 1000 and side["complete"] is False
    assert repair_dir(str(tmp_path)) == []  # idempotent


def test_headerless_file_rebuilt_from_sidecar_or_quarantined(tmp_path):
    p = _seg(tmp_path, "b-0001.wav.part", 0, 500)
    p.write_bytes(b"\0" * 44 + ramp(500))  # header never reached the disk
    q = _seg(tmp_path, "c-0001.wav.part", 0, 10, side=False)
    q.write_bytes(b"garbage")
    actions = repair_dir(str(tmp_path))
    assert any("moved to quarantine" in a for a in actions)
    assert (tmp_path / "quarantine" / "c-0001.wav.part").read_bytes() == b"garbage"  # kept
    info = read_info(tmp_path / "b-0001.wav")
    assert info.n_frames == 500 and info.rate == 48000


def test_stale_sidecar_temporaries_removed(tmp_path):
    (tmp_path / "x.json.tmp").write_text("{")
    repair_dir(str(tmp_path))
    assert not list(tmp_path.glob("*.tmp"))


def test_a_segment_killed_before_its_header_was_in_place_leaves_nothing_to_repair(tmp_path):
    """A segment is created under `.wav.part.new`, its header written, then renamed: killed in
    between, what is left never held audio and goes; one that somehow did is repaired as a part."""
    (tmp_path / "d-0001.wav.part.new").write_bytes(b"")
    (tmp_path / "d-0002.wav.part.new").write_bytes(wav_header(48000, 2, S16.bits, S16.wav_tag, 0))
    _seg(tmp_path, "d-0003.wav.part.new", 0, 300)
    actions = repair_dir(str(tmp_path))
    assert sorted(p.name for p in tmp_path.glob("*.wav*")) == ["d-0003.wav"] and len(actions) == 1
    assert read_info(tmp_path / "d-0003.wav").n_frames == 300
