"""Fixtures for the daemon's tests: an ALSA `file` PCM (real pyalsaaudio, no sound card),
a ramp whose every frame is unique, a notify socket, a pty pair, config builders."""
from __future__ import annotations

import os
import socket
import threading
import time
from pathlib import Path

import pytest

from recorderd.config import parse_config
from recorderd_helpers import SHARED  # noqa: F401  (helpers shared by the tests)



@pytest.fixture
def alsa_file_pcm(tmp_path, monkeypatch):
    """`make(raw_bytes_or_path, name="ramp") -> device name` backed by an ALSA file PCM."""
    conf = tmp_path / "asound.conf"
    entries = []

    def make(source, name="ramp"):
        if isinstance(source, (bytes, bytearray)):
            path = tmp_path / f"{name}.raw"
            path.write_bytes(source)
        else:
            path = Path(source)
        entries.append(f'pcm.{name} {{\n type file\n slave.pcm {{ type null }}\n'
                       f' file "/dev/null"\n infile "{path}"\n format "raw"\n}}\n')
        conf.write_text("".join(entries))
        monkeypatch.setenv("ALSA_CONFIG_PATH", str(conf))
        return name

    return make


@pytest.fixture
def make_config(tmp_path):
    """`make(**tables) -> Config` with segments in tmp_path and no free-space floor."""
    def make(**tables):
        doc = {"segments": {"dir": str(tmp_path / "segments"), "min_free_mb": 0.0},
               "daemon": {"state_dir": str(tmp_path / "state")}}
        for t, v in tables.items():
            doc.setdefault(t, {}).update(v)
        return parse_config(doc, "test.toml")
    return make


@pytest.fixture
def notify_socket(tmp_path, monkeypatch):
    """An AF_UNIX datagram socket standing in for systemd, drained by a thread as systemd
    would; `messages()` is everything received so far, in order (`with_times=True`: with
the CLOCK_MONOTONIC time each arrived)."""
    path = str(tmp_path / "notify.sock")
    s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    s.bind(path)
    s.settimeout(0.05)
    monkeypatch.setenv("NOTIFY_SOCKET", path)
    got, done = [], threading.Event()

    def drain():
        while not done.is_set():
            try:
                got.append((time.monotonic(), s.recv(4096).decode()))
            except (socket.timeout, OSError):
                pass
    t = threading.Thread(target=drain, daemon=True)
    t.start()

    def messages(with_times=False):
        time.sleep(0.1)  # what is in flight
        return list(got) if with_times else [m for _, m in got]
    yield messages
    done.set()
    t.join(1)
    s.close()


@pytest.fixture
def pty_pair():
    """(master_fd, slave_path): pyserial opens the slave like a USB serial adapter."""
    master, slave = os.openpty()
    path = os.ttyname(slave)
    yield master, path, slave
    for fd in (master, slave):
        try:
            os.close(fd)
        except OSError:
            pass
