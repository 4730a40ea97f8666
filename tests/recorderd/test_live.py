"""End to end: the daemon on a rendered take (real pyalsaaudio through a file PCM) decodes on
the device and sends frames over UDP and over a pty; `mocap receive` on each writes the
directions CSV; both equal `mocap orient --session S --dynamic none` on the same WAV (same
decoder and calibration), and the recorded segments decode to the same frames."""
from __future__ import annotations

import os
import select
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from processing.cli import main as mocap
from processing.decode import decode_files
from processing.directions import read_directions
from processing.wav import read_info
from processing.core.wire import UNIT_SCALE
from recorderd.service import Service
from recorderd_helpers import SHARED, collecting_decoder, segments

TAKE = SHARED / "takes" / "board7_take_raise_slow.wav"
RANGE = SHARED / "takes" / "board7_range.wav"


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    """board.toml from the range recording, session.toml and the reference directions."""
    if not TAKE.is_file():
        pytest.skip("../shared/data/takes not present")
    d = tmp_path_factory.mktemp("cal")
    py = [sys.executable, "-m", "processing.cli"]
    subprocess.run(py + ["calibrate-range", str(RANGE), "-o", str(d / "board.toml")],
                   check=True, capture_output=True)
    subprocess.run(py + ["orient", str(TAKE), "--range", str(d / "board.toml"),
                         "-o", str(d / "first.csv"), "--session-out", str(d / "session.toml")],
                   check=True, capture_output=True)
    subprocess.run(py + ["orient", str(TAKE), "--range", str(d / "board.toml"), "--session",
                         str(d / "session.toml"), "--dynamic", "none", "-o", str(d / "ref.csv")],
                   check=True, capture_output=True)
    return d


def _free_udp_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _bound(port):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind(("127.0.0.1", port))
        return False
    except OSError:
        return True
    finally:
        s.close()


def _forward(src_fd, dst_fd, stop):
    """Copy one pty's master to another's: the 'cable' between daemon and receiver."""
    while not stop.is_set():
        if select.select([src_fd], [], [], 0.05)[0]:
            os.write(dst_fd, os.read(src_fd, 4096))


def test_end_to_end_udp_and_serial(calibrated, alsa_file_pcm, make_config, tmp_path, monkeypatch):
    import recorderd.live as live
    monkeypatch.setattr(live, "QUEUE_S", 60.0)  # the file PCM runs faster than real time
    info = read_info(TAKE)
    with open(TAKE, "rb") as f:
        f.seek(info.data_offset)
        raw = f.read(info.n_frames * info.frame_bytes)
    dev = alsa_file_pcm(raw + bytes(8192 * info.frame_bytes), "take")
    m_a, s_a = os.openpty()  # daemon side
    m_b, s_b = os.openpty()  # receiver side
    stop = threading.Event()
    fwd = threading.Thread(target=_forward, args=(m_a, m_b, stop), daemon=True)
    fwd.start()
    port = _free_udp_port()
    out_u, out_s = tmp_path / "udp.csv", tmp_path / "serial.csv"
    # the UDP receiver in its own process, as on the desktop: the daemon here runs faster than
    # real time and a receiver sharing its interpreter would fall behind the bursts
    udp_rx = subprocess.Popen([sys.executable, "-m", "processing.cli", "receive", "--udp",
                               f"127.0.0.1:{port}", "--idle", "5.0", "-o", str(out_u)],
                              stdout=subprocess.PIPE, text=True)
    rx = [threading.Thread(target=mocap, args=(
        ["receive", "--serial", os.ttyname(s_b), "--idle", "5.0", "-o", str(out_s)],))]
    for t in rx:
        t.start()
    end = time.monotonic() + 10
    while not _bound(port) and time.monotonic() < end:
        time.sleep(0.01)
    time.sleep(0.2)  # the serial receiver opens its port
    cfg = make_config(capture={"device": dev, "period_frames": 1024},
                      segments={"max_duration_s": 5.0},
                      decode={"enabled": True, "pose_calibration": str(calibrated / "session.toml"),
                              "send_late_frames": True},  # all of them, to compare
                      output={"udp": [f"127.0.0.1:{port}"], "serial": os.ttyname(s_a)})
    svc = Service(cfg, max_frames=info.n_frames)
    assert svc.run() == 0
    for t in rx:
        t.join(30)
    assert udp_rx.wait(30) == 0 and "0 lost, 0 corrupt" in udp_rx.stdout.read()
    stop.set()
    fwd.join(2)
    for fd in (m_a, s_a, m_b, s_b):
        os.close(fd)
    ref = read_directions(calibrated / "ref.csv")
    assert len(ref.seq) > 600
    for out in (out_u, out_s):
        got = read_directions(out)
        assert np.array_equal(got.seq, ref.seq), out.name  # every frame, none lost
        assert np.abs(got.time_s - ref.time_s).max() <= 1 / 48000 / 256 + 1e-6
        assert np.abs(got.direction - ref.direction).max() <= 1 / UNIT_SCALE
        assert np.abs(np.abs(got.quat) - np.abs(ref.quat)).max() <= 1 / UNIT_SCALE
    # the segments hold the take byte for byte and decode to the same frames as the WAV
    segs = segments(tmp_path / "segments")
    assert len(segs) == 3
    fr_seg, _, _ = decode_files([str(p) for p in segs])
    fr_wav, _, _ = decode_files([str(TAKE)])
    assert fr_seg.equals(fr_wav)
    assert svc.live.status().frames_sent == len(fr_wav)


def test_decoding_on_the_device_loads_no_scipy(calibrated):
    """The daemon's memory budget (60 MB) has no room for scipy: a session's frames, from
    WAV samples to wire bytes, and a pose calibration, in a fresh interpreter with only
    the device's imports."""
    start = read_info(TAKE).data_offset
    code = f"""
import sys
import numpy as np
from recorderd.config import parse_config
from recorderd.live import load_calibration, frame_payload, to_float
from processing.core.wire import FrameEncoder
from processing.core.decoder import DecoderSettings, StreamDecoder
cfg = parse_config({{"decode": {{"enabled": True, "pose_calibration": {str(calibrated / "session.toml")!r}}}}})
cal = load_calibration(cfg)
raw = open({str(TAKE)!r}, "rb").read()[{start}:]
dec, enc, n, parts = StreamDecoder(DecoderSettings(48000)), FrameEncoder(48000), 0, []
for i in range(0, len(raw) - 16384, 16384):
    fr = dec.feed(to_float(raw[i:i + 16384], "S16_LE", 2))
    if len(fr):
        n += len(enc.encode_frames(**frame_payload(fr, cal, 48000)))
        parts.append(fr[fr.good])
# and a pose calibration on the device, as LiveDecoder._pose_step does it
from processing.core.frames import Frames
from processing.core.poses import calibrate_poses, find_poses
buf = Frames.concat(parts)
f = cal.range.apply(buf.values)
a, b = find_poses(buf.time_s, buf.seq, f)
calibrate_poses(buf.time_s, f, a, b)
heavy = sorted({{m.split(".")[0] + "." + m.split(".")[1] for m in sys.modules if m.startswith("scipy.")}})
print(cal.payload, n, heavy)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    payload, n, heavy = out.stdout.split(" ", 2)
    assert payload == "directions" and int(n) > 600 and heavy.strip() == "[]", out.stdout


def _take(n=None):
    info = read_info(TAKE)
    n = n or info.n_frames  # 12.8 s
    with open(TAKE, "rb") as f:
        f.seek(info.data_offset)
        return n, f.read(n * 4)


def _reference(n):
    from processing.core.decoder import DecoderSettings, decode
    from processing.wav import read_wav
    return decode(read_wav(TAKE)[1][:n], DecoderSettings(48000))  # the same audio at once


def _real_time(fifo, raw, period):
    """A thread writing raw into the FIFO one period at a time, in real time."""
    def feed():
        fd = os.open(fifo, os.O_RDWR)  # never waits for the reader
        t0, step = time.monotonic(), period * 4
        data = raw + bytes(8 * step)
        for k, i in enumerate(range(0, len(data), step)):
            os.write(fd, data[i:i + step])
            time.sleep(max(0.0, t0 + (k + 1) * period / 48000 - time.monotonic()))
        time.sleep(0.5)
        os.close(fd)
    th = threading.Thread(target=feed, daemon=True)
    th.start()
    return th


def test_raw_frames_without_a_session(alsa_file_pcm, make_config, monkeypatch):
    """Raw frames, every one of them (decode.send_late_frames), equal the batch decoder's."""
    import recorderd.live as live
    from processing.receive import Receiver
    if not TAKE.is_file():
        pytest.skip("../shared/data/takes not present")
    monkeypatch.setattr(live, "QUEUE_S", 60.0)  # the file PCM runs faster than real time
    n, raw = _take()
    dev = alsa_file_pcm(raw + bytes(8192 * 4), "take")
    got = []
    cfg = make_config(capture={"device": dev}, decode={"enabled": True, "send_late_frames": True})
    collecting_decoder(monkeypatch, got)
    svc = Service(cfg, max_frames=n)
    svc.run()
    rxr = Receiver(datagrams=True)
    for w in got:
        rxr.feed(w)
    fr, ref = rxr.raw_frames(), _reference(n)
    assert svc.live.frames_late == 0 and svc.live.frames_sent == len(ref)
    assert rxr.hello.payload == "raw" and np.array_equal(fr.seq, ref.seq)
    assert np.abs(fr.values - ref.values).max() <= 0.5 / 8192 + 1e-9


def test_live_outputs_skip_the_start_up_backlog_and_a_stall(alsa_file_pcm, make_config, tmp_path,
                                                            monkeypatch):
    """In real time, default settings: the frames of the audio held while the decoder
    acquired (about 4 s here: acquisition, then the first 3 s of frames held while the
    polarity is weighed, docs/DECODER.md "4. Polarity") are not sent, nor
    those of the periods that queued while decoding stalled for 0.5 s; every other frame
    is, equal to the batch decoder's."""
    from processing.receive import Receiver
    if not TAKE.is_file():
        pytest.skip("../shared/data/takes not present")
    n, raw = _take()
    period = 4096  # the default
    fifo = tmp_path / "in.fifo"
    os.mkfifo(fifo)
    dev = alsa_file_pcm(fifo, "live")
    stalled = []

    def stall_once(lv, feed):
        def slow(block):
            if not stalled and lv._fed > 10.5 * 48000:
                stalled.append(lv._fed)
                time.sleep(0.5)
            return feed(block)
        return slow
    got = []
    collecting_decoder(monkeypatch, got, stall_once)
    cfg = make_config(capture={"device": dev}, decode={"enabled": True})
    assert cfg.capture.period_frames == period

    th = _real_time(fifo, raw, period)
    svc = Service(cfg, max_frames=n // period * period)
    svc.run()
    th.join(10)
    rxr = Receiver(datagrams=True)
    for w in got:
        rxr.feed(w)
    fr, ref = rxr.raw_frames(), _reference(n // period * period)
    assert stalled and svc.live.frames_late + svc.live.frames_sent == len(ref)
    sent = np.isin(ref.seq, fr.seq)
    assert np.array_equal(ref.seq[sent], fr.seq)
    assert np.abs(fr.values - ref.values[sent]).max() <= 0.5 / 8192 + 1e-9
    t = ref.time_s
    first = t[sent][0]
    assert 3.0 < first < 10.0  # the start-up backlog: a prefix
    missed = t[~sent & (t > first)]  # the stall: a run of frames from just before it
    assert len(missed) > 10 and 10.0 < missed.min() and missed.max() < 11.5
    assert sent[t > 11.5].all()  # and back to live after it


def test_pose_calibration_on_the_device_via_the_control_port(calibrated, alsa_file_pcm, make_config,
                                                             tmp_path, monkeypatch):
    import json

    import recorderd.live as live
    from processing.calibfile import read_session
    from processing.receive import Receiver
    monkeypatch.setattr(live, "QUEUE_S", 60.0)
    info = read_info(TAKE)
    with open(TAKE, "rb") as f:
        f.seek(info.data_offset)
        raw = f.read(info.n_frames * 4)
    dev = alsa_file_pcm(raw + bytes(8192 * 4), "take")
    port = _free_udp_port()
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(0.1)
    r = Receiver(datagrams=True)
    done = threading.Event()

    def listen():  # as a receiver would: read while the daemon sends
        while not done.is_set():
            try:
                r.feed(rx.recv(4096))
            except socket.timeout:
                pass
    th = threading.Thread(target=listen)
    th.start()
    cfg = make_config(capture={"device": dev},
                      decode={"enabled": True, "range_calibration": str(calibrated / "board.toml"),
                              "send_late_frames": True},  # faster than real time: all are late
                      output={"udp": [f"127.0.0.1:{rx.getsockname()[1]}"]},
                      control={"port": port})
    replies = []

    def on_status(st):
        if not replies:
            c = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            c.settimeout(3)
            c.sendto(b"calibrate", ("127.0.0.1", port))
            replies.append(json.loads(c.recv(4096)))
            c.sendto(b"bogus", ("127.0.0.1", port))
            replies.append(json.loads(c.recv(4096)))
            c.close()
    svc = Service(cfg, max_frames=info.n_frames, on_status=on_status)
    svc.run()
    assert replies[0]["ok"] and "pose A" in replies[0]["pose"]
    assert not replies[1]["ok"] and "unknown request 'bogus'" in replies[1]["error"]
    assert svc.live.pose_result.startswith("done"), svc.live.pose_result
    _, mine, _ = read_session(tmp_path / "state" / "pose.toml")
    _, desk, _ = read_session(calibrated / "session.toml")
    for a, b in zip(mine, desk):  # the same mountings as the desktop found, within half a degree
        cosang = (np.trace(a.T @ b) - 1) / 2
        assert np.degrees(np.arccos(min(1.0, cosang))) < 0.5
    time.sleep(0.3)
    done.set()
    th.join()
    rx.close()
    assert r.hello.payload == "directions" and r.frames[0].values is not None
    assert r.frames[-1].direction is not None  # raw until calibrated, directions after


def test_reload_moves_the_frames_to_new_outputs_and_survives_a_bad_name(alsa_file_pcm, tmp_path,
                                                                        monkeypatch, caplog):
    """SIGHUP mid-take: the frames go to the UDP destination the file names now. A name
    that does not resolve (no network yet) is retried, never fatal: decoding goes on."""
    import logging

    import recorderd.live as live
    from recorderd.config import load_config
    from processing.core.wire import FrameDecoder
    if not TAKE.is_file():
        pytest.skip("../shared/data/takes not present")
    n, raw = _take()
    fifo = tmp_path / "in.fifo"
    os.mkfifo(fifo)
    dev = alsa_file_pcm(fifo, "live")
    rx = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2)]
    for s in rx:
        s.bind(("127.0.0.1", 0))
        s.setblocking(False)
    toml = tmp_path / "recorderd.toml"

    def write(udp):
        toml.write_text(f'[capture]\ndevice = "{dev}"\n[segments]\ndir = "{tmp_path / "seg"}"\n'
                        f'min_free_mb = 0\n[daemon]\nstate_dir = "{tmp_path / "state"}"\n'
                        f'[decode]\nenabled = true\nsend_late_frames = true\n'
                        f'[output]\nudp = {udp}\n')
    write(f'["127.0.0.1:{rx[0].getsockname()[1]}"]')
    svc = Service(load_config(toml), max_frames=n // 4096 * 4096)
    steps = []
    orig_emit = live.LiveDecoder._emit

    def emit(self, fr, st):  # on the decoder's thread: once frames flow, change the file
        orig_emit(self, fr, st)
        for at, udp in ((600, '["no-such-host.invalid:9"]'),
                        (660, f'["127.0.0.1:{rx[1].getsockname()[1]}"]')):
            if self.frames_sent >= at and at not in steps:
                steps.append(at)
                write(udp)
                svc.request_reload()
    monkeypatch.setattr(live.LiveDecoder, "_emit", emit)
    th = _real_time(fifo, raw, 4096)
    with caplog.at_level(logging.WARNING, logger="recorderd.sinks"):
        assert svc.run() == 0
    th.join(10)
    seqs = []
    for s in rx:
        dec, mine = FrameDecoder(synced=True), []
        while True:
            try:
                mine += [m.seq for m in dec.feed(s.recv(4096)) if hasattr(m, "seq")]
            except BlockingIOError:
                break
        seqs.append(mine)
        s.close()
    assert steps == [600, 660] and seqs[0] and seqs[1] and svc.live.frames_sent > 0
    assert max(seqs[0]) < min(seqs[1])  # moved, not copied
    assert any("no-such-host.invalid" in r.getMessage() for r in caplog.records)
    assert not svc.live.is_alive() and svc.live.frames_late == 0


def test_auto_pose_calibration_at_the_start_of_a_take(calibrated, alsa_file_pcm, make_config,
                                                      tmp_path, monkeypatch):
    """decode.auto_pose_calibration: the take opens with poses A and B; the device finds
    them without being asked, stores the session and switches to directions frames."""
    import recorderd.live as live
    from processing.calibfile import read_session
    monkeypatch.setattr(live, "QUEUE_S", 60.0)
    n, raw = _take()
    dev = alsa_file_pcm(raw + bytes(8192 * 4), "take")
    got = []
    collecting_decoder(monkeypatch, got)
    cfg = make_config(capture={"device": dev},
                      decode={"enabled": True, "auto_pose_calibration": True, "send_late_frames": True,
                              "range_calibration": str(calibrated / "board.toml")})
    svc = Service(cfg, max_frames=n)
    assert svc.run() == 0
    assert svc.live.pose_result.startswith("done"), svc.live.pose_result
    _, mine, _ = read_session(tmp_path / "state" / "pose.toml")
    _, desk, _ = read_session(calibrated / "session.toml")
    for a, b in zip(mine, desk):  # the mountings the desktop finds, within half a degree
        assert np.degrees(np.arccos(min(1.0, (np.trace(a.T @ b) - 1) / 2))) < 0.5
    assert svc.live.cal.payload == "directions"


def test_a_control_port_that_cannot_bind_does_not_stop_the_recording(alsa_file_pcm, make_config,
                                                                     caplog):
    """control.bind names an interface that is not up yet: one error line, and recording."""
    dev = alsa_file_pcm(bytes(48000 * 4), "silence")
    cfg = make_config(capture={"device": dev}, control={"bind": "no-such-host.invalid", "port": 9})
    svc = Service(cfg, max_frames=24000)
    assert svc.run() == 0
    assert svc.control is None and svc.writer.status().frames_written == 24000
    assert any('control.bind "no-such-host.invalid"' in r.getMessage() for r in caplog.records)


def test_no_device_and_no_segments_dir_yet_keeps_retrying(make_config, tmp_path, monkeypatch):
    """Boot with the USB sound card not plugged in and the segments directory not made yet:
    the daemon waits for the device (status says why), it does not exit."""
    monkeypatch.setenv("ALSA_CONFIG_PATH", str(tmp_path / "none.conf"))
    (tmp_path / "none.conf").write_text("")
    cfg = make_config(capture={"device": "nosuchcard", "reopen_max_s": 0.1},
                      segments={"dir": str(tmp_path / "not" / "yet")})
    seen = []
    svc = Service(cfg, on_status=seen.append)
    threading.Timer(1.5, svc.request_stop).start()
    assert svc.run() == 0
    assert seen and 'capture device "nosuchcard"' in seen[0].error and seen[0].free_mb > 0


class _NoOutputs:
    def send_many(self, wires):
        pass

    def close(self):
        pass


def test_no_sync_while_the_signal_is_gone(make_config):
    """The jack pulled mid-take (silence on both channels): the decoder's own state keeps its
    last lock through the silence, but no locked frame comes out, so the status says no sync
    (the LED's 'no sync' blink, health no_sync) until the board's signal is back."""
    from recorderd.capture import Granted
    from recorderd.live import LiveDecoder
    if not TAKE.is_file():
        pytest.skip("../shared/data/takes not present")
    period, fb = 4096, 4
    _, raw = _take(48000 * 10)

    lv = LiveDecoder(make_config(decode={"enabled": True}), Granted("x", 48000, 2, "S16_LE", period,
                                                                     4 * period), outputs=_NoOutputs())
    lv.start()

    def play(data):  # one period at a time, each decoded before the next (nothing skipped)
        for i in range(0, len(data) - period * fb + 1, period * fb):
            fed = lv._fed
            lv.put(data[i:i + period * fb])
            end = time.monotonic() + 10
            while lv._fed == fed and time.monotonic() < end:
                time.sleep(0.001)
        return lv.status().locked
    try:
        assert play(raw[:48000 * 6 * fb]) is True  # acquired and locked
        assert play(bytes(48000 * 3 * fb)) is False  # 3 s of nothing on the line-in
        assert play(raw[48000 * 6 * fb:]) is True  # the signal is back
    finally:
        lv.close()


def test_status_never_reads_the_decoder_from_another_thread(make_config):
    """The service asks for the status from its own thread while the decoder's thread decodes:
    read mid-change, the decoder's state had the lock measured but no track yet (status()
    raised AttributeError) or a track not yet locked (a false 'no sync' at every start)."""
    from recorderd.capture import Granted
    from recorderd.live import LiveDecoder
    lv = LiveDecoder(make_config(decode={"enabled": True}), Granted("x", 48000, 2, "S16_LE", 4096,
                                                                     16384), outputs=_NoOutputs())
    mine = threading.get_ident()
    real = lv.decoder.status

    def only_from_the_decoders_thread():
        assert threading.get_ident() != mine, "decoder read from the caller's thread"
        return real()
    lv.decoder.status = only_from_the_decoders_thread
    assert lv.status().locked is None  # acquiring
    lv.start()
    lv.put(bytes(4096 * 4))
    lv.close()  # the decoder's thread reads it at the end: silence, no sync found
    assert lv.status().locked is False
