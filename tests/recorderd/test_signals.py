"""A signal never changes the samples (issue 14): SIGUSR1 (rotate), SIGHUP (reload) and SIGTERM
(stop) at random moments while a FIFO feeds the real entry point through an ALSA file PCM in
real time. The file PCM reads its infile with a plain read(); a signal that interrupts it
leaves the period's buffer stale (alsa-lib logs "Interrupted system call" and returns the
period anyway), so this is where a torn read shows."""
from __future__ import annotations

import itertools
import os
import random
import signal
import threading
import time

from recorderd_helpers import (feed_fifo, fifo_config, frame_index, joined, open_fifo_writer,
                               sidecars, start_daemon)

RATE, PERIOD = 48000, 480
N_SIGNALS = 100


def test_hundred_signals_leave_the_samples_alone(tmp_path):
    rng = random.Random(20261217)
    fifo = tmp_path / "in.fifo"
    os.mkfifo(fifo)
    conf, toml = fifo_config(tmp_path, fifo, period=PERIOD,
                             segments="max_duration_s = 0.7\nsync_interval_s = 0.2",
                             daemon='log_level = "info"')
    proc = start_daemon(conf, toml, tmp_path)
    fd = open_fifo_writer(fifo, proc)
    stop, fed = threading.Event(), []
    # the feeder runs until the daemon has exited: past the infile's end the file PCM would
    # return stale data too, which is not what this test is about
    feeder = threading.Thread(target=lambda: fed.append(
        feed_fifo(fd, 0, 60.0, period=PERIOD, rate=RATE, stop=stop)), daemon=True)
    feeder.start()
    time.sleep(0.3)  # recording has begun (the handlers are installed before the first read)
    sent = {signal.SIGUSR1: 0, signal.SIGHUP: 0}
    for _ in range(N_SIGNALS - 1):
        sig = signal.SIGUSR1 if rng.random() < 0.7 else signal.SIGHUP
        proc.send_signal(sig)
        sent[sig] += 1
        time.sleep(rng.uniform(0.0, 0.05))  # any phase of the 10 ms period, some back to back
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(10) == 0
    stop.set()
    feeder.join(5)
    os.close(fd)
    err = proc.stderr.read().decode()
    idx = frame_index(joined(tmp_path / "seg"))
    # sample for sample the source, from its first frame, nothing repeated, nothing stale
    assert len(idx) > 0
    first_wrong = next((i for i, v in enumerate(idx.tolist()) if v != i), None)
    assert first_wrong is None, f"frame {first_wrong} holds {idx[first_wrong]}; stderr: {err[-2000:]}"
    # everything fed, but what was still in the pipe, the ALSA buffer and in flight at stop
    assert fed[0] - len(idx) <= 4096 // 4 + 6 * PERIOD, (fed[0], len(idx))
    # SIGHUP and SIGUSR1 never interrupt the read (SA_RESTART); SIGTERM may, once, at the end
    assert err.count("Interrupted system call") <= 1, err
    docs = sidecars(tmp_path / "seg")
    assert len(docs) >= sent[signal.SIGUSR1] // 2  # the rotations happened (some coalesce)
    assert [d["first_frame"] for d in docs] == list(
        itertools.accumulate([0] + [d["frames"] for d in docs[:-1]]))
    assert err.count("rotating on request") >= len(docs) - 1 - int(len(idx) / (0.7 * RATE))


def test_stop_at_any_moment_records_no_stale_period(tmp_path):
    """SIGTERM still interrupts a read (a stalled device must not hold up the stop): the period
    read while it arrived is dropped, whether the feed goes on or has stalled."""
    rng = random.Random(17)
    for run in range(6):
        d = tmp_path / f"run{run}"
        d.mkdir()
        fifo = d / "in.fifo"
        os.mkfifo(fifo)
        conf, toml = fifo_config(d, fifo, period=PERIOD, segments="sync_interval_s = 0.2")
        proc = start_daemon(conf, toml, d)
        fd = open_fifo_writer(fifo, proc)
        stalled = run % 2 == 1  # the feed stops first: the read blocks until the signal
        stop = threading.Event()
        fed = []
        feeder = threading.Thread(target=lambda: fed.append(feed_fifo(
            fd, 0, rng.uniform(0.2, 0.5) if stalled else 60.0, period=PERIOD, rate=RATE,
            stop=stop)), daemon=True)
        feeder.start()
        time.sleep(0.55 + rng.uniform(0.0, 0.01))
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(5) == 0
        stop.set()
        feeder.join(5)
        os.close(fd)
        proc.stderr.close()
        idx = frame_index(joined(d / "seg"))
        assert len(idx) and (idx == range(len(idx))).all(), (run, stalled)
        assert fed[0] - len(idx) <= 4096 // 4 + 6 * PERIOD, (run, fed[0], len(idx))
