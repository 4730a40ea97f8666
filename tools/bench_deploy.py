#!/usr/bin/env python3
"""Deployment timings for docs/BENCHMARKS.md ("## Deployment"):

- the daemon run as the unit runs it (tests/systemd/test_daemon_as_unit.py's set-up:
  FIFO-fed ALSA file PCM, NOTIFY_SOCKET, WATCHDOG_USEC=1 s): time to READY=1, the
  interval between WATCHDOG=1 pings, time from SIGTERM to exit; --runs runs;
- `mocap level-check` on the default 5 s of a shared recording, in process, --runs runs;
- tools/install-device into a fresh scratch root, then a second run (needs root).

    .venv/bin/python tools/bench_deploy.py [--runs 5] [--no-install]
"""
from __future__ import annotations

import argparse
import os
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "systemd"))


def daemon_runs(n: int) -> list[tuple[float, float, float]]:
    import test_daemon_as_unit as unit
    out = []
    for _ in range(n):
        tmp = Path(tempfile.mkdtemp())
        with unit.running_unit(tmp) as (proc, notify, _feeder, _segs):
            t0 = time.monotonic()
            ready = notify.wait_for("READY=1", 30)
            notify.pump(ready + 3)
            pings = notify.times("WATCHDOG=1", after=ready)
            t_term = time.monotonic()
            proc.send_signal(signal.SIGTERM)
            proc.communicate(timeout=15)
            out.append((ready - t0, float(np.median(np.diff(pings))), time.monotonic() - t_term))
        shutil.rmtree(tmp, ignore_errors=True)
    return out


def level_check_runs(n: int) -> list[float]:
    from processing.levelcheck import level_check_file
    path = REPO.parent / "shared" / "data" / "recordings" / "r01_dc_48k16.wav"
    ts = []
    for _ in range(n):
        t = time.perf_counter()
        level_check_file(path)
        ts.append(time.perf_counter() - t)
    return ts


def install_runs() -> tuple[float, float]:
    """From a snapshot of the checkout: a shared working tree changes under a second run."""
    src, root = Path(tempfile.mkdtemp()), Path(tempfile.mkdtemp())
    for part in ("pyproject.toml", "README.md", "processing", "recorderd", "tools", "systemd"):
        (shutil.copytree if (REPO / part).is_dir() else shutil.copy2)(REPO / part, src / part)
    ts = []
    for _ in range(2):
        t = time.perf_counter()
        subprocess.run([str(src / "tools" / "install-device"), "--root", str(root)], check=True,
                       capture_output=True)
        ts.append(time.perf_counter() - t)
    shutil.rmtree(root, ignore_errors=True)
    shutil.rmtree(src, ignore_errors=True)
    return ts[0], ts[1]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=5)
    p.add_argument("--no-install", action="store_true")
    a = p.parse_args()
    d = np.array(daemon_runs(a.runs))
    med = np.median(d, 0)
    print(f"daemon ({a.runs} runs, median): READY {med[0]:.2f} s after exec, watchdog ping every "
          f"{med[1]:.3f} s, exit {med[2]:.3f} s after SIGTERM")
    lc = level_check_runs(a.runs)
    print(f"level-check 5 s of r01 in process ({a.runs} runs): median {statistics.median(lc):.3f} s")
    if not a.no_install and os.geteuid() == 0:
        first, second = install_runs()
        print(f"install-device --root (fresh): {first:.1f} s; second run: {second:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
