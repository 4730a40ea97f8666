"""kill -9 at random moments: every segment stays readable, at most the sync interval's worth
of header lags the data, and the next start repairs what the crash left. The daemon runs as
`python -m recorderd --config` on an ALSA file PCM whose infile is a FIFO the test feeds in
real time (one period per write)."""
from __future__ import annotations

import os
import random
import signal
import time


from processing.wav import read_info
from recorderd.service import WRITE_BATCH_S
from recorderd_helpers import fifo_config, feed_fifo, frame_index, open_fifo_writer, start_daemon

RATE, PERIOD = 48000, 480
SYNC_S = 0.1


def _start(tmp_path, fifo, notify_path):
    conf, toml = fifo_config(tmp_path, fifo, period=PERIOD,
                             segments=f"max_duration_s = 0.25\nsync_interval_s = {SYNC_S}")
    return start_daemon(conf, toml, tmp_path, notify_path)


def _open_writer(fifo, proc):
    return open_fifo_writer(fifo, proc)


def _feed(fd, start, seconds):
    return feed_fifo(fd, start, seconds, period=PERIOD, rate=RATE)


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
