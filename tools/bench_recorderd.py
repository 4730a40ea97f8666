#!/usr/bin/env python3
"""Benchmarks for recorderd (docs/BENCHMARKS.md, section "recorderd").

    .venv/bin/python tools/bench_recorderd.py [--seconds 60] [--repeats 3] [--only cpu,realtime,latency]

- cpu: the daemon (`python -m recorderd`, record only) on an ALSA file PCM read
  as fast as it goes: CPU seconds per hour of audio.
- realtime: the daemon fed in real time through a FIFO, record-only and
  record+decode+emit (UDP to loopback + serial to a pty): CPU as % of one core
  (the child's utime+stime from /proc over the wall time of the steady part) and
  peak RSS (VmHWM); bytes per second read back from the UDP socket and the pty.
- latency: in-process, real time, frames handed to a do-nothing output (the
  socket and pty writes, timed in "realtime", are not in it): from a period's
  arrival (its read returning) to its frames leaving, and from the capture of a cycle's last sample to its
  frame leaving (bound: one period + one cycle), over every frame sent; how
  much audio passed before the first frame (acquisition), and the frames not
  sent because acquisition made them late; serial bytes per second.
- --still-start S: S seconds of a simulated board that never moves before the take
  (the decoder's polarity stays open meanwhile): the memory bound of issue 14.
- posecal: the daemon in real time with `decode.auto_pose_calibration` (the take
  starts with poses A and B): peak RSS with a pose calibration on the device.

Needs ../shared/data/takes (the rendered take) and pyalsaaudio; no sound card.
"""
from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
TAKES = REPO.parent / "shared" / "data" / "takes"
TAKE = TAKES / "board7_take_raise_slow.wav"
RANGE = TAKES / "board7_range.wav"
RATE, FB = 48000, 4
PERIOD = 0  # capture.period_frames (--period)
BATCH_S = 0.0  # decode.batch_s (--batch)
WARMUP_S = 12.0  # steady CPU is measured after this: start-up, and the decoder's acquisition
# (9 s of audio on this take: nobody moves sensor 3 y before, so the polarity waits)


STILL_START_S = 0.0  # --still-start: seconds of a board that never moves before the take


def take_bytes() -> bytes:
    from processing.wav import read_info
    info = read_info(TAKE)
    with open(TAKE, "rb") as f:
        f.seek(info.data_offset)
        raw = f.read(info.n_frames * FB)
    return still_start_bytes(STILL_START_S) + raw if STILL_START_S > 0 else raw


def still_start_bytes(seconds: float) -> bytes:
    """A simulated board that never moves, `seconds` long, as 16-bit stereo: the
    decoder cannot tell the polarity during it (docs/DECODER.md, "Polarity")."""
    import numpy as np
    from scipy.spatial.transform import Rotation
    from processing.simulate import LineInSettings, Trajectory, make_board, render_linein
    q = np.tile(Rotation.random(5, random_state=3).as_quat(), (2, 1, 1))
    traj = Trajectory(np.array([0.0, seconds]), q, np.zeros((2, 5, 3)))
    audio, _ = render_linein(LineInSettings(duration_s=seconds, seed=3), traj, make_board(7))
    return np.clip(np.round(audio * 32768), -32768, 32767).astype("<i2").tobytes()


def calibrate(d: Path) -> Path:
    py = [sys.executable, "-m", "processing.cli"]
    subprocess.run(py + ["calibrate-range", str(RANGE), "-o", str(d / "board.toml")], check=True,
                   capture_output=True)
    subprocess.run(py + ["orient", str(TAKE), "--range", str(d / "board.toml"), "-o",
                         str(d / "dirs.csv"), "--session-out", str(d / "session.toml")],
                   check=True, capture_output=True)
    return d / "session.toml"


def write_conf(d: Path, infile: Path, decode: Path | None, udp_port: int | None = None,
               serial: str = "") -> tuple[Path, Path]:
    conf = d / "asound.conf"
    conf.write_text(f'pcm.bench {{\n type file\n slave.pcm {{ type null }}\n file "/dev/null"\n'
                    f' infile "{infile}"\n format "raw"\n}}\n')
    toml = d / "recorderd.toml"
    seg = d / "seg"
    text = (f'[capture]\ndevice = "bench"\nperiod_frames = {PERIOD}\n'
            f'[segments]\ndir = "{seg}"\nmin_free_mb = 0\n'
            f'[daemon]\nstate_dir = "{d / "state"}"\nlog_level = "warning"\n')
    if decode:
        text += f'[decode]\nenabled = true\npose_calibration = "{decode}"\nbatch_s = {BATCH_S}\n'
        text += f'[output]\nudp = ["127.0.0.1:{udp_port}"]\nserial = "{serial}"\n'
    toml.write_text(text)
    return conf, toml


def proc_cpu_s(pid: int) -> float:
    f = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")  # utime + stime


def fifo_in(td: str) -> tuple[Path, Path]:
    """A scratch directory and the FIFO in it that the daemon's file PCM reads."""
    d = Path(td)
    os.mkfifo(d / "in.fifo")
    return d, d / "in.fifo"


def udp_receiver() -> socket.socket:
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    return rx


def proc_hwm_mb(pid: int) -> float:
    for line in open(f"/proc/{pid}/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def run_child(conf: Path, toml: Path, feed=None, warmup_s: float = 0.0) -> dict:
    """Run the daemon while `feed(proc)` runs; CPU over the steady part (after warmup_s),
    total CPU, and peak RSS (VmHWM, read before it exits: the fork's pre-exec pages of this
    process would otherwise count)."""
    env = {**os.environ, "ALSA_CONFIG_PATH": str(conf), "PYTHONPATH": str(REPO)}
    t0 = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "recorderd", "--config", str(toml)], env=env)
    mark = {}

    def sample():
        if warmup_s:
            time.sleep(warmup_s)
            mark["t"], mark["cpu"] = time.monotonic(), proc_cpu_s(proc.pid)
    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    feed(proc)
    sampler.join()
    t1, cpu1, hwm = time.monotonic(), proc_cpu_s(proc.pid), proc_hwm_mb(proc.pid)
    proc.send_signal(15)
    proc.wait(10)
    out = {"cpu_s": cpu1, "wall_s": t1 - t0, "peak_rss_mb": hwm}
    if mark:
        out["steady_cpu_percent"] = 100 * (cpu1 - mark["cpu"]) / (t1 - mark["t"])
    return out


def bench_cpu(seconds: float, repeats: int) -> dict:
    """Record-only, fed as fast as the daemon reads: CPU per audio hour. The FIFO is written
    without pacing; it blocks when full, and the daemon's reads block once all is written
    (a file PCM would hand out stale data past its end)."""
    raw = take_bytes()
    out = []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory(dir="/tmp") as td:
            d, fifo = fifo_in(td)
            n_copies = max(1, int(seconds * RATE * FB // len(raw)) + 1)
            conf, toml = write_conf(d, fifo, None)
            audio_s = n_copies * len(raw) / FB / RATE

            def feed(proc, audio_s=audio_s, d=d, fifo=fifo):
                fd = os.open(fifo, os.O_RDWR)
                step = PERIOD * FB
                for _ in range(n_copies):
                    for i in range(0, len(raw), step):
                        os.write(fd, raw[i:i + step])
                target = audio_s * RATE * FB * 0.98  # stop once nearly all of it is on disk
                while True:
                    seg = list((d / "seg").glob("*")) if (d / "seg").exists() else []
                    if sum(p.stat().st_size for p in seg) >= target:
                        break
                    time.sleep(0.05)
                feed.fd = fd
            r = run_child(conf, toml, feed=feed)  # start-up (imports, open) included
            os.close(feed.fd)
            written = sum(p.stat().st_size for p in (d / "seg").glob("*.wav")) / FB / RATE
            out.append({"audio_s": round(written, 1), "cpu_s": round(r["cpu_s"], 3),
                        "peak_rss_mb": round(r["peak_rss_mb"], 1)})
    per_hour = [o["cpu_s"] / o["audio_s"] * 3600 for o in out]
    return {"record_only_cpu_s_per_audio_hour": statistics.median(per_hour), "runs": out}


def feeder(fifo: Path, raw: bytes, seconds: float):
    """Write whole periods into the FIFO in real time for `seconds` (looping the take)."""
    def feed(proc):
        # O_RDWR never waits for the other end (Linux), so the daemon's open of the FIFO
        # (inside ALSA, which holds the GIL in-process) never waits for us either.
        fd = os.open(fifo, os.O_RDWR)
        t0, k, step = time.monotonic(), 0, PERIOD * FB
        while time.monotonic() - t0 < seconds:
            off = (k * step) % (len(raw) - step)
            try:
                os.write(fd, raw[off:off + step])
            except BrokenPipeError:  # the reader stopped (it had read all it wanted)
                break
            k += 1
            lag = t0 + k * PERIOD / RATE - time.monotonic()
            if lag > 0:
                time.sleep(lag)
        feed.frames = k * PERIOD
        time.sleep(0.3)
        os.close(fd)
    return feed


def bench_realtime(seconds: float, session: Path) -> dict:
    raw = take_bytes()
    res = {}
    for mode in ("record_only", "record_decode_emit"):
        with tempfile.TemporaryDirectory(dir="/tmp") as td:
            d, fifo = fifo_in(td)
            rx = udp_receiver()
            m, s = os.openpty()
            got = {"udp": 0, "serial": 0}
            stop = threading.Event()

            def drain():
                rx.settimeout(0.1)
                while not stop.is_set():
                    try:
                        got["udp"] += len(rx.recv(65536))
                    except socket.timeout:
                        pass
                    try:
                        while True:
                            import select
                            if not select.select([m], [], [], 0)[0]:
                                break
                            got["serial"] += len(os.read(m, 65536))
                    except OSError:
                        pass
            th = threading.Thread(target=drain, daemon=True)
            th.start()
            dec = session if mode != "record_only" else None
            conf, toml = write_conf(d, fifo, dec, rx.getsockname()[1], os.ttyname(s))
            feed = feeder(fifo, raw, seconds)
            r = run_child(conf, toml, feed=feed, warmup_s=min(WARMUP_S, seconds / 3))
            stop.set()
            th.join(1)
            os.close(m)
            os.close(s)
            rx.close()
            res[mode] = {"steady_cpu_percent_of_one_core": round(r["steady_cpu_percent"], 2),
                         "steady_after_s": min(WARMUP_S, seconds / 3),
                         "cpu_s_per_audio_hour": round(r["steady_cpu_percent"] * 36, 1),
                         "cpu_s_with_startup": round(r["cpu_s"], 2), "wall_s": round(r["wall_s"], 1),
                         "peak_rss_mb": round(r["peak_rss_mb"], 1),
                         "udp_bytes_per_s": round(got["udp"] / seconds),
                         "serial_bytes_per_s": round(got["serial"] / seconds)}
    return res


def bench_posecal(seconds: float, board: Path) -> dict:
    """Real time, range calibration only, poses searched at the start: peak RSS and CPU."""
    raw = take_bytes()
    with tempfile.TemporaryDirectory(dir="/tmp") as td:
        d, fifo = fifo_in(td)
        rx = udp_receiver()
        conf, toml = write_conf(d, fifo, None)
        toml.write_text(toml.read_text() + f'[decode]\nenabled = true\nrange_calibration = "{board}"\n'
                        f'auto_pose_calibration = true\n[output]\nudp = ["127.0.0.1:{rx.getsockname()[1]}"]\n')
        r = run_child(conf, toml, feed=feeder(fifo, raw, seconds), warmup_s=min(WARMUP_S, seconds / 3))
        rx.close()
        return {"pose_calibrated": (d / "state" / "pose.toml").is_file(),
                "peak_rss_mb": round(r["peak_rss_mb"], 1),
                "steady_cpu_percent_of_one_core": round(r["steady_cpu_percent"], 2)}


def bench_latency(session: Path, seconds: float) -> dict:
    """In-process, real time: arrival of a period -> its frames sent."""
    import numpy as np

    import recorderd.live as live
    from recorderd.config import parse_config
    from processing.core.wire import FrameDecoder
    from recorderd.service import Service

    raw = take_bytes()
    with tempfile.TemporaryDirectory(dir="/tmp") as td:
        d, fifo = fifo_in(td)
        conf, _ = write_conf(d, fifo, None)
        os.environ["ALSA_CONFIG_PATH"] = str(conf)
        arrivals = []  # (stream frame at end of the period, monotonic time of arrival)
        sent = []  # (wire, monotonic time sent)
        orig_init, orig_put = live.LiveDecoder.__init__, live.LiveDecoder.put

        class Null:
            def send_many(self, wires):
                pass

            def close(self):
                pass

        feeds = []  # (monotonic time the decoder got a period, time it returned)
        the = {}

        def init(self, *a, **kw):
            orig_init(self, *a, **kw, outputs=Null(), on_sent=lambda w, t: sent.append((w, t)))
            the["live"] = self
            self._end = 0
            inner = self.decoder.feed

            def timed_feed(block):
                t0 = time.monotonic()
                out = inner(block)
                feeds.append((t0, time.monotonic()))
                return out
            self.decoder.feed = timed_feed

        def put(self, data):
            self._end += len(data) // FB
            arrivals.append((self._end, time.monotonic()))
            orig_put(self, data)
        live.LiveDecoder.__init__, live.LiveDecoder.put = init, put
        cfg = parse_config({"capture": {"device": "bench", "period_frames": PERIOD},
                            "segments": {"dir": str(d / "seg"), "min_free_mb": 0},
                            "daemon": {"state_dir": str(d / "state")},
                            "decode": {"enabled": True, "pose_calibration": str(session),
                                       "batch_s": BATCH_S}})
        n = int(seconds * RATE) // PERIOD * PERIOD  # the take, looped
        svc = Service(cfg, max_frames=n)
        feed = feeder(fifo, raw, n / RATE + 8 * PERIOD / RATE)
        th = threading.Thread(target=feed, args=(None,), daemon=True)
        th.start()
        svc.run()
        th.join(5)
        live.LiveDecoder.__init__, live.LiveDecoder.put = orig_init, orig_put
        dec = FrameDecoder(synced=True)
        ends = np.array([a for a, _ in arrivals])
        times = np.array([t for _, t in arrivals])
        proc, audio, nbytes = [], [], 0
        cyc = None
        first = None
        for w, t in sent:
            nbytes += len(w)
            for msg in dec.feed(w):
                if not hasattr(msg, "seq"):
                    cyc = msg.cycle_hz or cyc
                    continue
                spc = RATE / (cyc or 60.0)
                last = msg.sample_index + int(spc)  # the cycle's last sample
                k = int(np.searchsorted(ends, last + 1))  # the period that completed the cycle
                if k >= len(ends):
                    continue
                first = msg.sample_index if first is None else first
                proc.append(t - times[k])
                # when that last sample was captured: the period's end arrived at times[k]
                audio.append(t - (times[k] - (ends[k] - last) / RATE))
        period_ms, cycle_ms = PERIOD / RATE * 1e3, 1e3 / (cyc or 60.0)
        # the daemon's own share: how long a period waits in the queue for the decoder
        m = min(len(feeds), len(times))
        queue_wait = [feeds[i][0] - times[i] for i in range(m) if ends[i] > first]
        return {"period_frames": PERIOD, "frames_measured": len(proc),
                "first_frame_sent_at_audio_s": round(first / RATE, 2),
                "frames_late_not_sent": the["live"].frames_late,
                "arrival_to_sent_ms_median": round(1e3 * float(np.median(proc)), 2),
                "arrival_to_sent_ms_p99": round(1e3 * float(np.percentile(proc, 99)), 2),
                "capture_to_sent_ms_median": round(1e3 * float(np.median(audio)), 2),
                "capture_to_sent_ms_p99": round(1e3 * float(np.percentile(audio, 99)), 2),
                "bound_ms_period_plus_cycle": round(period_ms + cycle_ms, 1),
                "daemon_queue_wait_ms_median": round(1e3 * float(np.median(queue_wait)), 3),
                "daemon_queue_wait_ms_p99": round(1e3 * float(np.percentile(queue_wait, 99)), 3),
                # over the time frames were being sent (not the acquisition before)
                "wire_bytes_per_s": round(nbytes / ((n - first) / RATE)),
                "serial_115200_share_percent": round(100 * nbytes / ((n - first) / RATE) / 11520, 1)}


def main() -> int:
    global BATCH_S, PERIOD, STILL_START_S
    from recorderd.config import CaptureConfig
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=60.0, help="audio per real-time run")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--only", default="cpu,realtime,latency,posecal")
    ap.add_argument("--batch", type=float, default=0.0, help="decode.batch_s for the decoder")
    ap.add_argument("--period", type=int, default=CaptureConfig.period_frames,
                    help="capture.period_frames (default: the daemon's)")
    ap.add_argument("--still-start", type=float, default=0.0, metavar="S",
                    help="S seconds of a board that never moves before the take (the decoder's "
                         "polarity stays open: its memory bound)")
    a = ap.parse_args()
    BATCH_S, PERIOD, STILL_START_S = a.batch, a.period, a.still_start
    if not TAKE.is_file():
        print(f"{TAKE} missing", file=sys.stderr)
        return 2
    only = set(a.only.split(","))
    out = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "machine": os.uname().machine,
           "cores": os.cpu_count(), "decode_batch_s": BATCH_S, "period_frames": PERIOD,
           "still_start_s": STILL_START_S}
    with tempfile.TemporaryDirectory() as td:
        session = calibrate(Path(td)) if only & {"realtime", "latency", "posecal"} else None
        if "cpu" in only:
            out["cpu"] = bench_cpu(a.seconds * 10, a.repeats)
        if "realtime" in only:
            out["realtime"] = bench_realtime(a.seconds, session)
        if "latency" in only:
            out["latency"] = bench_latency(session, a.seconds)
        if "posecal" in only:
            out["posecal"] = bench_posecal(min(a.seconds, 30.0), Path(td) / "board.toml")
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
