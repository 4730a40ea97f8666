"""Where peaks are kept (issue 17, point 6): decided in processing/retime, tested without argparse."""
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from processing.errors import MocapError
from processing.retime.peaks import PeakSettings
from processing.retime.peakstore import PeakStore, choose_peaks, peak_store
from processing.retime.pipeline import RetimeSettings, make_curves


@pytest.mark.parametrize("take, peaks, used, where, in_edits, readable", [
    ("T", None, True, "T/edits.toml", True, True),         # a take whose peaks are used: its edits
    ("T", None, False, "out.peaks.json", False, False),    # only offered for editing: beside the output
    ("T", "p.json", True, "p.json", False, True),          # --peaks always wins
    (None, None, True, "out.peaks.json", False, False),    # a capture: beside the output, never read
    (None, "p.json", False, "p.json", False, True),
])
def test_where_the_peaks_live(take, peaks, used, where, in_edits, readable):
    s = peak_store("out.json", take, peaks, used)
    assert s == PeakStore(Path(where), in_edits, readable)


@pytest.fixture(scope="module")
def curves(case):
    r = 60.0
    s0, s1 = case.anim.span("hand")
    grid = s0 + np.arange(int((s1 - s0) * r) + 1) / r
    return make_curves(case.anim.position("hand", grid), s0, 1.0, case.anim.up_vector,
                       case.sensor_t, case.sensor_f, r, 0.2)


def test_detected_once_into_a_takes_edits_then_read_back(tmp_path, curves):
    (tmp_path / "edits.toml").write_text('[notes]\nby = "me"\n')
    store = peak_store(tmp_path / "out.json", tmp_path, None, True)
    settings = RetimeSettings(method="peaks")
    first = choose_peaks(store, curves, settings, "hand", "s3")
    assert first.wrote and first.given is not None and first.detected is not None
    edits = tomllib.loads((tmp_path / "edits.toml").read_text())
    assert edits["notes"] == {"by": "me"}  # the take's other edits are kept
    assert edits["retime"]["object"] == "hand" and len(edits["retime"]["object_peaks_s"]) == len(first.given[0])
    again = choose_peaks(store, curves, settings, "hand", "s3")
    assert not again.wrote and again.detected is None
    assert np.allclose(again.given[0], first.given[0], atol=1e-4)


def test_dtw_without_anchors_writes_peaks_for_editing_but_does_not_use_them(tmp_path, curves):
    store = peak_store(tmp_path / "out.json")
    chosen = choose_peaks(store, curves, RetimeSettings(), "hand", "s3")
    assert chosen.wrote and chosen.given is None
    assert json.loads((tmp_path / "out.peaks.json").read_text())["format"] == "linein-mocap-peaks"


def test_a_failed_detection_is_an_error_only_when_the_peaks_are_used(tmp_path, curves):
    high = PeakSettings(threshold_g=50.0)
    store = peak_store(tmp_path / "out.json")
    chosen = choose_peaks(store, curves, RetimeSettings(peaks=high), "hand", "s3")
    assert chosen == type(chosen)(None, None, False) and not (tmp_path / "out.peaks.json").exists()
    with pytest.raises(MocapError, match="no acceleration peak above the threshold 50 g"):
        choose_peaks(store, curves, RetimeSettings(method="peaks", peaks=high), "hand", "s3")


def test_an_edited_peaks_file_is_used_instead_of_detection(tmp_path, curves):
    (tmp_path / "p.json").write_text(json.dumps({"format": "linein-mocap-peaks", "version": 1,
                                                 "object_peaks_s": [2.0, 1.0], "sensor_peaks_s": [1.5, 2.4]}))
    store = peak_store(tmp_path / "out.json", None, tmp_path / "p.json", True)
    chosen = choose_peaks(store, curves, RetimeSettings(method="peaks"), "hand", "s3")
    assert not chosen.wrote and np.array_equal(chosen.given[0], [1.0, 2.0])
