"""`mocap take-init` as a new user meets it: a failed run leaves nothing behind (so the corrected
re-run is not refused by its leftovers), recordings already in the take folder are fine, and
errors name the user's files, not copies taken away again."""
from __future__ import annotations

import wave

import pytest

from processing.cli import main


def _wav(path, seconds=0.5, truncate_to=None):
    with wave.open(str(path), "wb") as w:
        w.setnchannels(2)
        w.setsampwidth(2)
        w.setframerate(48000)
        w.writeframes(b"\x01\x00" * 2 * int(48000 * seconds))
    if truncate_to is not None:
        path.write_bytes(path.read_bytes()[:truncate_to])
    return path


def write_board(p):
    import numpy as np

    from processing.calibfile import write_board as write
    from processing.core.calibration import RangeCalibration
    write(p, RangeCalibration(offset=np.zeros(15), gain=np.full(15, 0.1), method="ellipsoid"), "range.wav")
    return p


@pytest.fixture
def board(tmp_path):
    return write_board(tmp_path / "board.toml")  # take-init reads it


def test_what_is_not_a_wav_or_not_a_calibration_is_refused_before_copying(tmp_path, board, capsys):
    """The range recording given for its board file was accepted (mocap process then said 'not a
    TOML calibration file'); a JSON file given as a recording was copied as its own sidecar and
    refused as 'another file of that name is in the take folder already'."""
    rec = _wav(tmp_path / "rec.wav")
    take = tmp_path / "take1"
    assert main(["take-init", str(take), str(rec), "--range", str(rec)]) == 2
    assert f"{rec}: not a TOML calibration file" in _error(capsys) and not take.exists()
    note = tmp_path / "rec.truth.json"
    note.write_text("{}")
    assert main(["take-init", str(take), str(note), "--range", str(board)]) == 2
    assert f"{note}: not a WAV file" in _error(capsys) and not take.exists()
    assert main(["take-init", str(take), str(rec), "--range", str(board), "--session", str(board)]) == 2
    assert "expected 'linein-mocap session'" in _error(capsys) and not take.exists()
    assert main(["take-init", str(take), str(rec), "--range", str(board)]) == 0


def _error(capsys) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    return err


@pytest.mark.parametrize("link", [False, True])
def test_a_failed_take_init_leaves_nothing_and_the_corrected_rerun_works(tmp_path, board, capsys, link):
    rec = _wav(tmp_path / "rec.wav", truncate_to=30)  # its header cut (data cut short is read: below)
    take = tmp_path / "take1"
    flag = ["--link"] if link else []
    assert main(["take-init", str(take), str(rec), "--range", str(board), *flag]) != 0
    err = _error(capsys)
    assert f"{rec}: truncated WAV header" in err  # the user's file, not take1/rec.wav
    assert not take.exists()
    _wav(rec)  # the recording fixed (a full copy from the recorder)
    assert main(["take-init", str(take), str(rec), "--range", str(board), *flag]) == 0
    assert (take / "take.toml").exists() and (take / "rec.wav").exists()


def test_a_failed_take_init_in_an_existing_folder_keeps_what_was_there(tmp_path, board, capsys):
    take = tmp_path / "take1"
    take.mkdir()
    (take / "notes.txt").write_text("mine")
    bad = _wav(tmp_path / "rec.wav", truncate_to=30)
    assert main(["take-init", str(take), str(bad), "--range", str(board)]) != 0
    _error(capsys)
    assert sorted(p.name for p in take.iterdir()) == ["notes.txt"]


def test_recordings_already_in_the_take_folder_are_used_in_place(tmp_path, board, capsys):
    take = tmp_path / "take1"
    take.mkdir()
    rec = _wav(take / "rec-0001.wav")
    assert main(["take-init", str(take), str(rec), "--range", str(board)]) == 0, capsys.readouterr().err
    assert rec.exists() and (take / "take.toml").exists()


def test_another_file_of_the_same_name_in_the_take_folder_is_refused_untouched(tmp_path, board, capsys):
    take = tmp_path / "take1"
    take.mkdir()
    (take / "rec.wav").write_text("something else")
    rec = _wav(tmp_path / "rec.wav")
    assert main(["take-init", str(take), str(rec), "--range", str(board)]) != 0
    assert "another file of that name" in _error(capsys)
    assert (take / "rec.wav").read_text() == "something else" and not (take / "take.toml").exists()


def test_a_linked_recording_that_moved_is_named_as_such(tmp_path, board, capsys):
    """It was 'take1/rec.wav: segment listed in take.toml is missing', though the take's link is there."""
    from processing.errors import InputError
    from processing.take import load_take
    rec = _wav(tmp_path / "rec.wav")
    take = tmp_path / "take1"
    assert main(["take-init", str(take), str(rec), "--range", str(board), "--link"]) == 0
    rec.rename(tmp_path / "moved.wav")
    with pytest.raises(InputError, match=rf"take1/rec.wav: a link to {rec}, which is not there any more"):
        load_take(take)


def test_a_recording_cut_short_is_taken_with_one_warning(tmp_path, board, capsys):
    """A recorder that lost power mid-take: what was recorded is the take (decoded as far as it
    goes), said once, naming the file and both counts."""
    rec = _wav(tmp_path / "rec.wav", truncate_to=44 + 4 * 20000 + 3)  # 20000 frames and a cut one
    take = tmp_path / "take1"
    assert main(["take-init", str(take), str(rec), "--range", str(board)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"warning: {rec}: truncated WAV data (header claims 24000 frames, file holds 20000); "
                   "reading the 20000 whole frames there"]
    assert (take / "take.toml").exists() and (take / "rec.wav").exists()
