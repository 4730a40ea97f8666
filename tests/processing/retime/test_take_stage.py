"""The take workflow's retime stage (`[retime] slow` in take.toml, processing/retime/take_stage.py)
and the two-takes command, as a new user meets them: what `mocap process` says and refuses."""
from __future__ import annotations

import shutil
from dataclasses import replace

import numpy as np
import pytest

from processing.cli import main
from processing.motions import builtin


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """A small arm-wave pair (slow 2x-4x, idle before and after the natural pass)."""
    from processing.simulate.pairs import PairSpec, write_pair
    d = tmp_path_factory.mktemp("stage_pair")
    spec = PairSpec(slow_min=2.0, slow_max=4.0, pause_s=0.0, idle_before_s=1.5, idle_after_s=1.0)
    return write_pair(d, builtin("arm-wave"), spec=spec, seed=11, board_seed=9, source="arm-wave")


def _natural_naming(pair, tmp_path, slow=None):
    nat = tmp_path / "natural"
    shutil.copytree(pair["natural"], nat, ignore=shutil.ignore_patterns(".cache", "out"))
    shutil.copy(pair["range"], tmp_path / pair["range"].name)
    with open(nat / "take.toml", "a") as f:
        f.write(f'\n[retime]\nslow = "{(slow or pair["slow"]).resolve()}"\n')
    return nat


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    return err


def test_a_warp_outside_the_retimed_span_acts_on_the_take_only_and_is_said(pair, tmp_path, capsys):
    """The retimed animation covers the natural take's acted part; a constraint in its idle or poses
    is valid for out/take.bvh and must not stop the take (it did: 'outside the take')."""
    nat = _natural_naming(pair, tmp_path)
    assert main(["warp", str(nat), "--bone", "forearm_r", "--at", "1.0", "--dir", "0,0,1", "--radius", "0.3"]) == 0
    capsys.readouterr()
    assert main(["process", "-q", str(nat)]) == 0
    err = capsys.readouterr().err
    assert "warp constraint 1" in err and "outside the retimed animation" in err and "out/take.bvh only" in err
    from processing.bvh import bvh_to_world, read_bvh
    m = read_bvh(nat / "out" / "take.bvh")
    p, _ = m.world_transforms()
    d = bvh_to_world(p[:, m.index("hand_r")] - p[:, m.index("forearm_r")])
    t0 = float(np.loadtxt(nat / "out" / "positions.csv", delimiter=",", skiprows=1, max_rows=1)[0])
    k = int(round((1.0 - t0) * 30))
    assert d[k] / np.linalg.norm(d[k]) == pytest.approx([0, 0, 1], abs=1e-6)  # take.bvh meets it
    assert (nat / "out" / "retimed.bvh").exists()


def test_the_slow_takes_own_edits_are_said_not_to_reach_the_retimed_animation(pair, tmp_path, capsys):
    """A heading key in the slow take's edits.toml left out/retimed.bvh byte for byte as it was,
    without a word (the retimed animation takes the natural take's edits)."""
    slow = tmp_path / "slow"
    shutil.copytree(pair["slow"], slow, ignore=shutil.ignore_patterns(".cache", "out"))
    nat = _natural_naming(pair, tmp_path, slow=slow)
    assert main(["process", "-q", str(nat)]) == 0
    assert "edits.toml" not in capsys.readouterr().err
    assert main(["heading", str(slow), "--bone", "upper_arm_r", "--key", "0:0", "--key", "9:-60"]) == 0
    capsys.readouterr()
    assert main(["process", "-q", str(nat)]) == 0
    err = capsys.readouterr().err
    assert f"{slow / 'edits.toml'}: its heading keys and warp constraints act on the slow take's own" in err
    assert f"give them in {nat / 'edits.toml'}" in err


def test_taking_the_slow_pass_out_of_take_toml_removes_the_retimed_animation(pair, tmp_path, capsys):
    """out/retimed.bvh stayed after [retime] slow was taken out, never again following the take's
    edits (TAKE.md: it is posed anew on every run, so never stale)."""
    nat = _natural_naming(pair, tmp_path)
    assert main(["process", "-q", str(nat)]) == 0
    assert (nat / "out" / "retimed.bvh").exists()
    text = (nat / "take.toml").read_text()
    (nat / "take.toml").write_text(text[:text.index("[retime]")])
    capsys.readouterr()
    assert main(["process", "-q", str(nat)]) == 0
    assert f"{nat / 'out' / 'retimed.bvh'}: removed, with the take's [retime] slow" in capsys.readouterr().err
    assert not (nat / "out" / "retimed.bvh").exists() and (nat / "out" / "take.bvh").exists()


def test_low_confidence_is_said_with_quiet_and_when_cached(pair, tmp_path, capsys, monkeypatch):
    from processing.retime import takes

    real = takes.align_twopass
    monkeypatch.setattr(takes, "align_twopass", lambda *a, **k: replace(
        real(*a, **k), low_confidence=True, doubt="a doubt made up for the test"))
    nat = _natural_naming(pair, tmp_path)
    for _ in range(2):  # computed, then cached
        assert main(["process", "-q", str(nat)]) == 0
        err = capsys.readouterr().err
        assert "LOW CONFIDENCE" in err and "a doubt made up for the test" in err
    assert (nat / "out" / "retimed.timemap.csv").read_text().startswith("# LOW CONFIDENCE")


def test_slow_and_natural_swapped_are_written_and_marked_with_the_cause(pair, tmp_path, capsys):
    """A slow take that acts its motion faster than the natural one: the takes the wrong way round,
    or of different motions (issue 12: such a result is still written, marked). It was matched
    without a word (r2 0.98 on this pair)."""
    rc = main(["retime", str(pair["natural"]), "--take", str(pair["slow"]), "-o", str(tmp_path / "x.bvh")])
    out = capsys.readouterr().out
    assert rc == 0 and (tmp_path / "x.bvh").exists()
    assert "LOW CONFIDENCE" in out and "wrong way round" in out and "the slow pass should be the slower one" in out
    assert (tmp_path / "x.timemap.csv").read_text().startswith("# LOW CONFIDENCE")
    slow = tmp_path / "slow"  # the slow take naming the natural one as its slow pass
    shutil.copytree(pair["slow"], slow, ignore=shutil.ignore_patterns(".cache", "out"))
    shutil.copy(pair["range"], tmp_path / pair["range"].name)
    with open(slow / "take.toml", "a") as f:
        f.write(f'\n[retime]\nslow = "{pair["natural"].resolve()}"\n')
    assert main(["process", "-q", str(slow)]) == 0
    err = capsys.readouterr().err
    assert "LOW CONFIDENCE" in err and "wrong way round" in err


def test_an_edit_reposes_the_retimed_animation_without_matching_again(pair, tmp_path):
    """edits.toml never enters the match: a warp constraint re-runs the export (which writes
    out/retimed.bvh again, meeting it) and loads the match from the cache."""
    from processing.bvh import bvh_to_world, read_bvh
    from processing.take import process_take
    nat = _natural_naming(pair, tmp_path)
    first = process_take(nat, progress=None)
    assert "retime" in first.ran
    t0 = float(first.retimed_pose.times_s[0])
    at = t0 + 1.0  # inside the retimed animation
    assert main(["warp", str(nat), "--bone", "forearm_r", "--at", f"{at}", "--dir", "1,0,0", "--radius", "0.4"]) == 0
    again = process_take(nat, progress=None)
    assert "retime" in again.cached and "retime" not in again.ran and "export" in again.ran
    m = read_bvh(nat / "out" / "retimed.bvh")
    p, _ = m.world_transforms()
    d = bvh_to_world(p[:, m.index("hand_r")] - p[:, m.index("forearm_r")])
    k = int(round((at - t0) * 30))
    assert d[k] / np.linalg.norm(d[k]) == pytest.approx([1, 0, 0], abs=1e-6)


def test_an_edit_made_while_the_retime_stage_did_not_run_reaches_the_retimed_animation(pair, tmp_path):
    """The export ran in a run that stopped short of the retime stage (here: [retime] taken out for
    it); the next run, with the match cached, still writes out/retimed.bvh with the edit (it was
    served stale: it was written only when the export or the match ran in the same run)."""
    from processing.bvh import bvh_to_world, read_bvh
    from processing.take import process_take
    nat = _natural_naming(pair, tmp_path)
    first = process_take(nat, progress=None)
    t0 = float(first.retimed_pose.times_s[0])
    at = t0 + 1.0
    toml = (nat / "take.toml").read_text()
    (nat / "take.toml").write_text(toml[:toml.index("[retime]")])
    assert main(["warp", str(nat), "--bone", "forearm_r", "--at", f"{at}", "--dir", "1,0,0", "--radius", "0.4"]) == 0
    assert "export" in process_take(nat, progress=None).ran  # the edit exported, no retime stage
    (nat / "take.toml").write_text(toml)
    again = process_take(nat, progress=None)
    assert "retime" in again.cached and "export" not in again.ran
    m = read_bvh(nat / "out" / "retimed.bvh")
    p, _ = m.world_transforms()
    d = bvh_to_world(p[:, m.index("hand_r")] - p[:, m.index("forearm_r")])
    k = int(round((at - t0) * 30))
    assert d[k] / np.linalg.norm(d[k]) == pytest.approx([1, 0, 0], abs=1e-6)


def test_a_take_with_nothing_after_pose_b_is_named_in_one_line(pair, tmp_path, capsys):
    """Which of the two takes holds nothing acted (the message did not say)."""
    import wave
    cut = tmp_path / "cut"
    cut.mkdir()
    with wave.open(str(pair["natural"] / "natural.wav")) as w:
        params, frames = w.getparams(), w.readframes(int(5.2 * w.getframerate()))  # ends after pose B
    with wave.open(str(cut / "cut.wav"), "wb") as o:
        o.setparams(params)
        o.writeframes(frames)
    shutil.copy(pair["range"], tmp_path / pair["range"].name)
    (cut / "take.toml").write_text(f'range = "../{pair["range"].name}"\n')
    rc = main(["retime", str(pair["slow"]), "--take", str(cut), "-o", str(tmp_path / "x.bvh")])
    err = _one_line_error(capsys)
    assert rc != 0 and f"take {cut}" in err and "after pose B" in err


def test_the_printed_line_names_the_plot_it_wrote(pair, tmp_path, capsys):
    rc = main(["retime", str(pair["slow"]), "--take", str(pair["natural"]), "-o", str(tmp_path / "x.bvh"),
               "--plot", str(tmp_path / "match")])
    out = capsys.readouterr().out
    assert rc == 0 and f"plot {tmp_path / 'match.png'}" in out and (tmp_path / "match.png").exists()


def test_take_info_of_a_natural_take_with_its_slow_pass_gives_the_retimed_animation(pair, tmp_path):
    """The Blender add-on imports what `mocap take-info` names: for a natural take naming its
    slow pass that is out/retimed.bvh, the take's animation, with its own clock and the sensor
    curves on its frames (it named out/take.bvh, the direct capture, and the two-pass result
    could not be imported)."""
    import json

    from processing.bvh import read_bvh
    from processing.take import process_take
    nat = _natural_naming(pair, tmp_path)
    assert main(["take-info", str(nat), "-o", str(tmp_path / "info.json")]) == 0
    info = json.loads((tmp_path / "info.json").read_text())
    res = process_take(nat, progress=None)
    assert info["animation"] == "retimed" and info["bvh"] == str((nat / "out" / "retimed.bvh").resolve())
    assert info["bvh_t0_s"] == pytest.approx(float(res.retimed_pose.times_s[0]))
    assert info["bvh_t0_s"] > float(res.pose.times_s[0]) + 1.0  # not take.bvh's clock
    n = read_bvh(nat / "out" / "retimed.bvh").n_frames
    assert info["frames"] == n and all(len(s["elevation_deg"]) == n for s in info["sensors"])
    # a take without a slow pass: its own BVH, as before
    plain = tmp_path / "plain"
    shutil.copytree(pair["natural"], plain, ignore=shutil.ignore_patterns(".cache", "out"))
    assert main(["take-info", str(plain), "-o", str(tmp_path / "plain.json")]) == 0
    assert json.loads((tmp_path / "plain.json").read_text())["animation"] == "take"
