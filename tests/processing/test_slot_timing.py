"""When in its cycle a board samples each input, measured from its range recording
(processing/slot_timing.py), and used for the readings' sample times (retime/readings.py)."""
from __future__ import annotations

import numpy as np
import pytest

from processing.retime.readings import channel_times
from processing.simulate.scenes import RangeSchedule

SHORT = RangeSchedule(hold_s=0.8, move_s=0.6)


@pytest.mark.parametrize("sample_at, fs, cycle_hz, expected", [
    ("slot", 48000, 60.0, 1.0), ("cycle", 44100, 55.0, 0.0), ("slot", 96000, 66.0, 1.0)])
def test_a_range_recording_tells_how_the_board_samples(tmp_path, sample_at, fs, cycle_hz, expected):
    from processing.cli import main
    from processing.calibfile import read_range
    from processing.simulate import render_range
    from processing.simulate.settings import LineInSettings
    seed = int(cycle_hz)
    render_range(seed, LineInSettings(seed=seed, fs=fs, cycle_hz=cycle_hz, sample_at=sample_at),
                 SHORT).write(tmp_path, "range")
    assert main(["calibrate-range", str(tmp_path / "range.wav"), "-o", str(tmp_path / "b.toml")]) == 0
    assert read_range(tmp_path / "b.toml")[0].slot_timing == expected


def test_sensors_that_do_not_turn_together_leave_it_unmeasured():
    from processing.slot_timing import measure
    rng = np.random.default_rng(4)
    t = np.arange(600) / 60.0
    f = rng.normal(size=(600, 5, 3))  # five unrelated tumbles
    assert measure(t, f) is None


def test_the_readings_sample_times_follow_the_slot_timing():
    t = np.arange(5) / 60.0
    assert np.array_equal(channel_times(t, 0.0), np.repeat(t[:, None], 15, axis=1))
    late = channel_times(t, 1.0) - t[:, None]  # input i in slot i, after its transient
    assert np.allclose(late[0], (np.arange(15) + 0.625) / 16 / 60.0)
