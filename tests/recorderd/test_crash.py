"""kill -9 at random moments: every segment stays readable, at most the sync interval's worth
of header lags the data, and the next start repairs what the crash left. The daemon runs as
`python -m recorderd --config` on an ALSA file PCM whose infile is a FIFO the test feeds in
real time (one period per write)."""
from __future__ import annotations

import fcntl
import os
import random
import signal
import subprocess
import sys
import time


from processing.wav import read_info
from recorderd.service import WRITE_BATCH_S
from recorderd_helpers import REPO, frame_index, ramp

RATE, PERIOD = 48000, 480
SYNC_S = 0.1
F_SETPIPE_SZ = 1031


def _conf(tmp_path, fifo):
    conf = tmp_path / "asound.conf"
    conf.write_text(f'pcm.fifo {{\n type file\n slave.pcm {{ type null }}\n file "/dev/null"\n'
                    f' infile "{fifo}"\n format "raw"\n}}\n')
    toml = tmp_path / "recorderd.toml"
    toml.write_text(f'[capture]\ndevice = "fifo"\nperiod_frames = {PERIOD}\n'
                    f'[segments]\ndir = "{tmp_path / "seg"}"\nmax_duration_s = 0.25\n'
                    f'sync_interval_s = {SYNC_S}\nmin_free_mb = 0\n'
                    f'[daemon]\nstate_dir = "{tmp_path / "state"}"\nlog_level = "warning"\n')
    return conf, toml


def _start(tmp_path, fifo, notify_path):
    conf, toml = _conf(tmp_path, fifo)
    env = {**os.environ, "ALSA_CONFIG_PATH": str(conf), "NOTIFY_SOCKET": notify_path,
           "PYTHONPATH": str(REPO)}
    return subprocess.Popen([sys.executable, "-m", "recorderd", "--config", str(toml)],
                            env=env, stderr=subprocess.PIPE, cwd=tmp_path)


def _open_writer(fifo, proc, timeout=10.0):
    end = time.monotonic() + timeout
    while True:
        try:
            fd = os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)
            break
        except OSError:
            if proc.poll() is not None or time.monotonic() > end:
                raise AssertionError(f"daemon did not open the FIFO: {proc.stderr.read()!r}")
            time.sleep(0.005)
    fcntl.fcntl(fd, F_SETPIPE_SZ, 4096)  # keep the pipe's own buffer to one page
    fcntl.fcntl(fd, fcntl.F_SETFL, 0)  # blocking writes from here on
    return fd


def _feed(fd, start, seconds):
    """Write whole periods in real time; returns frames written."""
    t0, k = time.monotonic(), 0
    while time.monotonic() - t0 < seconds:
        os.write(fd, ramp(PERIOD, start + k * PERIOD))
        k += 1
        lag = t0 + k * PERIOD / RATE - time.monotonic()
        if lag > 0:
            time.sleep(lag)
    return k * PERIOD


def _stream_files(seg, start):
    """(path, claimed frames, data) of each file holding frames from the stream starting at `start`."""
    out = []
    for p in sorted(seg.iterdir()):
        if not (p.name.endswith(".wav") or p.name.endswith(".wav.part")):
            continue
        info = read_info(p)  # strict: a header claiming more than the file holds fails here
        with open(p, "rb") as f:
            f.seek(info.data_offset)
            raw = f.read()
        idx = frame_index(raw[: len(raw) // 4 * 4])
        if len(idx) and start <= idx[0] < start + 10**6:
            out.append((p, info.n_frames, idx))
    return out


def test_kill9_at_random_moments(tmp_path, notify_socket):
    rng = random.Random(20261213)
    seg = tmp_path / "seg"
    notify_path = os.environ["NOTIFY_SOCKET"]
    worst_header_lag = 0
    for run in range(21):
        fifo = tmp_path / f"in{run}.fifo"
        os.mkfifo(fifo)
        proc = _start(tmp_path, fifo, notify_path)
        fd = _open_writer(fifo, proc)
        start = run * 10**6
        fed = _feed(fd, start, rng.uniform(0.02, 0.6))
        proc.send_signal(signal.SIGKILL)
        proc.wait(5)
        os.close(fd)
        files = _stream_files(seg, start)  # every file readable, headers never over-claim
        claimed = sum(n for _, n, _ in files)
        data = [i for _, _, idx in files for i in idx]
        # what is on disk is the stream's first frames, in order, nothing repeated
        assert data == list(range(start, start + len(data)))
        # the pipe page, the ALSA buffer, a period in flight and the batch not yet handed to
        # the writer (service.WRITE_BATCH_S) are in memory, not the kernel's, at kill -9
        in_flight = 4096 // 4 + 4 * PERIOD + 2 * PERIOD + round(WRITE_BATCH_S * RATE)
        assert fed - len(data) <= in_flight, (run, fed, len(data))
        lag = len(data) - claimed
        worst_header_lag = max(worst_header_lag, lag)
        assert lag <= (SYNC_S * 1.5) * RATE + 2 * PERIOD, (run, lag)  # at most one sync interval
        proc.stderr.close()
    # one more start repairs the last crash; SIGTERM then finishes cleanly within 2 s
    fifo = tmp_path / "last.fifo"
    os.mkfifo(fifo)
    proc = _start(tmp_path, fifo, notify_path)
    fd = _open_writer(fifo, proc)
    _feed(fd, 99 * 10**6, 0.2)
    t = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(5) == 0
    assert time.monotonic() - t < 2.0
    os.close(fd)
    assert not list(seg.glob("*.part"))
    for p in seg.glob("*.wav"):
        info = read_info(p)
        assert info.data_offset + info.n_frames * 4 == p.stat().st_size  # header == contents
    msgs = notify_socket()
    assert sum(m.startswith("READY=1") for m in msgs) >= 1
    assert "STOPPING=1" in msgs
    print(f"worst header lag {worst_header_lag} frames ({worst_header_lag / RATE * 1e3:.0f} ms)")
