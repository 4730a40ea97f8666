"""`mocap retime`'s three paths (a slow take, a keyed BVH on every sensor, one sensor) each refuse
the options they would not use, in one line, before reading anything: silently ignored, a --span
or --fps 0 the user typed looked accepted and the output was not what was asked for."""
from __future__ import annotations

import pytest

from processing.cli import main


@pytest.fixture
def paths(tmp_path):
    (tmp_path / "slow").mkdir()
    (tmp_path / "natural").mkdir()
    return tmp_path


def _refused(capsys, argv, *words):
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc != 0 and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    for w in words:
        assert w in err, err


@pytest.mark.parametrize("extra, word", [
    (["--span", "6:8"], "--span"), (["--sensor", "s2"], "--sensor"), (["--method", "dtw"], "--method"),
    (["--anchor-peaks"], "--anchor-peaks"), (["--open", "0.5"], "--open"), (["--max-slope", "3"], "--max-slope"),
    (["--open", "0"], "--open"), (["--band", "0"], "--band"), (["--threshold", "0"], "--threshold"),
    (["--unit-m", "0.01"], "--unit-m"), (["--up", "y"], "--up"), (["--bones", "b.toml"], "--bones")])
def test_a_slow_take_refuses_the_options_it_does_not_use(paths, capsys, extra, word):
    _refused(capsys, ["retime", str(paths / "slow"), "--take", str(paths / "natural"), "-o",
                      str(paths / "x.bvh"), *extra], word, "every sensor")


@pytest.mark.parametrize("fps", ["0", "-30", "29"])
def test_a_slow_takes_fps_must_be_an_export_rate(paths, capsys, fps):
    _refused(capsys, ["retime", str(paths / "slow"), "--take", str(paths / "natural"), "-o",
                      str(paths / "x.bvh"), f"--fps={fps}"], "--fps", fps)


@pytest.mark.parametrize("extra, words", [
    (["--fps", "0"], ("--fps", "own frame rate")), (["--fps=-30"], ("--fps",)), (["--fps", "60"], ("--fps",)),
    (["--span", "1:2"], ("--span", "every sensor")), (["--method", "peaks"], ("--method",)),
    (["--up", "z"], ("--up z", "Y up"))])
def test_a_keyed_bvh_on_every_sensor_refuses_what_it_does_not_use(paths, capsys, extra, words):
    _refused(capsys, ["retime", str(paths / "anim.bvh"), "--take", str(paths / "natural"), "-o",
                      str(paths / "x.bvh"), *extra], *words)


@pytest.mark.parametrize("extra, word", [(["--fps", "30"], "--fps"), (["--bones", "b.toml"], "--bones")])
def test_the_one_sensor_path_refuses_every_sensors_options(paths, capsys, extra, word):
    _refused(capsys, ["retime", str(paths / "anim.bvh"), "--object", "hand", "--take", str(paths / "natural"),
                      "--sensor", "s2", "-o", str(paths / "x.bvh"), *extra], word)


@pytest.mark.parametrize("n", [0, 1, 4, 8, 15])
def test_a_keyed_bvh_too_short_for_its_accelerations_is_refused_in_one_line(paths, capsys, n):
    """(0-3 frames went to a traceback: savgol's 'polyorder must be less than window_length'; 5-15
    to 'too little to align: 157 natural and 5 slow samples', naming neither file nor minimum)"""
    from dataclasses import replace

    from processing.bvh import write_bvh
    from processing.motions import builtin
    m = builtin("arm-wave")
    write_bvh(paths / "short.bvh", replace(m, frames=m.frames[:n]))
    _refused(capsys, ["retime", str(paths / "short.bvh"), "--take", str(paths / "natural"), "-o",
                      str(paths / "x.bvh")], "short.bvh", f"{n} frame(s)", "at least 16")


def test_the_same_take_as_slow_and_natural_is_refused(paths, capsys):
    _refused(capsys, ["retime", str(paths / "natural"), "--take", str(paths / "natural") + "/", "-o",
                      str(paths / "x.bvh")], "same take")


@pytest.mark.parametrize("opt", ["-o", "--map", "--plot"])
def test_an_output_in_a_missing_folder_is_refused_before_the_match(paths, capsys, opt):
    """It was refused after the match ('nodir/x.bvh: No such file or directory'), and a --plot there
    after the BVH and the map were written."""
    argv = ["retime", str(paths / "slow"), "--take", str(paths / "natural"), "-o", str(paths / "x.bvh")]
    argv += [] if opt == "-o" else [opt, str(paths / "nodir" / "p")]
    if opt == "-o":
        argv[-1] = str(paths / "nodir" / "x.bvh")
    _refused(capsys, argv, f"{opt} {paths / 'nodir'}", f"no folder {paths / 'nodir'} to write it in")
