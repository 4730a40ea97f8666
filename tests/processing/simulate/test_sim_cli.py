"""`mocap simulate` and tools/simulate.py."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from processing.cli import main
from processing.wav import read_info

REPO = Path(__file__).resolve().parents[3]


def test_recording_with_every_fault_option(tmp_path, capsys):
    rc = main(["simulate", "recording", "--fs", "44100", "--hp", "25,20", "--cycle-hz", "57", "--fmt", "int24",
               "--duration", "3", "--invert", "--swap", "--hum", "0.004", "--hum-hz", "60",
               "--gap", "1,0.05,silence", "--gap", "2,0.02,drop", "--sync-loss", "1.5,0.3",
               "-o", str(tmp_path / "r")])
    assert rc == 0
    out = capsys.readouterr()
    assert str(tmp_path / "r.wav") in out.out and "lost" in out.err
    info = read_info(tmp_path / "r.wav")
    assert (info.rate, info.bits, info.n_frames) == (44100, 24, 3 * 44100 - round(0.02 * 44100))
    s = json.loads((tmp_path / "r.json").read_text())["settings"]
    assert s["hp_corner_hz"] == [25.0, 20.0] and s["invert"] and s["swap"]
    assert s["gaps"] == [[1.0, 0.05, "silence"], [2.0, 0.02, "drop"]] and s["sync_loss"] == [[1.5, 0.3]]
    truth = np.loadtxt(tmp_path / "r.truth.csv", delimiter=",", skiprows=1)
    assert truth[:, 2].sum() >= 4 and truth[:, 3].sum() >= 15


def test_take_and_range(tmp_path):
    assert main(["simulate", "take", "--motion", "walk", "--speed", "2", "--fs", "44100", "-q",
                 "-o", str(tmp_path / "t.wav")]) == 0
    truth = json.loads((tmp_path / "t.truth.json").read_text())
    assert truth["bones"][0] == "RightArm->RightForeArm" and truth["speed"] == 2.0
    assert main(["simulate", "range", "--hold", "0.8", "--fs", "44100", "-q", "-o", str(tmp_path / "g")]) == 0
    assert "holds" in json.loads((tmp_path / "g.truth.json").read_text())


@pytest.mark.parametrize("argv, message", [
    (["recording", "--hp", "1,2,3"], "--hp '1,2,3': expected HZ, LEFT,RIGHT or 'dc'"),
    (["recording", "--gap", "1,2"], "--gap '1,2': expected T,DUR,silence|drop"),
    (["recording", "--gap", "1,2,pause"], "gap mode must be 'silence' or 'drop', got 'pause'"),
    (["recording", "--sync-loss", "x,1"], "--sync-loss 'x,1': expected comma-separated numbers"),
    (["take", "--motion", "jump"], "--motion 'jump': expected arm-wave, reach, walk or a BVH file"),
    (["take", "--motion", "missing.bvh"], "missing.bvh: no such file"),
    (["take", "--bones", "Hips->Spine"], "a take needs 5 bones (one per sensor), got 1"),
])
def test_bad_options_are_one_line_errors(tmp_path, capsys, argv, message):
    assert main(["simulate", *argv, "-o", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_tool_is_the_same_command(tmp_path):
    r = subprocess.run([sys.executable, str(REPO / "tools" / "simulate.py"), "recording", "--duration", "1",
                        "-o", str(tmp_path / "r")], capture_output=True, text=True)
    assert r.returncode == 0 and (tmp_path / "r.wav").exists(), r.stderr
    assert "mocap simulate recording: 1.00 s at 48000 Hz int16" in r.stderr


def test_a_bvh_of_another_naming_is_worn_on_the_full_body_bones_it_names(tmp_path, capsys):
    """No --bones: the full_body rig's five bones found by the skeleton's names (bone_names.py);
    where the names do not say, one line asks for --bones."""
    from dataclasses import replace

    from processing.bvh import read_bvh, write_bvh
    from processing.motions import builtin
    motion = builtin("reach")
    cc = {"RightArm": "CC_Base_R_Upperarm", "RightForeArm": "CC_Base_R_Forearm", "RightHand": "CC_Base_R_Hand",
          "LeftArm": "CC_Base_L_Upperarm", "LeftForeArm": "CC_Base_L_Forearm", "LeftHand": "CC_Base_L_Hand",
          "RightUpLeg": "CC_Base_R_Thigh", "RightLeg": "CC_Base_R_Calf", "RightFoot": "CC_Base_R_Foot"}
    write_bvh(tmp_path / "cc.bvh", replace(motion, joints=[replace(j, name=cc.get(j.name, j.name)) for j in motion.joints]))
    assert main(["simulate", "take", "--motion", str(tmp_path / "cc.bvh"), "-q", "-o", str(tmp_path / "t")]) == 0
    bones = json.loads((tmp_path / "t.truth.json").read_text())["bones"]
    assert bones[0] == "CC_Base_R_Upperarm->CC_Base_R_Forearm" and bones[4] == "CC_Base_R_Calf->CC_Base_R_Foot"
    odd = read_bvh(tmp_path / "cc.bvh")
    write_bvh(tmp_path / "odd.bvh", replace(odd, joints=[replace(j, name=f"j{i}") for i, j in enumerate(odd.joints)]))
    assert main(["simulate", "take", "--motion", str(tmp_path / "odd.bvh"), "-q", "-o", str(tmp_path / "u")]) == 2
    err = capsys.readouterr().err
    assert "give the five bones with --bones" in err and err.count("\n") == 1
