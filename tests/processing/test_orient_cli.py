"""mocap calibrate-range / orient / plot end to end on synthetic captures, and bad input."""
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from processing.capture import write_capture
from processing.cli import main
from processing.core.orientation import elevation_deg
from processing.directions import read_directions

sys.path.insert(0, str(Path(__file__).resolve().parent))
import orient_synth as synth  # noqa: E402

DATA = Path(__file__).resolve().parents[2] / "../shared/data/takes"


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("orient")
    o, g = synth.board()
    write_capture(d / "range.npz", synth.range_recording(o, g))
    write_capture(d / "norange.npz", synth.range_recording(o, g, skip="-x"))
    tk, truth = synth.take(o, g, synth.mountings())
    write_capture(d / "take.npz", tk)
    moving = tk[tk.time_s > 5.2]
    write_capture(d / "moving.npz", moving)
    np.save(d / "truth.npy", truth)
    return d, tk, truth


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_calibrate_orient_plot(files, capsys):
    d, tk, truth = files
    code, out, err = run(capsys, "calibrate-range", d / "range.npz", "-o", d / "board.toml")
    assert code == 0 and "ellipsoid" in out
    code, out, err = run(capsys, "orient", d / "take.npz", "--range", d / "board.toml", "-o", d / "dir.csv",
                         "--smooth", "7,3")
    assert code == 0, err
    dd = read_directions(d / "dir.csv")
    assert dd.meta["method"] == "pitch-roll" and dd.meta["smoothing"] == [7, 3]
    err_deg = elevation_deg(dd.direction) - elevation_deg(truth[dd.seq])
    motion, still = dd.time_s > 6, (dd.time_s > 0.6) & (dd.time_s < 1.7)
    assert np.sqrt(np.mean(err_deg[motion] ** 2)) < 0.3 and np.abs(err_deg[still]).max() < 0.1
    assert (d / "dir.session.toml").exists()
    np.testing.assert_allclose(np.linalg.norm(dd.quat, axis=-1), 1, atol=1e-5)
    # the session it wrote reproduces the result without the poses
    code, *_ = run(capsys, "orient", d / "take.npz", "--range", d / "board.toml", "-o", d / "dir2.csv",
                   "--session", d / "dir.session.toml", "--smooth", "7,3")
    assert code == 0
    np.testing.assert_allclose(read_directions(d / "dir2.csv").direction, dd.direction, atol=2e-6)
    code, out, _ = run(capsys, "plot", d / "dir.csv", "-o", d / "plots")
    assert code == 0 and (d / "plots" / "elevation.png").stat().st_size > 10_000
    code, out, _ = run(capsys, "plot", d / "range.npz", "-o", d / "plots")
    assert code == 0 and (d / "plots" / "coverage.png").stat().st_size > 10_000


def test_given_poses_and_paper_method(files, capsys):
    d, tk, truth = files
    run(capsys, "calibrate-range", d / "range.npz", "-o", d / "board.toml")
    code, _, err = run(capsys, "orient", d / "take.npz", "--range", d / "board.toml", "-o", d / "p.csv",
                       "--pose-a", "0.6:1.7", "--pose-b", "3.3:4.7", "--method", "paper", "--pose-method", "two")
    assert code == 0, err
    dd = read_directions(d / "p.csv")
    err_deg = elevation_deg(dd.direction) - elevation_deg(truth[dd.seq])
    assert np.sqrt(np.mean(err_deg[dd.time_s > 6] ** 2)) < 0.3


@pytest.mark.parametrize("argv, message", [
    (["calibrate-range", "{d}/norange.npz", "-o", "{d}/x.toml"],
     "sensor 1 axis x was never held still pointing down in the range recording"),
    (["orient", "{d}/moving.npz", "--range", "{d}/board.toml", "-o", "{d}/x.csv"],
     "no still interval in the take"),
    (["orient", "{d}/take.npz", "--range", "{d}/bad.toml", "-o", "{d}/x.csv"],
     "bad.toml: not a valid TOML calibration file"),
    (["orient", "{d}/four.csv", "--range", "{d}/board.toml", "-o", "{d}/x.csv"],
     "not a 5-sensor capture"),
    (["orient", "{d}/take.npz", "--range", "{d}/board.toml", "-o", "{d}/x.csv", "--pose-a", "5.5:7",
      "--pose-b", "3.3:4.7"], "pose A 5.5:7 s is not still: sensor"),
    (["orient", "{d}/take.npz", "--range", "{d}/board.toml", "-o", "{d}/x.csv", "--pose-a", "0.6:1.7",
      "--pose-b", "0.7:1.6"], "poses A and B read 0 deg apart"),
    (["orient", "{d}/take.npz", "--range", "{d}/board.toml", "-o", "{d}/x.csv", "--smooth", "4"],
     "--smooth expects WIDTH,ORDER"),
    (["plot", "{d}/empty", "-o", "{d}/plots"], "no WAV segments in the take folder"),
])
def test_bad_input_is_one_line_and_nonzero(files, capsys, argv, message):
    d, tk, _ = files
    run(capsys, "calibrate-range", d / "range.npz", "-o", d / "board.toml")
    (d / "bad.toml").write_text("offset = [1, 2\n")
    cols = ["seq", "time_s"] + [f"s{s}_{a}" for s in range(1, 5) for a in "xyz"]
    (d / "four.csv").write_text(",".join(cols) + "\n" + ",".join(["0"] * len(cols)) + "\n")
    (d / "empty").mkdir(exist_ok=True)
    code, out, err = run(capsys, *[a.format(d=d) for a in argv])
    assert code != 0
    assert message in err and err.count("\n") == 1, err


def test_plot_of_a_take_folder_calls_plot_take(files, capsys, monkeypatch, tmp_path):
    import types
    calls = []
    fake = types.ModuleType("processing.take")
    fake.plot_take = lambda path, out: calls.append((path, out)) or [str(out) + "/take.png"]
    monkeypatch.setitem(sys.modules, "processing.take", fake)
    code, out, _ = run(capsys, "plot", tmp_path, "-o", tmp_path / "p")
    assert code == 0 and calls == [(str(tmp_path), str(tmp_path / "p"))] and "take.png" in out


def test_wav_inputs_are_decoded(tmp_path, capsys):
    """A WAV goes through the decoder: a file of silence is refused in one line."""
    from processing.wav import write_wav
    write_wav(tmp_path / "silence.wav", 48000, np.zeros((48000, 2)))
    code, _, err = run(capsys, "calibrate-range", tmp_path / "silence.wav", "-o", tmp_path / "b.toml")
    assert code != 0 and err.count("\n") == 1 and "silence.wav" in err


@pytest.mark.skipif(not (DATA / "board7_range.wav").exists(), reason="../shared/data absent")
def test_board7_range_calibration_within_0_2_percent(tmp_path, capsys):
    code, *_ = run(capsys, "calibrate-range", DATA / "board7_range.wav", "-o", tmp_path / "b.toml")
    assert code == 0
    from processing.calibfile import read_range
    cal, _ = read_range(tmp_path / "b.toml")
    tr = json.loads((DATA / "board7_range.truth.json").read_text())
    gain = np.array(tr["sens_v_per_g"]) * tr["gain_fs_per_v"]
    offset = (np.array(tr["zero_v"]) - tr["ref_v"]) * tr["gain_fs_per_v"]
    assert np.abs(cal.gain / gain - 1).max() < 0.002
    assert np.abs((cal.offset - offset) / gain).max() < 0.002


def test_directions_say_how_many_frames_had_an_assumed_polarity():
    """The capture's polarity_uncertain flag has no column in directions.csv: its count is in
    the metadata, so a file made from frames decoded on an assumed polarity says so."""
    from processing.core.calibration import RangeCalibration
    from processing.orient import OrientSettings, orient_take

    offset, gain = synth.board()
    fr, _ = synth.take(offset, gain, np.tile(np.eye(3), (5, 1, 1)), motion_s=1.0)
    cal = RangeCalibration(offset, gain, "truth")
    eye = np.tile(np.eye(3), (5, 1, 1))
    d, _ = orient_take(fr, cal, OrientSettings(), mountings=eye)
    assert "polarity_uncertain_frames" not in d.meta
    fr.polarity_uncertain[:30] = True
    d, _ = orient_take(fr, cal, OrientSettings(), mountings=eye)
    assert d.meta["polarity_uncertain_frames"] == 30
