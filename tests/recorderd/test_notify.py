"""sd_notify against a test socket: READY once the first period is on disk, WATCHDOG only while
audio arrives, STATUS lines, RELOADING/READY on reload, STOPPING at the end; the status hook."""
from __future__ import annotations

import json
import threading
import time

from recorderd.errors import CaptureError
from recorderd.sdnotify import Notifier
from recorderd.service import Service
from recorderd.status import Health
from pcm_doubles import FakeClock, fake_factory
from test_disk import Pacing


def test_notify_sequence(notify_socket, make_config, tmp_path, monkeypatch):
    monkeypatch.setenv("WATCHDOG_USEC", "100000")  # ping every 50 ms
    clock = FakeClock()
    factory, _ = fake_factory(clock, {120: ("error", None)})  # the device vanishes after 120 reads
    pcm = Pacing(factory, {})
    opened = []

    def maybe(cfg):
        opened.append(time.monotonic())
        if len(opened) > 1:
            raise CaptureError("capture device gone")
        return pcm(cfg)
    status_file = tmp_path / "status.json"
    cfg = make_config(capture={"period_frames": 480, "reopen_max_s": 0.1},
                      daemon={"status_file": str(status_file)})
    seen = []
    svc = Service(cfg, pcm_factory=maybe, on_status=seen.append)
    svc.capture._clock = clock
    threading.Timer(0.15, svc.request_reload).start()
    threading.Timer(1.6, svc.request_stop).start()
    t0 = time.monotonic()
    assert svc.run() == 0
    msgs = notify_socket()
    first = [i for i, m in enumerate(msgs) if m.startswith("READY=1")][0]
    assert "STATUS=recording, segment take-" in msgs[first]  # ready: a segment has data
    pings = [i for i, m in enumerate(msgs) if m == "WATCHDOG=1"]
    assert pings and pings[0] > first
    reload = msgs.index(next(m for m in msgs if m.startswith("RELOADING=1")))
    assert msgs[reload + 1] == "READY=1" and "MONOTONIC_USEC=" in msgs[reload]
    assert msgs[-1] == "STOPPING=1" or "STOPPING=1" in msgs[-3:]
    # audio stopped after ~0.25 s (120 reads x 2 ms); for the second after that: no pings
    gone = opened[1]  # the first attempt to reopen: no audio since just before it
    timed = notify_socket(with_times=True)
    assert [t for t, m in timed if m == "WATCHDOG=1" and t > gone + 0.06] == []
    assert len([t for t, m in timed if m == "WATCHDOG=1" and t < gone]) >= 2
    assert any(s.health is Health.ERROR for s in seen) and "capture device gone" in seen[-1].error
    st = json.loads(status_file.read_text())
    assert st["health"] in ("error", "stopping") and st["overruns"] == 0
    assert time.monotonic() - t0 < 2.5 and gone - t0 < 1.0


def test_notify_abstract_socket_and_no_socket():
    n = Notifier({"NOTIFY_SOCKET": "@recorderd-test-nobody-listens"})
    assert n.enabled and n.send("READY=1") is False  # nobody listening: not fatal
    assert Notifier({}).send("READY=1") is False
    assert Notifier({"WATCHDOG_USEC": "2000000"}).watchdog_interval_s == 1.0
    assert Notifier({"WATCHDOG_USEC": "2000000", "WATCHDOG_PID": "1"}).watchdog_interval_s is None


def test_reload_while_waiting_for_the_card_does_not_send_ready(notify_socket, make_config):
    """SIGHUP before the first audio (no sound card yet): the reload happens, but READY=1 is
    not sent, which would tell systemd the service is up while nothing records."""
    opened = []

    def absent(cfg):
        opened.append(1)
        if len(opened) == 2:
            svc.request_reload()  # as SIGHUP would, between two attempts to open
        if len(opened) == 4:
            svc.request_stop()
        raise CaptureError("capture device absent")
    cfg = make_config(capture={"reopen_max_s": 0.1})
    svc = Service(cfg, pcm_factory=absent)
    svc._reload_config = lambda: opened.append("reloaded")
    assert svc.run() == 0
    msgs = notify_socket()
    assert "reloaded" in opened
    assert not [m for m in msgs if m.startswith(("READY=1", "RELOADING=1"))], msgs
