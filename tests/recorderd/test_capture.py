"""Overruns and device errors at the Capture boundary: a PCM double (pcm_doubles.py) that
returns -EPIPE on a clock it controls, so the loss the daemon measures can be checked against
the truth."""
from __future__ import annotations

import pytest

from recorderd.capture import Capture
from recorderd.config import CaptureConfig
from recorderd.errors import CaptureError
from recorderd.service import Service

from pcm_doubles import RATE, FakeClock, fake_factory
from recorderd_helpers import frame_index, joined, ramp, sidecars


def test_overrun_measured_exactly():
    clock = FakeClock()
    cfg = CaptureConfig(period_frames=480)
    factory, _ = fake_factory(clock, {3: ("xrun", 1234)})
    cap = Capture(cfg, pcm_factory=factory, clock=clock)
    cap.open()
    got = [cap.read() for _ in range(6)]
    assert [lost for _, lost in got] == [0, 0, 0, 0, 1234, 0]
    assert got[3][0] == b""
    assert frame_index(got[4][0])[0] == 3 * 480 + 1234
    assert cap.delivered == 5 * 480 + 1234


def test_overrun_gives_silence_of_the_right_length_and_a_sidecar_entry(make_config, tmp_path):
    clock = FakeClock()
    factory, _ = fake_factory(clock, {5: ("xrun", 3000), 20: ("xrun", 77)})
    cfg = make_config(capture={"period_frames": 400}, segments={"max_duration_s": 0.1})
    svc = Service(cfg, pcm_factory=factory, max_frames=12_000)
    svc.capture._clock = clock
    svc.run()
    d = tmp_path / "segments"
    got = frame_index(joined(d))
    want = frame_index(ramp(12_000))
    lost = [(5 * 400, 3000), (5 * 400 + 3000 + 14 * 400, 77)]
    for start, n in lost:
        want[start:start + n] = 0
    assert len(got) == 12_000 and (got == want).all()
    entries = [(s["first_frame"] + o["frame"], o["frames"]) for s in sidecars(d) for o in s["overruns"]]
    # frames 2000..4999 straddle the 4800-frame segment boundary: one entry on each side
    assert sum(n for _, n in entries) == 3077
    assert entries[0] == (2000, 2800) and entries[1] == (4800, 200)
    assert all(o["stream_frame"] == s["first_frame"] + o["frame"] for s in sidecars(d) for o in s["overruns"])
    assert svc.status.overruns == 2 and svc.status.overrun_frames == 3077


def test_vanished_device_is_reopened_and_the_gap_is_silence(make_config, tmp_path):
    clock = FakeClock()
    factory, pos = fake_factory(clock, {4: ("error", None)})
    opened = []

    def counting(cfg):
        opened.append(1)
        clock.t += 0.5  # the device was away half a second
        pos["frame"] += RATE // 2
        return factory(cfg)
    cfg = make_config(capture={"period_frames": 1000, "reopen_max_s": 0.1})
    svc = Service(cfg, pcm_factory=counting, max_frames=40_000)
    svc.capture._clock = clock
    assert svc.run() == 0
    got = frame_index(joined(tmp_path / "segments"))
    assert len(opened) == 2 and len(got) == 40_000
    # first open also advanced the fake stream by RATE/2 before reading began
    assert (got[:4000] == frame_index(ramp(4000, RATE // 2))).all()
    assert (got[4000:4000 + RATE // 2] == 0).all()
    assert got[4000 + RATE // 2] == RATE // 2 + 4000 + RATE // 2


def test_granted_rate_differs_is_an_error():
    clock = FakeClock()
    factory, _ = fake_factory(clock, {}, rate=44100)
    cap = Capture(CaptureConfig(device="hw:9"), pcm_factory=factory, clock=clock)
    with pytest.raises(CaptureError, match=r'"hw:9" granted rate_hz 44100, configured capture.rate_hz = 48000'):
        cap.open()


def test_real_alsa_granted_format_is_checked(alsa_file_pcm):
    dev = alsa_file_pcm(ramp(1000))
    cap = Capture(CaptureConfig(device=dev, format="S24_3LE", period_frames=100))
    g = cap.open()  # the file plugin grants what it is asked; the check passes and reports it
    assert (g.rate_hz, g.format, g.period_frames) == (48000, "S24_3LE", 100)
    cap.close()


def test_unknown_alsa_device_is_one_line(alsa_file_pcm):
    alsa_file_pcm(ramp(10))
    with pytest.raises(CaptureError, match=r'capture device "nosuch": cannot open'):
        Capture(CaptureConfig(device="nosuch")).open()


def test_interrupted_read_is_read_again_and_nothing_is_lost(caplog):
    clock = FakeClock()
    factory, _ = fake_factory(clock, {2: ("eintr", None), 3: ("eintr", None)})
    cap = Capture(CaptureConfig(period_frames=480), pcm_factory=factory, clock=clock)
    cap.open()
    with caplog.at_level("INFO", "recorderd.capture"):
        got = [cap.read() for _ in range(7)]
    assert cap.is_open and [lost for _, lost in got] == [0] * 7
    assert [len(d) for d, _ in got] == [1920, 1920, 0, 1920, 0, 1920, 1920]  # nothing came twice
    assert (frame_index(b"".join(d for d, _ in got)) == range(5 * 480)).all()
    assert cap.interrupted == 2 and "interrupted by a signal" in caplog.text
