"""The frame protocol: round trips, resynchronisation after corruption (pure and over a pty
with pyserial), UDP over loopback, and the serial budget."""
from __future__ import annotations

import math
import os
import random
import select
import socket

from hypothesis import given, settings, strategies as st

from recorderd.frames import (CLIPPED, LOCKED, UNIT_SCALE, Frame, FrameDecoder, FrameEncoder, Hello,
                              cobs_decode, cobs_encode)
from recorderd.sinks import SerialSink, UdpSink

ENC = FrameEncoder(48000)


def unit(rng):
    v = [rng.gauss(0, 1) for _ in range(3)]
    n = math.sqrt(sum(c * c for c in v))
    return tuple(c / n for c in v)


def quat(rng):
    v = [rng.gauss(0, 1) for _ in range(4)]
    n = math.sqrt(sum(c * c for c in v))
    return tuple(c / n for c in v)


def directions_frame(seq, rng=random.Random(1)):
    return Frame(seq=seq, sample_index=seq * 800 + 17, time_s=(seq * 800 + 17 + rng.random()) / 48000,
                 flags=LOCKED, direction=tuple(unit(rng) for _ in range(5)),
                 quat=tuple(quat(rng) for _ in range(5)), dyn=tuple(rng.uniform(0, 2) for _ in range(5)))


HELLO = Hello(stream="take-20261213T010000Z", sensors=("l_upperarm", "l_forearm", "r_upperarm",
              "r_forearm", "chest"), sample_rate_hz=48000, cycle_hz=60.02, payload="directions",
              calibration="board7:ab12cd34", daemon_version="0.1.0")


@given(st.binary(max_size=600))
def test_cobs_round_trip(data):
    e = cobs_encode(data)
    assert 0 not in e and cobs_decode(e) == data
    assert len(e) <= len(data) + 1 + len(data) // 254


def test_cobs_known_encodings():
    """Examples from the COBS paper's scheme (Cheshire & Baker), delimiter not included."""
    assert cobs_encode(b"\x00") == b"\x01\x01"
    assert cobs_encode(b"\x00\x00") == b"\x01\x01\x01"
    assert cobs_encode(b"\x11\x22\x00\x33") == b"\x03\x11\x22\x02\x33"
    assert cobs_encode(b"\x11\x22\x33\x44") == b"\x05\x11\x22\x33\x44"
    assert cobs_encode(b"\x11\x00\x00\x00") == b"\x02\x11\x01\x01\x01"
    run = bytes(range(1, 256))  # 255 non-zero bytes: a full block, then one of one byte
    assert cobs_encode(run) == b"\xff" + run[:254] + b"\x02" + run[254:]


def test_a_batch_of_frames_encodes_as_each_frame_alone():
    """The device packs a period's frames from arrays; each must be the bytes the
    single-message path gives (NaN, saturation and the carried fraction included)."""
    import numpy as np

    rng = np.random.default_rng(4)
    n = 40
    d = rng.normal(size=(n, 5, 3))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    q = rng.normal(size=(n, 5, 4)) * 0.7  # some components beyond +-1: they saturate
    g = rng.uniform(-1, 5, (n, 5))
    d[3, 2] = q[5, 0] = g[7, 1] = np.nan
    sample = rng.integers(0, 2**40, n)
    t = (sample + rng.uniform(0, 1, n)) / 48000
    t[9] = (sample[9] + 0.9999) / 48000  # rounds up to the next whole sample
    t[11] = np.nan
    seq, flags = rng.integers(0, 2**32, n), rng.integers(0, 16, n)
    batch = ENC.encode_frames(seq, sample, t, flags, direction=d, quat=q, dyn=g)
    alone = [ENC.encode(Frame(int(seq[i]), int(sample[i]), float(t[i]), int(flags[i]),
                              direction=tuple(map(tuple, d[i])), quat=tuple(map(tuple, q[i])),
                              dyn=tuple(g[i]))) for i in range(n)]
    assert batch == alone
    v = rng.uniform(-6, 6, (n, 15))
    v[2, 4] = np.nan
    raw = ENC.encode_frames(seq, sample, t, flags, values=v)
    assert raw == [ENC.encode(Frame(int(seq[i]), int(sample[i]), float(t[i]), int(flags[i]),
                                    values=tuple(v[i]))) for i in range(n)]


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


def close(a, b, tol):
    return all(abs(x - y) <= tol for x, y in zip(a, b))


@settings(max_examples=50)
@given(st.integers(0, 2**32), st.integers(0, 7), st.integers(0, 2**32))
def test_frame_round_trip(seq, flags, seed):
    f = directions_frame(seq, random.Random(seed))
    f = Frame(f.seq, f.sample_index, f.time_s, flags, f.direction, f.quat, f.dyn)
    h, g = FrameDecoder(synced=True).feed(ENC.encode(HELLO) + ENC.encode(f))
    assert (g.seq, g.flags) == (f.seq, flags)
    assert g.sample_index in (f.sample_index, f.sample_index + 1)  # +1: the fraction carried
    # 1/256 sample, plus the float64 precision of a time this far into the stream
    assert abs(g.time_s - f.time_s) <= 0.5 / 256 / 48000 + 4 * math.ulp(f.time_s)
    for k in range(5):
        assert close(g.direction[k], f.direction[k], 0.5 / UNIT_SCALE)
        assert close(g.quat[k], f.quat[k], 0.5 / UNIT_SCALE)
        assert abs(g.dyn[k] - f.dyn[k]) <= 0.5 / 64


def test_raw_frame_and_hello_round_trip():
    raw = Frame(seq=5, sample_index=4000, time_s=4000 / 48000, flags=CLIPPED,
                values=tuple((i - 7) / 10 for i in range(15)))
    dec = FrameDecoder(synced=True)
    h, g = dec.feed(ENC.encode(HELLO) + ENC.encode(raw))
    assert h == HELLO
    assert g.direction is None and close(g.values, raw.values, 0.5 / 8192)


def test_frames_before_a_hello_have_no_time():
    (g,) = FrameDecoder(synced=True).feed(ENC.encode(directions_frame(3)))
    assert g.seq == 3 and math.isnan(g.time_s)


def test_nan_survives_as_nan():
    f = directions_frame(1)
    f = Frame(1, 0, 0.0, 0, ((math.nan,) * 3,) * 5, ((math.nan,) * 4,) * 5, (math.nan,) * 5)
    (g,) = FrameDecoder(synced=True).feed(ENC.encode(f))
    assert all(math.isnan(c) for d in g.direction for c in d) and math.isnan(g.dyn[0])


def corrupted_stream(n=200, seed=3):
    """Wire bytes of n frames with damage on a known set of them; returns (bytes, damaged seqs)."""
    rng = random.Random(seed)
    msgs = [bytearray(ENC.encode(directions_frame(i))) for i in range(n)]
    damaged = set()
    for i in rng.sample(range(1, n - 1), 30):
        kind = rng.choice(["flip", "delete", "insert", "drop_delim", "truncate"])
        m = msgs[i]
        if kind == "flip":
            j = rng.randrange(len(m) - 1)
            m[j] ^= 1 << rng.randrange(8)
            if m[j] == 0:  # a new delimiter: splits into two bad pieces, still only message i
                pass
        elif kind == "delete":
            del m[rng.randrange(len(m) - 1)]
        elif kind == "insert":
            m.insert(rng.randrange(len(m) - 1), rng.randrange(1, 256))
        elif kind == "drop_delim":  # the two messages run together: both lost
            del m[-1]
            damaged.add(i + 1)
        else:  # the line dropped the rest of the message (and its delimiter survived)
            del m[rng.randrange(1, len(m) - 1):-1]
        damaged.add(i)
    return b"".join(msgs), damaged


def test_resync_after_corruption_loses_only_damaged_messages():
    wire, damaged = corrupted_stream()
    dec = FrameDecoder()
    got, i, rng = [], 0, random.Random(9)
    while i < len(wire):  # arbitrary chunking, as a serial read returns
        k = rng.randint(1, 97)
        got += dec.feed(wire[i:i + k])
        i += k
    # message 0 is read only once synchronised: the receiver joined at a delimiter-less start
    assert [f.seq for f in got] == [s for s in range(1, 200) if s not in damaged]
    assert dec.corrupt > 0  # (two messages run together count once)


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


def test_serial_budget_five_sensors_60hz():
    """Bytes on the line for one second at 60 Hz (+ one hello): at most 60 % of 115200 baud 8N1."""
    per_s = sum(len(ENC.encode(directions_frame(10**6 + i))) for i in range(60)) + len(ENC.encode(HELLO))
    line = 115200 / 10  # 8N1: ten bits per byte
    share = per_s / line
    print(f"serial: {per_s} B/s = {100 * share:.1f} % of 115200 baud")
    assert share <= 0.60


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
