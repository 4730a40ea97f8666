#!/usr/bin/env python3
"""A retiming demo (the thesis's workflow, step 5): the animator's keys for the built-in
"reach", keyed with a wrong timing, and the actor's real-time performance of it (a take
rendered at speed 1); `mocap retime` moves the keys to the performance.

    .venv/bin/python tools/retime_demo.py --out out/retime [--board out/demo/board.toml]

From tools/demo.py: `notes = retime_demo.run(demo.out / "retime", demo.files["board"], demo.mocap)`.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

KEY_STEP_S = 0.1  # the animator's key spacing


def make_board(out: Path) -> Path:
    from processing.calibfile import write_board
    from processing.commands.calibrate_range import calibrate
    from processing.core.decoder import DecoderSettings, decode
    from processing.simulate import render_range

    rec = render_range(board_seed=7)
    path = out / "board.toml"
    write_board(path, calibrate(decode(rec.audio, DecoderSettings(sample_rate_hz=rec.fs))), "render_range(7)")
    return path


def run(out: Path, board: Path | None = None, mocap=None) -> list[str]:
    from scipy.interpolate import CubicSpline

    from processing.cli import main
    from processing.motions import DEFAULT_BONES, builtin
    from processing.retime.keys import Channel, KeyedAnimation, read_keys, write_keys
    from processing.simulate import render_take
    from processing.simulate.scenes import TakeTimeline

    out = Path(out)
    take_dir = out / "take"
    take_dir.mkdir(parents=True, exist_ok=True)
    board = Path(board) if board else make_board(out)
    motion = builtin("reach")
    tl = TakeTimeline()
    # The actor, at real speed; sensor 2 rides the right forearm at the wrist.
    render_take(motion, list(DEFAULT_BONES), speed=1.0, fraction=(0.6, 1.0, 0.6, 0.6, 0.6),
                timeline=tl).write(take_dir, "take")
    (take_dir / "take.toml").write_text(f'range = "{board.resolve()}"\nrig = "full_body"\n')
    # The animator: the same path, keyed every 0.1 s on a timing that drags, then rushes.
    pos, _ = motion.world_transforms()
    hand = pos[:, motion.index("RightHand")] * 0.01
    T = motion.duration_s
    t = np.linspace(0, T, 2001)
    s = 1.1 * (t + 0.25 * T / np.pi * np.sin(np.pi * t / T))  # animator time of true time t
    key_s = np.arange(0, s[-1], KEY_STEP_S)
    true_t = np.interp(key_s, s, t)
    p = CubicSpline(motion.times, hand, axis=0)(true_t)
    chans = {c: Channel(key_s, p[:, i]) for i, c in enumerate(("location_x", "location_y", "location_z"))}
    write_keys(out / "keys.json", KeyedAnimation({"hand": chans}, unit_m=1.0, up="y"))
    argv = ["retime", out / "keys.json", "--object", "hand", "--take", take_dir, "--sensor", "forearm_r",
            "--span", f"{tl.motion_start - 0.4}:{tl.motion_start + T + 0.4}", "-o", out / "retimed.json",
            "--plot", out / "retime.png"]
    if mocap:
        mocap(*argv)
    elif main([str(a) for a in argv]):
        raise SystemExit("retime demo failed")
    moved = read_keys(out / "retimed.json").objects["hand"]["location_x"].times
    before = np.abs(key_s - true_t) * 60
    after = np.abs(moved - (true_t + tl.motion_start)) * 60
    return [f"retime: {key_s.size} keys off by {np.median(before):.1f} frames median (60 fps) before, "
            f"{np.median(after):.2f} after (max {after.max():.1f}); plot {out / 'retime.png'}"]


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="out/retime")
    ap.add_argument("--board", help="a board calibration (default: render and fit one)")
    a = ap.parse_args()
    for note in run(Path(a.out), a.board):
        print(note)
