"""Every mocap command, given a file it cannot read (empty, truncated, of another type, or a
folder), stops with one line naming it and a non-zero exit: never a traceback (issue 14 point 9).

Each case swaps one input of an otherwise valid command line for a bad one; the valid ones are
small files made here (no decoding of long recordings: every case fails in milliseconds).
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from processing.bvh import Joint, Motion, format_bvh
from processing.calibfile import write_board
from processing.capture import write_binary, write_csv
from processing.cli import main
from processing.core.calibration import RangeCalibration
from processing.core.frames import Frames
from processing.directions import Directions, write_directions
from processing.wav import write_wav

KINDS = ("empty", "truncated", "wrong", "folder")
# A PNG's first bytes and some noise: a file of another type, given where the command wants its own.
PNG = b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + bytes(range(256)) * 4
REPO = Path(__file__).resolve().parents[2]


def _frames(n=40) -> Frames:
    t = np.arange(n) / 60.0
    return Frames(seq=np.arange(n), time_s=t, values=np.tile(np.linspace(-0.1, 0.1, 15), (n, 1)),
                  locked=np.ones(n, bool), clipped=np.zeros(n, bool), suspect=np.zeros(n, bool))


def _bvh(n_frames=4) -> str:
    joints = [Joint("hips", -1, np.zeros(3), ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation",
                                              "Yrotation")),
              Joint("hand", 0, np.array([0.0, 10.0, 0.0]), ("Zrotation", "Xrotation", "Yrotation"))]
    joints[1].end_site = np.array([0.0, 5.0, 0.0])
    frames = np.tile(np.arange(9, dtype=float), (n_frames, 1))
    return format_bvh(Motion(joints, 1 / 30, frames))


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> dict[str, Path]:
    """One valid file of each kind the commands read."""
    d = tmp_path_factory.mktemp("good")
    files = {}

    def put(name, data):
        p = d / name
        p.write_bytes(data if isinstance(data, bytes) else data.encode())
        files[name] = p

    write_wav(d / "rec.wav", 48000, np.zeros((9600, 2), np.float32))
    files["rec.wav"] = d / "rec.wav"
    write_binary(d / "cap.npz", _frames())
    files["cap.npz"] = d / "cap.npz"
    write_csv(d / "cap.csv", _frames())
    files["cap.csv"] = d / "cap.csv"
    n = 40
    write_directions(d / "dirs.csv", Directions(seq=np.arange(n), time_s=np.arange(n) / 60.0,
                                                direction=np.tile([1.0, 0, 0], (n, 5, 1)), dyn=np.zeros((n, 5)),
                                                quat=np.tile([1.0, 0, 0, 0], (n, 5, 1))))
    files["dirs.csv"] = d / "dirs.csv"
    cal = RangeCalibration(offset=np.zeros(15), gain=np.full(15, 0.1), method="ellipsoid")
    write_board(d / "board.toml", cal, "test")
    files["board.toml"] = d / "board.toml"
    put("anim.bvh", _bvh())
    put("keys.json", json.dumps({"format": "linein-mocap-keys", "version": 1, "objects": {"hand": {
        c: {"interpolation": "cubic", "keys": [[0.0, 0.0], [0.5, 10.0], [1.0, 0.0]]}
        for c in ("location_x", "location_y", "location_z")}}}))
    put("rig.toml", (REPO / "processing" / "rigs" / "arm.toml").read_text())
    put("edits.toml", '[[warp]]\nbone = "forearm_r"\nat = 0.2\ndir = [1.0, 0.0, 0.0]\n')
    put("take.toml", 'rig = "arm"\nrange = "../board.toml"\n[export]\nfps = 30\n')  # cut: mid-string
    put("peaks.json", json.dumps({"object": "hand", "sensor": "s1", "object_peaks_s": [0.2, 0.5],
                                  "sensor_peaks_s": [0.2, 0.5]}))
    put("recorderd.toml", (REPO / "systemd" / "recorderd.toml").read_text())
    return files


def bad(path: Path, good_file: Path, kind: str) -> Path:
    """`path` made into a bad copy of `good_file`."""
    path.parent.mkdir(parents=True, exist_ok=True)
    data = good_file.read_bytes()
    if kind == "folder":
        path.mkdir()
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "truncated":  # cut mid-way, as a copy or a recording stopped by a crash
        path.write_bytes(data[: max(1, len(data) // 2 - 3)])
    else:
        path.write_bytes(PNG)
    return path


def take_with(tmp: Path, good: dict, broken: str, kind: str) -> Path:
    """A take folder (arm rig, one WAV, board one level up) with one of its files bad."""
    take = tmp / "T"
    take.mkdir()
    (tmp / "board.toml").write_bytes(good["board.toml"].read_bytes())
    for name, src in (("take.toml", "take.toml"), ("rec.wav", "rec.wav"), ("edits.toml", "edits.toml")):
        if name != broken:
            (take / name).write_bytes(good[src].read_bytes())
    if broken == "board.toml":
        (tmp / "board.toml").unlink()
        bad(tmp / "board.toml", good["board.toml"], kind)
    elif broken == "out/directions.csv":
        bad(take / "out" / "directions.csv", good["dirs.csv"], kind)
    elif broken == "rig.toml":
        (take / "take.toml").write_text('range = "../board.toml"\nrig = "rig.toml"\n')
        bad(take / "rig.toml", good["rig.toml"], kind)
    else:
        bad(take / broken, good[broken], kind)
    return take


# (case id, the good file a bad one is made from, its name, argv with {bad}, {good:NAME}, {take}, {tmp})
CASES = [
    ("calibrate-range wav", "rec.wav", "x.wav", ["calibrate-range", "{bad}", "-o", "{tmp}/b.toml"]),
    ("calibrate-range npz", "cap.npz", "x.npz", ["calibrate-range", "{bad}", "-o", "{tmp}/b.toml"]),
    ("calibrate-range csv", "cap.csv", "x.csv", ["calibrate-range", "{bad}", "-o", "{tmp}/b.toml"]),
    ("decode", "rec.wav", "x.wav", ["decode", "{bad}", "-o", "{tmp}/c.npz"]),
    ("level-check", "rec.wav", "x.wav", ["level-check", "{bad}"]),
    ("orient capture", "cap.npz", "x.npz", ["orient", "{bad}", "--range", "{good:board.toml}", "-o", "{tmp}/d.csv"]),
    ("orient range", "board.toml", "x.toml", ["orient", "{good:cap.npz}", "--range", "{bad}", "-o", "{tmp}/d.csv"]),
    ("orient session", "board.toml", "s.toml", ["orient", "{good:cap.npz}", "--range", "{good:board.toml}",
                                                "--session", "{bad}", "-o", "{tmp}/d.csv"]),
    ("plot directions", "dirs.csv", "x.csv", ["plot", "{bad}", "-o", "{tmp}/plots"]),
    ("plot capture", "cap.npz", "x.npz", ["plot", "{bad}", "-o", "{tmp}/plots"]),
    ("plot range", "board.toml", "x.toml", ["plot", "{good:cap.npz}", "--range", "{bad}", "-o", "{tmp}/plots"]),
    ("export directions", "dirs.csv", "x.csv", ["export", "{bad}", "--rig", "arm", "-o", "{tmp}/a.bvh"]),
    ("export rig", "rig.toml", "x.toml", ["export", "{good:dirs.csv}", "--rig", "{bad}", "-o", "{tmp}/a.bvh"]),
    ("export edits", "edits.toml", "x.toml", ["export", "{good:dirs.csv}", "--rig", "arm", "--edits", "{bad}",
                                              "-o", "{tmp}/a.bvh"]),
    ("retime bvh", "anim.bvh", "x.bvh", ["retime", "{bad}", "--object", "hand", "--capture", "{good:cap.npz}",
                                         "--calibration", "{good:board.toml}", "--sensor", "s1", "-o", "{tmp}/r.bvh"]),
    ("retime keys", "keys.json", "x.json", ["retime", "{bad}", "--object", "hand", "--capture", "{good:cap.npz}",
                                            "--calibration", "{good:board.toml}", "--sensor", "s1",
                                            "-o", "{tmp}/r.json"]),
    ("retime capture npz", "cap.npz", "x.npz", ["retime", "{good:keys.json}", "--object", "hand", "--capture",
                                                "{bad}", "--calibration", "{good:board.toml}", "--sensor", "s1",
                                                "-o", "{tmp}/r.json"]),
    ("retime capture csv", "cap.csv", "x.csv", ["retime", "{good:keys.json}", "--object", "hand", "--capture",
                                                "{bad}", "--calibration", "{good:board.toml}", "--sensor", "s1",
                                                "-o", "{tmp}/r.json"]),
    ("retime calibration", "board.toml", "x.toml", ["retime", "{good:keys.json}", "--object", "hand", "--capture",
                                                    "{good:cap.npz}", "--calibration", "{bad}", "--sensor", "s1",
                                                    "-o", "{tmp}/r.json"]),
    ("retime peaks", "peaks.json", "p.json", ["retime", "{good:keys.json}", "--object", "hand", "--capture",
                                              "{good:cap.npz}", "--calibration", "{good:board.toml}", "--sensor",
                                              "s1", "--method", "peaks", "--peaks", "{bad}", "-o", "{tmp}/r.json"]),
    ("take-init wav", "rec.wav", "x.wav", ["take-init", "{tmp}/T", "{bad}", "--range", "{good:board.toml}"]),
    ("receive serial", "rec.wav", "ttyUSB9", ["receive", "--serial", "{bad}", "-o", "{tmp}/r.csv", "--duration", "1"]),
    ("simulate motion", "anim.bvh", "x.bvh", ["simulate", "take", "--motion", "{bad}", "-o", "{tmp}/sim"]),
]
TAKE_CASES = [
    ("process", name, ["process", "-q", "{take}"]) for name in
    ("take.toml", "rec.wav", "edits.toml", "board.toml", "rig.toml")
] + [
    ("heading", name, ["heading", "{take}", "--list"]) for name in ("edits.toml",)
] + [
    ("warp", name, ["warp", "{take}", "--bone", "hand_r", "--at", "0.1", "--dir", "0,0,1"])
    for name in ("edits.toml", "take.toml", "out/directions.csv")
] + [
    ("warp --list", "edits.toml", ["warp", "{take}", "--list"]),
    ("retime take", "rec.wav", ["retime", "{good:keys.json}", "--object", "hand", "--take", "{take}",
                                "--sensor", "s1", "-o", "{tmp}/r.json"]),
]


def _argv(template, tmp, good, bad_path=None, take=None):
    out = []
    for a in template:
        a = a.replace("{tmp}", str(tmp)).replace("{bad}", str(bad_path)).replace("{take}", str(take))
        if a.startswith("{good:"):
            a = str(good[a[6:-1]])
        out.append(a)
    return out


def _one_line_refusal(argv, capsys):
    capsys.readouterr()
    try:
        code = main(argv)
    except SystemExit as e:  # argparse refusing an argument: its own usage lines, still no traceback
        code = e.code
    except Exception as e:  # what a user would see as a traceback
        pytest.fail(f"mocap {' '.join(argv[:1])}: {type(e).__name__}: {e}")
    err = capsys.readouterr().err
    assert code not in (0, None), err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err
    return err


# An empty edits file is no edits, and an empty take.toml is every default to `mocap warp`
# (its rig and rate): valid input, so not part of the sweep.
VALID = {("export edits", "empty"), ("process edits.toml", "empty"), ("heading edits.toml", "empty"),
         ("warp edits.toml", "empty"), ("warp --list edits.toml", "empty"), ("warp take.toml", "empty")}


def _sweep(cases, ids):
    return [pytest.param(c, k, id=f"{i}-{k}") for c, i in zip(cases, ids) for k in KINDS if (i, k) not in VALID]


def _salvaged(argv, capsys, path):
    """A WAV cut short is read as far as it goes (what was recorded): one warning line naming it
    and both counts, then the command's own outcome on those samples (the sweep's recording is
    zeros: `silent`, one line), never a traceback."""
    capsys.readouterr()
    code = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0] == (f"warning: {path}: truncated WAV data (header claims 9600 frames, file holds 4793); "
                      "reading the 4793 whole frames there"), err
    assert (code == 0 and len(err) == 1) or (code == 2 and len(err) == 2 and "silent" in err[1]), (code, err)


@pytest.mark.parametrize("case, kind", _sweep(CASES, [c[0] for c in CASES]))
def test_a_command_given_a_file_it_cannot_read_says_so_in_one_line(case, kind, good, tmp_path, capsys):
    _, source, name, template = case
    path = bad(tmp_path / "in" / name, good[source], kind)
    if kind == "truncated" and name.endswith(".wav") and template[0] != "level-check":
        return _salvaged(_argv(template, tmp_path, good, path), capsys, path)
    err = _one_line_refusal(_argv(template, tmp_path, good, path), capsys)
    assert path.name in err or str(path) in err, err


@pytest.mark.parametrize("case, kind", _sweep(TAKE_CASES, [f"{c[0]} {c[1]}" for c in TAKE_CASES]))
def test_a_take_with_a_file_it_cannot_read_says_so_in_one_line(case, kind, good, tmp_path, capsys):
    _, broken, template = case
    take = take_with(tmp_path, good, broken, kind)
    if kind == "truncated" and broken == "rec.wav":
        return _salvaged(_argv(template, tmp_path, good, take=take), capsys, take / broken)
    err = _one_line_refusal(_argv(template, tmp_path, good, take=take), capsys)
    assert Path(broken).name in err, err


def test_a_bvh_with_no_frames_is_refused_by_retime(good, tmp_path, capsys):
    path = tmp_path / "none.bvh"
    path.write_text(_bvh(0))
    err = _one_line_refusal(_argv(["retime", str(path), "--object", "hand", "--capture", "{good:cap.npz}",
                                   "--calibration", "{good:board.toml}", "--sensor", "s1", "-o", "{tmp}/r.bvh"],
                                  tmp_path, good), capsys)
    assert "none.bvh" in err and "no frames" in err


@pytest.mark.parametrize("kind", ["wrong", "folder"])  # an empty config is every default: valid
def test_recorderd_check_config_names_a_config_it_cannot_read(kind, good, tmp_path):
    path = bad(tmp_path / "recorderd.toml", good["recorderd.toml"], kind)
    r = subprocess.run([sys.executable, "-m", "recorderd", "--check-config", "--config", str(path)],
                       cwd=REPO, capture_output=True, text=True, timeout=60)
    assert r.returncode != 0 and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and path.name in r.stderr, r.stderr
