"""The polarity where users work: `[decode]` in take.toml and in calibration files,
one-line errors for bad values, and downstream errors that name the real cause."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from processing.calibfile import read_decode, write_board
from processing.cli import main
from processing.core.calibfile import DecodeTable
from processing.errors import InputError
from processing.take import process_take, take_frames

sys.path.insert(0, str(Path(__file__).resolve().parent / "core"))
from polarity_scenes import render_scene, still_scene, true_calibration  # noqa: E402


@pytest.fixture(scope="module")
def inverted_take(tmp_path_factory):
    """An inverted recording of a short take, and its board's calibration file."""
    from processing.motions import reach
    from processing.simulate import LineInSettings, render_take

    base = tmp_path_factory.mktemp("pol")
    take = render_take(reach(3.0), settings=LineInSettings(invert=True))
    take.write(base / "src", "rec")
    write_board(base / "board.toml", true_calibration(take.board, take.settings), "truth")
    return base


def _folder(base: Path, tmp_path: Path, decode: str) -> Path:
    t = tmp_path / "take"
    t.mkdir()
    (t / "rec.wav").symlink_to(base / "src" / "rec.wav")
    (t / "take.toml").write_text(f'range = "{base / "board.toml"}"\nrig = "full_body"\n{decode}')
    return t


def test_take_folder_told_inverted_yes_processes(inverted_take, tmp_path):
    t = _folder(inverted_take, tmp_path, '[decode]\ninverted = "yes"\nsync_channel = "right"\n')
    res = process_take(t, progress=None)
    assert len(res.directions.time_s) > 100 and not res.frames.polarity_uncertain.any()
    # Told the wrong way round, the same take decodes otherwise: the setting is used.
    (t / "take.toml").write_text(f'range = "{inverted_take / "board.toml"}"\n[decode]\ninverted = "no"\n')
    wrong = take_frames(t)
    assert not np.allclose(wrong.values[:50], res.frames.values[:50], atol=1e-3)


def test_a_wrong_forced_polarity_leads_the_pose_calibrations_error(inverted_take, tmp_path, capsys):
    """The inverting recorder's take with [decode] inverted = "no": the pose calibration failed with
    'sensor 1 reads 2.2 g held still ... is it plugged in and working', not naming the setting."""
    t = _folder(inverted_take, tmp_path, '[decode]\ninverted = "no"\n')
    assert main(["process", "-q", str(t)]) == 2
    err = capsys.readouterr().err
    assert f'{t / "take.toml"}: [decode] inverted = "no" is set; told the wrong polarity' in err
    assert 'try "auto" (then: ' in err and err.count("\n") == 1


def test_take_folder_auto_decides_from_the_range_calibration(inverted_take, tmp_path):
    t = _folder(inverted_take, tmp_path, "")
    fr = take_frames(t)
    assert len(fr) and not fr.polarity_uncertain.any()


@pytest.mark.parametrize("table,key", [('inverted = "maybe"', "inverted"), ('sync_channel = 2', "sync_channel"),
                                       ('invert = "yes"', "invert")])
def test_bad_decode_values_give_one_line_naming_the_key(inverted_take, tmp_path, capsys, table, key):
    t = _folder(inverted_take, tmp_path, f"[decode]\n{table}\n")
    assert main(["process", "-q", str(t)]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "take.toml" in err[0] and key in err[0] and "Traceback" not in err[0]
    board = tmp_path / "bad_board.toml"
    board.write_text((inverted_take / "board.toml").read_text() + f"\n[decode]\n{table}\n")
    with pytest.raises(InputError, match=key):
        read_decode(board)


def test_calibration_files_remember_what_their_recording_showed(tmp_path):
    audio, _, board, s = render_scene(still_scene(6.0, seed=5), invert=True, seed=5)
    from processing.wav import write_wav
    write_wav(tmp_path / "r.wav", 48000, audio, "int16")
    cal = true_calibration(board, s)
    write_board(tmp_path / "b.toml", cal, "r.wav", DecodeTable(recorded_inverted=True))
    assert read_decode(tmp_path / "b.toml") == DecodeTable(recorded_inverted=True)


def test_downstream_errors_lead_with_an_uncertain_polarity(tmp_path, capsys):
    """A still board decoded without a calibration: `mocap orient` finds no poses,
    and says first that the polarity was a guess and which setting fixes it."""
    audio, _, board, s = render_scene(still_scene(6.0, still_sensors=range(5), seed=6), invert=True, seed=6)
    from processing.wav import write_wav
    write_wav(tmp_path / "r.wav", 48000, audio, "int16")
    assert main(["decode", "-q", str(tmp_path / "r.wav"), "-o", str(tmp_path / "r.csv")]) == 0
    from processing.capture import read_capture
    frames, meta = read_capture(tmp_path / "r.csv")
    assert frames.polarity_uncertain.all() and "uncertain" in meta["polarity"]
    write_board(tmp_path / "b.toml", true_calibration(board, s), "x")
    assert main(["orient", str(tmp_path / "r.csv"), "--range", str(tmp_path / "b.toml"),
                 "-o", str(tmp_path / "d.csv")]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "polarity" in err[0] and '[decode] inverted = "yes" or "no"' in err[0], err


def test_mocap_decode_takes_the_board_file_as_evidence(tmp_path, capsys):
    """A still board, inverted: uncertain alone, decided with `--range`, told with `--inverted`."""
    audio, _, board, s = render_scene(still_scene(5.0, still_sensors=range(5), seed=8), invert=True, seed=8)
    from processing.capture import read_capture
    from processing.wav import write_wav
    write_wav(tmp_path / "r.wav", 48000, audio, "int16")
    write_board(tmp_path / "b.toml", true_calibration(board, s), "x")
    out = str(tmp_path / "c.npz")
    assert main(["decode", str(tmp_path / "r.wav"), "-o", out]) == 0
    assert "uncertain" in capsys.readouterr().err and read_capture(out)[0].polarity_uncertain.all()
    assert main(["decode", "-q", str(tmp_path / "r.wav"), "-o", out, "--range", str(tmp_path / "b.toml")]) == 0
    fr, meta = read_capture(out)
    assert meta["decoder"]["inverted"] and meta["decoder"]["polarity_certain"] and not fr.polarity_uncertain.any()
    assert main(["decode", "-q", str(tmp_path / "r.wav"), "-o", out, "--inverted", "yes"]) == 0
    assert read_capture(out)[1]["polarity"] == "inverted (as told)"
