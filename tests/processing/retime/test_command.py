"""`mocap retime` end to end through the CLI, and its one-line errors."""
import json
from pathlib import Path

import numpy as np
import pytest

from processing.bvh import write_bvh
from processing.calibfile import write_board
from processing.capture import write_capture
from processing.cli import main
from processing.core.calibration import RangeCalibration
from processing.core.frames import Frames
from processing.motions import arm_wave
from processing.retime.keys import read_keys, write_keys

from retime_synth import make_case, with_still_tail


def _write_case(d, c):
    """keys.json, cap.npz (the hand's sensor is s3, the others lie still) and board.toml."""
    write_keys(d / "keys.json", c.anim)
    n = len(c.sensor_t)
    cal = RangeCalibration(offset=np.full(15, 0.02), gain=np.full(15, 0.18), method="ellipsoid", residual_g=0.001)
    f = np.zeros((n, 5, 3))
    f[:, :, 2] = 1.0
    f[:, 2] = c.sensor_f  # the sensor on the hand is s3
    write_capture(d / "cap.npz", Frames(np.arange(n), c.sensor_t, cal.to_values(f), np.ones(n, bool),
                                        np.zeros(n, bool), np.zeros(n, bool)))
    write_board(d / "board.toml", cal, "test")


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("retime")
    c = make_case()
    _write_case(d, c)
    write_bvh(d / "wave.bvh", arm_wave(3.0))
    return d, c


def test_keys_ending_with_the_motion_stay_there_when_the_actor_stands_on(tmp_path, capsys):
    """A capture recorded on 3 s after the acting (longer than --open): the keys were drawn
    across that still tail (the last key 2.7 s late); they stay on the motion."""
    c = with_still_tail(make_case(seed=2, a=(-0.15, 0.2, 0.0), scale=1.05), 3.0, seed=2)
    _write_case(tmp_path, c)
    assert cli(tmp_path) == 0
    moved = read_keys(tmp_path / "out.json").objects["hand"]["location_x"].times
    err = np.abs(moved - c.true_s) * 60
    assert np.median(err) < 1.5 and np.percentile(err, 95) < 6 and err[-1] < 12, (np.median(err), err[-5:])


def cli(d, *extra, keys="keys.json", obj="hand", out="out.json"):
    return main(["retime", str(d / keys), "--object", obj, "--capture", str(d / "cap.npz"),
                 "--calibration", str(d / "board.toml"), "--sensor", "s3", "-o", str(d / out), *extra])


def test_retimes_keys_and_writes_map_peaks_and_plot(files, capsys):
    d, c = files
    assert cli(d, "--plot", str(d / "p.png")) == 0
    moved = read_keys(d / "out.json").objects["hand"]["location_x"].times
    assert np.median(np.abs(moved - c.true_s)) * 60 < 1.5
    assert (d / "out.timemap.csv").exists() and (d / "p.png").stat().st_size > 10_000
    peaks = json.loads((d / "out.peaks.json").read_text())
    assert peaks["format"] == "linein-mocap-peaks" and peaks["sensor"] == "s3"
    assert "retime (dtw)" in capsys.readouterr().out


def test_edited_peaks_file_is_re_applied(files):
    d, c = files
    obj = [1.0, 2.5, 4.0]
    sen = list(np.interp(obj, c.key_s, c.true_s))
    (d / "edited.json").write_text(json.dumps({"format": "linein-mocap-peaks", "version": 1,
                                                "object_peaks_s": obj, "sensor_peaks_s": sen}))
    assert cli(d, "--method", "peaks", "--peaks", str(d / "edited.json"), out="p.json") == 0
    moved = read_keys(d / "p.json").objects["hand"]["location_x"]
    k = np.searchsorted(c.key_s, 2.5)
    assert moved.times[k] == pytest.approx(np.interp(2.5, c.key_s, c.true_s), abs=1e-3)


def test_bvh_in_bvh_out(files):
    d, _ = files
    # the arm wave is not what s3 performed: it still retimes, this checks the BVH path runs
    assert cli(d, "--unit-m", "0.01", keys="wave.bvh", obj="RightHand", out="wave_out.bvh") == 0
    assert (d / "wave_out.bvh").read_text().startswith("HIERARCHY")


@pytest.mark.parametrize("extra, kw, message", [
    (["--sensor", "s7"], {}, "sensor 's7' is not in"),
    ([], {"keys": "wave.bvh", "obj": "Tail", "out": "x.bvh"}, "no joint named 'Tail' in the BVH"),
    ([], {"obj": "foot"}, "no object named 'foot' in the keys"),
    (["--method", "peaks", "--threshold", "50"], {}, "no acceleration peak above the threshold 50 g"),
    (["--method", "peaks", "--threshold", "0.05", "--epsilon", "0"], {}, "cannot pair peaks: the keyed object has"),
    ([], {"out": "x.bvh"}, "a key file retimes to a .json output"),
])
def test_errors_are_one_line(files, capsys, extra, kw, message):
    d, _ = files
    assert cli(d, *extra, **kw) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_keys_outside_the_performance(files, capsys):
    d, _ = files
    (d / "shift.json").write_text(json.dumps({"format": "linein-mocap-peaks", "version": 1,
                                              "object_peaks_s": [3.0], "sensor_peaks_s": [0.5]}))
    assert cli(d, "--method", "peaks", "--peaks", str(d / "shift.json"), out="s.json") == 2
    assert "keys outside the performance" in capsys.readouterr().err


def test_capture_needs_calibration(files, capsys):
    d, _ = files
    assert main(["retime", str(d / "keys.json"), "--object", "hand", "--capture", str(d / "cap.npz"),
                 "--sensor", "s3", "-o", str(d / "o.json")]) == 2
    assert "--capture needs --calibration" in capsys.readouterr().err


BANDAI = Path(__file__).resolve().parents[3] / "../shared/data/bvh/bandai2_raise-up-both-hands_normal_001.bvh"


@pytest.mark.skipif(not BANDAI.exists(), reason="../shared/data/bvh not present")
def test_a_bvh_with_a_rounded_frame_time_retimes_to_a_performance_ending_on_its_last_frame(tmp_path, capsys):
    """Issue 14, point 7: `Frame Time: 0.0333333` (the Bandai files) once made the 60 Hz key
    grid stop a step before the last frame, so a map ending on the performance's last
    sample put that frame 16 ms outside and the retime was refused."""
    from scipy.interpolate import CubicSpline

    from processing.bvh import read_bvh

    m = read_bvh(BANDAI)
    assert m.frame_time == 0.0333333
    hand = m.world_transforms()[0][:, m.index("Hand_R")] * 0.01
    ts = 5.588 + np.arange(int(m.duration_s * 59.3) + 1) / 59.3  # the action fills the performance
    f = CubicSpline(m.times, hand, axis=0)(ts - ts[0], 2) / 9.80665 + [0.0, 1.0, 0.0]
    n = len(ts)
    cal = RangeCalibration(offset=np.full(15, 0.02), gain=np.full(15, 0.18), method="ellipsoid", residual_g=0.001)
    f5 = np.zeros((n, 5, 3))
    f5[:, :, 2] = 1.0
    f5[:, 2] = np.clip(f, -2, 2)
    write_capture(tmp_path / "cap.npz", Frames(np.arange(n), ts, cal.to_values(f5), np.ones(n, bool),
                                               np.zeros(n, bool), np.zeros(n, bool)))
    write_board(tmp_path / "board.toml", cal, "test")
    assert main(["retime", str(BANDAI), "--object", "Hand_R", "--capture", str(tmp_path / "cap.npz"),
                 "--calibration", str(tmp_path / "board.toml"), "--sensor", "s3", "--open", "0",
                 "-o", str(tmp_path / "out.bvh")]) == 0, capsys.readouterr().err
    out = read_bvh(tmp_path / "out.bvh")
    # the same timing: the output spans about as many frames (the still start is not timed)
    assert m.n_frames - 3 <= out.n_frames <= m.n_frames
