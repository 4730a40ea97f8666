#!/usr/bin/env python3
"""Render simulated line-in recordings: the same as `mocap simulate` (processing/commands/simulate.py).

    tools/simulate.py recording --fs 44100 --hp 25,20 -o out/r03
    tools/simulate.py take --motion reach --speed 0.25 -o out/take
    tools/simulate.py range --board-seed 7 -o out/range
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from processing.cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main(["simulate", *sys.argv[1:]]))
