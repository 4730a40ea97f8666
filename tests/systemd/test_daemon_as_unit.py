"""The real daemon started the way systemd starts it: the unit's ExecStart command line, a
systemd-like environment with NOTIFY_SOCKET and WATCHDOG_USEC, capture from an ALSA `file`
PCM fed through a FIFO at the real-time rate (so audio can also stop, as a stalled card does).

Checks READY=1 after the first audio, STATUS= lines, WATCHDOG=1 at the advertised rate while
audio flows and none once it stops, and a clean stop on SIGTERM within the unit's
TimeoutStopSec with the last segment closed and readable.
"""
from __future__ import annotations

import os
import shlex
import signal
import socket
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from processing.wav import read_info

REPO = Path(__file__).resolve().parents[2]
UNIT = REPO / "systemd" / "recorderd.service"
RATE = 48000
CHUNK = 960  # frames per FIFO write: 20 ms
WATCHDOG_USEC = 1_000_000  # the daemon should ping every 0.5 s


def unit_value(key: str) -> str:
    for line in UNIT.read_text().splitlines():
        if line.startswith(key + "="):
            return line.split("=", 1)[1]
    raise KeyError(key)


def seconds(v: str) -> float:
    return float(v[:-1]) if v.endswith("s") else float(v)


def staircase(n: int, start: int) -> bytes:
    """Something like the board: a 16-step staircase on the left, the MSB on the right."""
    i = np.arange(start, start + n)
    slot = (i * 60 * 16 // RATE) % 16
    left = (slot - 7.5) * 1500
    right = np.where(slot < 8, -8000, 8000)
    return np.column_stack([left, right]).astype("<i2").tobytes()


def rendered(seconds: float = 6.0) -> bytes:
    """A line-in recording from the project's simulator (SIGNAL.md), as S16_LE frames."""
    from processing.simulate import LineInSettings, render_recording
    audio = render_recording(LineInSettings(fs=RATE, duration_s=seconds, seed=5)).audio
    return np.round(np.clip(audio, -1, 32767 / 32768) * 32768).astype("<i2").tobytes()


class Feeder(threading.Thread):
    """Writes the FIFO at the real-time rate while `flowing` is set: the staircase, or
    `source` (S16_LE stereo bytes) over and over."""

    def __init__(self, fifo: Path, source: bytes | None = None):
        super().__init__(daemon=True)
        self.fifo, self.flowing, self.done = fifo, threading.Event(), threading.Event()
        self.source = source
        self.flowing.set()

    def chunk(self, start: int) -> bytes:
        if self.source is None:
            return staircase(CHUNK, start)
        n = len(self.source) // 4
        i = (start + np.arange(CHUNK)) % n
        return np.frombuffer(self.source, "<i2").reshape(-1, 2)[i].tobytes()

    def run(self):
        with open(self.fifo, "wb", buffering=0) as f:
            t0, sent = time.monotonic(), 0
            while not self.done.is_set():
                if not self.flowing.is_set():
                    time.sleep(0.01)
                    t0, sent = time.monotonic(), 0
                    continue
                try:
                    f.write(self.chunk(sent))
                except BrokenPipeError:
                    return
                sent += CHUNK
                time.sleep(max(0.0, t0 + sent / RATE - time.monotonic()))


class Notify:
    """systemd's side of sd_notify: every datagram with its arrival time."""

    def __init__(self, path: Path):
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(str(path))
        self.sock.settimeout(0.05)
        self.got: list[tuple[float, str]] = []

    def pump(self, until: float) -> None:
        while time.monotonic() < until:
            try:
                msg = self.sock.recv(4096).decode()
            except socket.timeout:
                continue
            for line in msg.splitlines():
                self.got.append((time.monotonic(), line))

    proc: subprocess.Popen | None = None  # the daemon: its early death ends a wait

    def wait_for(self, prefix: str, timeout: float) -> float:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            hit = [t for t, line in self.got if line.startswith(prefix)]
            if hit:
                return hit[0]
            if self.proc is not None and self.proc.poll() is not None:
                raise AssertionError(f"daemon exited {self.proc.returncode} before {prefix}: "
                                     + self.proc.stderr.read()[-2000:])
            self.pump(min(end, time.monotonic() + 0.1))
        raise AssertionError(f"no {prefix} within {timeout} s; got {[m for _, m in self.got]}")

    def times(self, line: str, after: float = 0.0, before: float = float("inf")) -> list[float]:
        return [t for t, m in self.got if m == line and after <= t < before]


@contextmanager
def running_unit(tmp_path: Path, extra_config: str = "", launcher: tuple = (),
                 source: bytes | None = None):
    """The daemon started as the unit starts it; yields (proc, notify, feeder, segments dir)."""
    home = tmp_path / "home"  # HOME, as systemd sets it from the user's passwd entry
    home.mkdir()
    fifo = tmp_path / "line-in.fifo"
    os.mkfifo(fifo)
    (home / ".asoundrc").write_text(
        f'pcm.linein {{\n type file\n slave.pcm {{ type null }}\n file "/dev/null"\n'
        f' infile "{fifo}"\n format "raw"\n}}\n')
    config = tmp_path / "recorderd.toml"
    config.write_text(
        '[capture]\ndevice = "linein"\nrate_hz = 48000\nformat = "S16_LE"\n'
        "period_frames = 960\nperiods = 4\n"
        f'[segments]\ndir = "{tmp_path / "segments"}"\nmin_free_mb = 0.0\n'
        f'[daemon]\nstate_dir = "{tmp_path / "state"}"\n' + extra_config)

    # The unit's command line, with only the install prefix and the config path replaced.
    argv = shlex.split(unit_value("ExecStart"))
    assert argv[0] == "/opt/linein-mocap/bin/recorderd"
    assert argv[1:] == ["--config", "/etc/recorderd/recorderd.toml"]
    exe = Path(sys.executable).parent / "recorderd"
    assert exe.exists(), f"{exe}: the environment's recorderd entry point"
    argv = [*launcher, str(exe), "--config", str(config)]

    notify = Notify(tmp_path / "notify.sock")
    env = {"PATH": "/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin",
           "HOME": str(home), "LANG": "C.UTF-8", "NOTIFY_SOCKET": str(tmp_path / "notify.sock"),
           "WATCHDOG_USEC": str(WATCHDOG_USEC)}
    feeder = Feeder(fifo, source)
    feeder.start()
    proc = subprocess.Popen(argv, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd="/")
    notify.proc = proc
    try:
        yield proc, notify, feeder, tmp_path / "segments"
    finally:
        feeder.done.set()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        notify.sock.close()


@pytest.fixture
def unit_run(tmp_path):
    with running_unit(tmp_path) as run:
        yield run


def test_ready_status_watchdog_and_clean_stop(unit_run):
    proc, notify, feeder, segdir = unit_run
    t_ready = notify.wait_for("READY=1", timeout=seconds(unit_value("TimeoutStartSec")))
    notify.pump(t_ready + 2.0)

    # Watchdog: pinged at about half of WATCHDOG_USEC while audio flows, and often enough
    # for the unit's own WatchdogSec to be met by a wide margin.
    pings = notify.times("WATCHDOG=1", after=t_ready)
    assert len(pings) >= 3, notify.got
    gaps = np.diff(pings)
    assert gaps.max() < WATCHDOG_USEC / 1e6, gaps
    assert seconds(unit_value("WatchdogSec")) >= 5 * np.median(gaps)

    status = [m for _, m in notify.got if m.startswith("STATUS=")]
    assert any(m.startswith("STATUS=recording") for m in status), status

    # Audio stops (a stalled card): the pings stop, so systemd's watchdog would restart us.
    # What is already in the FIFO (64 KiB, 0.34 s) and the ALSA buffer still arrives, and a
    # ping may follow the last audio by up to half WATCHDOG_USEC: allow 1.5 s for all that.
    feeder.flowing.clear()
    t_stall = time.monotonic()
    notify.pump(t_stall + 3.0)
    assert notify.times("WATCHDOG=1", after=t_stall + 1.5) == [], notify.got[-10:]

    # Audio back: pings resume; then SIGTERM, as `systemctl stop` sends it.
    feeder.flowing.set()
    t_back = time.monotonic()
    notify.pump(t_back + 2.0)
    assert notify.times("WATCHDOG=1", after=t_back), notify.got[-10:]
    t_term = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=seconds(unit_value("TimeoutStopSec")))
    stop_s = time.monotonic() - t_term
    notify.pump(time.monotonic() + 0.2)
    assert proc.returncode == 0, err
    assert stop_s < 3.0, stop_s
    assert notify.times("STOPPING=1"), notify.got[-10:]
    assert "status: recording" in err  # the same states in the log as in STATUS=

    # The segment was closed: renamed from .part, header sizes patched, about the audio sent.
    assert not list(segdir.glob("*.part"))
    wavs = sorted(segdir.glob("*.wav"))
    assert wavs, list(segdir.iterdir())
    info = read_info(wavs[-1])
    assert (info.rate, info.channels, info.bits) == (RATE, 2, 16)
    assert info.n_frames > RATE * 2  # more than the 2 s fed before the stall


# The unit's NoNewPrivileges= and MemoryDenyWriteExecute=, applied with the kernel's own
# switches (prctl PR_SET_NO_NEW_PRIVS, PR_SET_MDWE: Linux 6.3+), both kept across execve.
PROTECT = ("import ctypes, os, sys\n"
           "libc = ctypes.CDLL(None, use_errno=True)\n"
           "assert libc.prctl(38, 1, 0, 0, 0) == 0\n"
           "assert libc.prctl(65, 1, 0, 0, 0) == 0\n"
           "os.execv(sys.argv[1], sys.argv[1:])")


def mdwe_available() -> bool:
    probe = "import ctypes, sys; sys.exit(ctypes.CDLL(None).prctl(65, 1, 0, 0, 0) != 0)"
    return subprocess.run([sys.executable, "-c", probe]).returncode == 0


@pytest.mark.skipif(not mdwe_available(), reason="kernel without PR_SET_MDWE (Linux < 6.3)")
def test_decoding_daemon_runs_under_the_units_memory_protection(tmp_path):
    """With on-device decoding on (numpy, scipy, the decoder, the UDP sink), no writable
    executable memory and no new privileges: frames decoded and sent to localhost."""
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(0.05)
    extra = f'[decode]\nenabled = true\n[output]\nudp = ["127.0.0.1:{rx.getsockname()[1]}"]\n'
    with running_unit(tmp_path, extra, (sys.executable, "-c", PROTECT), rendered()) as \
            (proc, notify, _, _s):
        t_ready = notify.wait_for("READY=1", timeout=seconds(unit_value("TimeoutStartSec")))
        got, end = 0, t_ready + 6.0
        while time.monotonic() < end:
            notify.pump(time.monotonic() + 0.05)
            try:
                got += len(rx.recv(65536)) > 0
            except socket.timeout:
                pass
        rates = [float(m.split(" frames/s")[0].rsplit(", ", 1)[-1])
                 for _, m in notify.got if m.startswith("STATUS=") and " frames/s" in m]
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=seconds(unit_value("TimeoutStopSec")))
    rx.close()
    assert proc.returncode == 0, err
    assert "Permission denied" not in err and "Traceback" not in err, err
    assert got >= 5, (got, err)  # hello messages and frames reached the receiver
    assert rates and max(rates) > 50, (rates, err)  # frames decoded at the cycle rate or more
