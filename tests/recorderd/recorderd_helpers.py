"""Helpers for the daemon's tests (imported by name: this directory is on sys.path)."""
from __future__ import annotations

import json
from pathlib import Path


REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / "shared" / "data"

from pcm_doubles import frame_index, ramp  # noqa: E402,F401  (the ramp, shared with the doubles)


def segments(d) -> list[Path]:
    return sorted(Path(d).glob("*.wav"))


def joined(d) -> bytes:
    """All complete segments' data, in order (checked readable by processing.wav)."""
    from processing.wav import read_info
    out = []
    for p in segments(d):
        info = read_info(p)
        with open(p, "rb") as f:
            f.seek(info.data_offset)
            out.append(f.read(info.n_frames * info.frame_bytes))
    return b"".join(out)


def sidecars(d) -> list[dict]:
    return [json.loads(p.with_suffix(".json").read_text()) for p in segments(d)]




# --- the daemon as a process on an ALSA file PCM fed through a FIFO in real time -----------

F_SETPIPE_SZ = 1031


def fifo_config(tmp_path, fifo, *, period, segments: str = "", daemon: str = 'log_level = "warning"'):
    """(asound.conf, recorderd.toml) for a daemon reading `fifo` through an ALSA file PCM."""
    conf = tmp_path / "asound.conf"
    conf.write_text(f'pcm.fifo {{\n type file\n slave.pcm {{ type null }}\n file "/dev/null"\n'
                    f' infile "{fifo}"\n format "raw"\n}}\n')
    toml = tmp_path / "recorderd.toml"
    toml.write_text(f'[capture]\ndevice = "fifo"\nperiod_frames = {period}\n'
                    f'[segments]\ndir = "{tmp_path / "seg"}"\nmin_free_mb = 0\n{segments}\n'
                    f'[daemon]\nstate_dir = "{tmp_path / "state"}"\n{daemon}\n')
    return conf, toml


def start_daemon(conf, toml, cwd, notify_path=None):
    """`python -m recorderd --config TOML`: the real entry point, stderr piped."""
    import os
    import subprocess
    import sys
    env = {**os.environ, "ALSA_CONFIG_PATH": str(conf), "PYTHONPATH": str(REPO)}
    if notify_path:
        env["NOTIFY_SOCKET"] = notify_path
    return subprocess.Popen([sys.executable, "-m", "recorderd", "--config", str(toml)],
                            env=env, stderr=subprocess.PIPE, cwd=cwd)


def open_fifo_writer(fifo, proc, timeout=10.0):
    """The FIFO's writing end once the daemon has opened it, blocking, one page of pipe buffer."""
    import fcntl
    import os
    import time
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


def feed_fifo(fd, start, seconds, *, period, rate, stop=None):
    """Write whole periods of the ramp in real time for `seconds` (or until `stop` is set);
    returns frames written. A reader that went away ends it (the write fails)."""
    import os
    import time
    t0, k = time.monotonic(), 0
    while time.monotonic() - t0 < seconds and not (stop is not None and stop.is_set()):
        try:
            os.write(fd, ramp(period, start + k * period))
        except OSError:  # BrokenPipeError: the daemon has exited
            break
        k += 1
        lag = t0 + k * period / rate - time.monotonic()
        if lag > 0:
            time.sleep(lag)
    return k * period


def collecting_decoder(monkeypatch, got, wrap_feed=None):
    """LiveDecoder whose frames go to the list `got` (wire bytes); `wrap_feed(live, feed)`
    may replace its decoder's feed."""
    import recorderd.live as live

    class Sink:
        def send_many(self, wires):
            got.extend(wires)

        def close(self):
            pass
    orig = live.LiveDecoder.__init__

    def init(self, *a, **kw):
        orig(self, *a, **kw, outputs=Sink())
        if wrap_feed:
            self.decoder.feed = wrap_feed(self, self.decoder.feed)
    monkeypatch.setattr(live.LiveDecoder, "__init__", init)
