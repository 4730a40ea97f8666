"""The outputs: framed messages over a pty with pyserial (bursts, corruption, a vanished or
replugged adapter) and UDP over loopback."""
from __future__ import annotations

import os
import select
import socket

from processing.core.wire import FrameDecoder
from recorderd.sinks import SerialSink, UdpSink
from wire_samples import ENC, HELLO, corrupted_stream, directions_frame


def test_a_burst_larger_than_the_backlog_reaches_a_pty_whole(pty_pair):
    """The frames held while the decoder acquired leave at once: one send_many of
    many kilobytes loses nothing the line can take."""
    master, path, _ = pty_pair
    sink = SerialSink(path, 115200)
    wires = [ENC.encode(directions_frame(i)) for i in range(120)]  # ~12 kB
    dec, got = FrameDecoder(), []

    def reader():
        while select.select([master], [], [], 0.5)[0]:
            got.extend(dec.feed(os.read(master, 65536)))
    import threading
    th = threading.Thread(target=reader)
    th.start()
    sink.send_many(wires)
    th.join()
    sink.close()
    assert [f.seq for f in got] == list(range(120)) and sink.stats().dropped == 0


def test_serial_over_pty_with_injected_corruption(pty_pair):
    master, path, _ = pty_pair
    wire, damaged = corrupted_stream(seed=11)
    sink = SerialSink(path, 115200)
    dec, got = FrameDecoder(), []
    sent = 0
    while sent < len(wire) or select.select([master], [], [], 0.2)[0]:
        if sent < len(wire):
            sink._pending += wire[sent:sent + 300]  # raw bytes: the damage is already in them
            sink.flush()
            sent += 300
        while select.select([master], [], [], 0.01)[0]:
            got += dec.feed(os.read(master, 4096))
    sink.close()
    # the sink opens with a delimiter, so even message 0 arrives whole
    assert [f.seq for f in got] == [s for s in range(200) if s not in damaged]


def test_serial_sink_survives_a_vanished_port(tmp_path):
    now = [0.0]
    sink = SerialSink(str(tmp_path / "ttyUSB9"), 115200, clock=lambda: now[0])  # not there:
    sink.send(ENC.encode(HELLO))  # counted, not raised
    assert sink.stats().dropped == 1
    m, s = os.openpty()
    sink.url = os.ttyname(s)
    now[0] += 1.0  # past the first wait
    sink.send(ENC.encode(HELLO))
    assert sink.stats().sent == 1
    os.close(s)
    os.close(m)  # the adapter is pulled: writes fail, the sink closes and will retry
    for _ in range(3):
        sink.send(ENC.encode(HELLO))
    assert sink.stats().errors + sink.stats().dropped >= 1


def test_udp_loopback():
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(2)
    sink = UdpSink((f"127.0.0.1:{rx.getsockname()[1]}", "127.0.0.1:9"))
    for i in range(50):
        sink.send(ENC.encode(directions_frame(i)))
    got = []
    for _ in range(50):
        got += FrameDecoder(synced=True).feed(rx.recv(2048))  # one message per datagram
    assert [f.seq for f in got] == list(range(50))
    sink.close()
    rx.close()


def test_serial_sink_reopens_a_replugged_adapter(tmp_path):
    """The adapter is pulled (its pty goes away) and plugged back (a new one at the same
    path, as udev's by-id link would): the sink counts what it could not send, retries
    with backoff, and messages flow on the new port."""
    now = [0.0]
    link = tmp_path / "ttyUSB0"
    m1, s1 = os.openpty()
    link.symlink_to(os.ttyname(s1))
    sink = SerialSink(str(link), 115200, clock=lambda: now[0])
    sink.send(ENC.encode(directions_frame(1)))
    assert FrameDecoder().feed(os.read(m1, 4096))[0].seq == 1
    os.close(s1)
    os.close(m1)  # pulled: the next writes fail
    for i in range(2, 5):
        sink.send(ENC.encode(directions_frame(i)))
    st = sink.stats()
    assert st.errors >= 1 and st.dropped >= 1
    m2, s2 = os.openpty()
    link.unlink()
    link.symlink_to(os.ttyname(s2))  # plugged back in
    now[0] += 30.0  # past the longest backoff
    sink.send(ENC.encode(directions_frame(5)))
    got = []
    while select.select([m2], [], [], 0.2)[0]:
        got += FrameDecoder().feed(os.read(m2, 4096))
    assert [f.seq for f in got] == [5]  # whole, after the delimiter the sink opens with
    sink.close()
    os.close(s2)
    os.close(m2)


def test_udp_destination_that_fails_is_logged_not_flooded(caplog):
    """Every send to a destination fails (here the broadcast address without SO_BROADCAST; on
    the device, a destination the unit's IPAddressAllow= lacks): said in the log, once, then
    at most once a minute (it was only counted, where nobody could see it)."""
    from pcm_doubles import FakeClock
    clock = FakeClock()
    sink = UdpSink(("255.255.255.255:9",), clock=clock)
    for i in range(40):
        sink.send(ENC.encode(directions_frame(i)))
    assert sink.errors == 40

    def said():
        return [r.getMessage() for r in caplog.records if "failed" in r.getMessage()]
    assert len(said()) == 1 and '"255.255.255.255:9": 1 send(s) failed' in said()[0], said()
    clock.t += 61
    for i in range(40):
        sink.send(ENC.encode(directions_frame(i)))
    assert len(said()) == 2 and "40 send(s) failed" in said()[1]
    sink.close()
