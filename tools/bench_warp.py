#!/usr/bin/env python3
"""Time apply_warp on a long take: 10 min at 60 fps, 5 bones, 20 constraints (mixed modes,
a quarter of them over the whole take, the rest with a 2 s radius). Prints the median of 7 runs.

    .venv/bin/python tools/bench_warp.py
"""
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from processing.warp import WarpConstraint, apply_warp  # noqa: E402


def main() -> None:
    rng = np.random.default_rng(0)
    t = np.arange(36000) / 60.0
    elev = 0.5 * np.sin(t[:, None] * np.arange(1, 6) * 0.3)
    azim = 0.3 * np.cos(t[:, None] * 0.2)
    dirs = np.stack([np.cos(elev) * np.cos(azim), np.cos(elev) * np.sin(azim), np.sin(elev)], axis=-1)
    names = [f"b{i}" for i in range(5)]
    constraints = [WarpConstraint(names[i % 5], float(at), direction=tuple(rng.normal(size=3)),
                                  mode=("offset", "scale")[i % 2], radius_s=None if i % 4 == 0 else 2.0)
                   for i, at in enumerate(np.sort(rng.uniform(0, 600, 20)))]
    runs = []
    for _ in range(7):
        start = time.perf_counter()
        apply_warp(t, dirs, names, constraints)
        runs.append(time.perf_counter() - start)
    print(f"apply_warp, {len(t)} frames x {len(names)} bones, {len(constraints)} constraints: "
          f"median {1000 * np.median(runs):.0f} ms (min {1000 * min(runs):.0f} ms) over {len(runs)} runs")


if __name__ == "__main__":
    main()
