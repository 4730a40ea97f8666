#!/usr/bin/env python3
"""How fast the simulator renders: median wall time of a few runs per case.

    .venv/bin/python tools/bench_simulate.py [--repeat 5]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from processing.motions import builtin  # noqa: E402
from processing.simulate import LineInSettings, render_range, render_recording, render_take  # noqa: E402

CASES = {
    "recording 10 s, 44.1 kHz": lambda: render_recording(LineInSettings(fs=44100, duration_s=10)),
    "recording 10 s, 48 kHz": lambda: render_recording(LineInSettings(fs=48000, duration_s=10)),
    "recording 10 s, 96 kHz int24": lambda: render_recording(LineInSettings(fs=96000, fmt="int24", duration_s=10)),
    "recording 10 s, 48 kHz, 1 Hz corner": lambda: render_recording(LineInSettings(hp_corner_hz=1.0, duration_s=10)),
    "take reach x0.25 (35 s), 48 kHz": lambda: render_take(builtin("reach"), speed=0.25),
    "range (11.9 s), 48 kHz": lambda: render_range(7),
}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeat", type=int, default=5)
    args = p.parse_args()
    for name, fn in CASES.items():
        times = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            rec = fn()
            times.append(time.perf_counter() - t0)
        audio_s = len(rec.audio) / rec.fs
        med = statistics.median(times)
        print(f"| {name} | {med:.2f} s | {audio_s / med:.0f}x real time |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
