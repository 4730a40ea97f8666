"""Holes in a take (processing/gaps.py): said by `mocap process`, not bridged unseen."""
from __future__ import annotations

import shutil

import numpy as np

from processing.cli import main
from processing.core.frames import Frames
from processing.gaps import GAP_NOTE_S, gap_notes, gaps
from processing.wav import read_wav, write_wav
from test_take import rendered  # noqa: F401  (module fixture: a range, its board, a slow take)

RATE = 60.0


def _frames(n=600, lost=(), unlocked=(), clipped=()):
    """n cycles at 60 Hz; `lost`: cycle numbers missing from the recording."""
    seq = np.array([k for k in range(n) if k not in set(lost)], np.int64)
    m = len(seq)
    flag = lambda ks: np.isin(seq, list(ks))  # noqa: E731
    return Frames(seq, seq / RATE, np.zeros((m, 15)), ~flag(unlocked), flag(clipped), np.zeros(m, bool))


def test_a_stretch_of_lost_cycles_is_one_hole_named_by_its_cause():
    (g,) = gaps(_frames(lost=range(200, 320)))
    assert g.lost == 120 and g.unlocked == g.clipped == 0
    assert abs(g.start_s - 199 / RATE) < 1e-9 and abs(g.duration_s - 121 / RATE) < 1e-9
    assert "jack or cable" in g.cause()
    (note,) = gap_notes(_frames(lost=range(200, 320)), "T")
    assert note.startswith("T: no usable frames for 2.02 s from 3.32 s (120 cycles lost")
    assert "\n" not in note


def test_sync_lost_and_clipping_are_told_apart_and_short_holes_are_not_said():
    (g,) = gaps(_frames(unlocked=range(100, 140)))
    assert g.unlocked == 40 and "without sync" in g.cause()
    (g,) = gaps(_frames(clipped=range(100, 130)))
    assert g.clipped == 30 and "capture gain" in g.cause()
    short = int(GAP_NOTE_S * RATE) - 2  # a clipped heel strike: bridged by the smoothing, as before
    assert gaps(_frames(clipped=range(100, 100 + short))) == []
    assert gaps(_frames()) == []


def test_many_holes_are_counted_after_the_first_ones():
    lost = [k for a in range(50, 550, 50) for k in range(a, a + 20)]
    notes = gap_notes(_frames(lost=lost), "T")
    assert len(notes) == 4 and notes[-1].startswith("T: and 7 more holes of")


def test_mocap_process_says_where_the_jack_was_pulled(rendered, tmp_path, capsys):  # noqa: F811
    rate, x = read_wav(rendered / "src" / "rec.wav")
    a = int(len(x) * 0.7)
    x[a:a + rate] = 0.0  # one second of nothing, late in the motion
    t = tmp_path / "take"
    t.mkdir()
    write_wav(t / "rec.wav", rate, x)
    shutil.copy(rendered / "board.toml", tmp_path / "board.toml")
    (t / "take.toml").write_text('range = "../board.toml"\nrig = "full_body"\n')
    assert main(["process", "-q", str(t)]) == 0
    err = [ln for ln in capsys.readouterr().err.splitlines() if "no usable frames" in ln]
    assert len(err) == 1
    start = float(err[0].split(" from ")[1].split(" s")[0])
    assert abs(start - a / rate) < 0.05 and "cycles lost" in err[0] and "bridged" in err[0]
    # the intact take says nothing of the kind
    (t / "rec.wav").unlink()
    (t / "rec.wav").symlink_to(rendered / "src" / "rec.wav")
    assert main(["process", "-q", str(t)]) == 0
    assert "no usable frames" not in capsys.readouterr().err
