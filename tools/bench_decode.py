"""Decoder benchmark: one hour of 48 kHz 16-bit stereo, batch and streaming,
against a plain re-implementation of the 2006 method, each on one core.

    .venv/bin/python tools/bench_decode.py [--hours 1] [--repeat 3] [--methods numpy_pass,batch,batch@/work/main]

The hour is a 60 s simulator recording (10 Hz coupling, 50 Hz hum, a
constant 60 Hz cycle rate so that the loop has no seam) written 60 times over. Each measurement runs in a fresh
interpreter pinned to one CPU; wall and CPU seconds and peak RSS are that
process's. Prints a Markdown table for docs/BENCHMARKS.md. A method
`NAME@DIR` runs NAME from the tree at DIR instead (e.g. main, for a before
and after in one run); methods run in turn, repeat by repeat, so that a
change of the machine's load spreads over all of them.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CACHE = Path(os.environ.get("LINEIN_BENCH_DIR", "/tmp/linein-bench"))

CHILD = r'''
import json, os, resource, sys, time
sys.path.insert(0, {root!r})
os.sched_setaffinity(0, {{os.sched_getaffinity(0).pop()}})
method, path = sys.argv[1], sys.argv[2]
t0, c0 = time.perf_counter(), time.process_time()
if method in ("batch", "batch_npz", "batch_csv"):
    from processing.decode import decode_files
    frames, _, meta = decode_files([path])
    n = len(frames)
    if method != "batch":
        from processing.capture import write_capture
        out = os.path.join(os.path.dirname(path), "bench_out." + method[6:])
        write_capture(out, frames, meta)
        os.unlink(out)
elif method == "numpy_pass":
    # The floor: every sample read from the file and touched once by numpy
    # (scaled to float32, as the decoder's first step does).
    import numpy as np
    from processing.wav import iter_blocks, read_info
    info = read_info(path)
    n, peak = 0, 0.0
    for big in iter_blocks(info, 1 << 18, native=True):
        x = big.astype(np.float32) * np.float32(1 / 32768)
        peak = max(peak, float(np.abs(x).max()))
elif method in ("stream1024", "stream1024_every"):
    from processing.core.decoder import DecoderSettings, StreamDecoder
    from processing.wav import iter_blocks, read_info
    info = read_info(path)
    # "every": decode on every chunk (batch_s=0), the device's low-latency mode
    d = StreamDecoder(DecoderSettings(sample_rate_hz=info.rate,
                                      batch_s=0.0 if method.endswith("every") else 0.25))
    n = 0
    for big in iter_blocks(info, 1 << 16):
        for i in range(0, len(big), 1024):
            n += len(d.feed(big[i:i + 1024]))
    n += len(d.flush())
elif method == "baseline2006":
    sys.path.insert(0, os.path.join({root!r}, "tools"))
    import numpy as np
    from baseline2006 import decode_2006
    from processing.wav import iter_blocks, read_info
    info = read_info(path)
    n, tail = 0, None
    for big in iter_blocks(info, 1 << 19):  # ~11 s blocks, one cycle of overlap
        x = big if tail is None else np.concatenate([tail, big])
        n += len(decode_2006(x, info.rate))
        tail = x[-info.rate // 40:]
wall, cpu = time.perf_counter() - t0, time.process_time() - c0
rss = int([l for l in open("/proc/self/status") if l.startswith("VmHWM")][0].split()[1]) / 1024
print(json.dumps(dict(wall=wall, cpu=cpu, rss_mb=rss, frames=n)))
'''


def make_hour(hours: float) -> Path:
    from processing.simulate import LineInSettings, render_recording
    from processing.wav import wav_header, PCM
    import numpy as np

    path = CACHE / f"loop_{hours:g}h_48k16.wav"
    if path.exists():
        return path
    CACHE.mkdir(parents=True, exist_ok=True)
    # A constant 60 Hz cycle rate (no drift, wobble or jitter) makes 60 s a
    # whole number of cycles and of hum periods, so the loop has no seam in
    # its timing: a seam would be a drop the decoder handles specially.
    rec = render_recording(LineInSettings(duration_s=60, seed=11, hp_corner_hz=(10, 10),
                                          hum_fs=0.002, drift_per_s=0.0, wobble=0.0, jitter=0.0))
    raw = np.clip(np.round(rec.audio * 32768), -32768, 32767).astype("<i2").tobytes()
    n_rep = int(round(hours * 60))
    tmp = path.with_suffix(".part")
    with open(tmp, "wb") as f:
        f.write(wav_header(48000, 2, 16, PCM, len(rec.audio) * n_rep))
        for _ in range(n_rep):
            f.write(raw)
    tmp.rename(path)
    return path


def measure(method: str, path: Path) -> dict:
    method, _, root = method.partition("@")
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", CHILD.format(root=str(root or ROOT)), method, str(path)],
                         capture_output=True, text=True, env=env, check=True)
    return json.loads(out.stdout)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--methods", default="numpy_pass,batch,batch_npz,batch_csv,stream1024,baseline2006")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    path = make_hour(args.hours)
    audio_s = (path.stat().st_size - 44) / 4 / 48000
    measure("batch", path)  # warm the page cache
    methods = args.methods.split(",")
    rows = {m: [] for m in methods}
    for _ in range(args.repeat):
        for m in methods:
            rows[m].append(measure(m, path))
    for m, runs in rows.items():
        w = statistics.median(r["wall"] for r in runs)
        print(f"{m}: median wall {w:.2f} s ({audio_s / w:.0f}x real time), "
              f"cpu {statistics.median(r['cpu'] for r in runs):.2f} s, "
              f"peak RSS {max(r['rss_mb'] for r in runs):.0f} MB, frames {runs[0]['frames']}",
              file=sys.stderr)
    print(f"\n{time.strftime('%Y-%m-%d')}, {platform.machine()}, {os.cpu_count()} cores "
          f"({platform.processor() or platform.platform()}), audio {audio_s:.0f} s, "
          f"{args.repeat} runs each, medians:\n")
    print("| method | wall s | x real time | CPU s | peak RSS MB | frames |")
    print("|---|---|---|---|---|---|")
    base = statistics.median(r["wall"] for r in rows.get("baseline2006", [{"wall": float("nan")}]))
    for m, runs in rows.items():
        w = statistics.median(r["wall"] for r in runs)
        print(f"| {m} | {w:.2f} | {audio_s / w:.0f} | {statistics.median(r['cpu'] for r in runs):.2f} "
              f"| {max(r['rss_mb'] for r in runs):.0f} | {runs[0]['frames']} |")
    if "numpy_pass" in rows:
        floor = {k: statistics.median(r[k] for r in rows["numpy_pass"]) for k in ("wall", "cpu")}
        for m in rows:
            if m.partition("@")[0] in ("batch", "batch_npz", "batch_csv"):
                print(f"\n{m} vs one numpy pass: " + ", ".join(
                    f"{k} ratio {statistics.median(r[k] for r in rows[m]) / floor[k]:.2f}" for k in ("cpu", "wall")))
    if "baseline2006" in rows and "batch" in rows:
        print(f"\nbatch vs 2006 method wall-time ratio: "
              f"{statistics.median(r['wall'] for r in rows['batch']) / base:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
