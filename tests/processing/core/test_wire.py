"""The frames wire format: round trips, resynchronisation after corruption, the serial budget
(the sinks over a pty and UDP: tests/recorderd/test_sinks.py)."""
from __future__ import annotations

import math
import random

from hypothesis import given, settings, strategies as st

from processing.core.wire import (CLIPPED, POLARITY_UNCERTAIN, UNIT_SCALE, Frame, FrameDecoder,
                                  is_good,
                              cobs_decode, cobs_encode)
from wire_samples import ENC, HELLO, corrupted_stream, directions_frame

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


def test_serial_budget_five_sensors_60hz():
    """Bytes on the line for one second at 60 Hz (+ one hello): at most 60 % of 115200 baud 8N1."""
    per_s = sum(len(ENC.encode(directions_frame(10**6 + i))) for i in range(60)) + len(ENC.encode(HELLO))
    line = 115200 / 10  # 8N1: ten bits per byte
    share = per_s / line
    print(f"serial: {per_s} B/s = {100 * share:.1f} % of 115200 baud")
    assert share <= 0.60



def test_a_datagram_starts_a_message():
    wire = ENC.encode(directions_frame(5))
    dec = FrameDecoder()
    assert dec.feed(wire) == []  # a stream joined halfway: up to the first delimiter is dropped
    dec = FrameDecoder()
    assert [m.seq for m in dec.feed_datagram(wire)] == [5]
    assert [m.seq for m in dec.feed_datagram(b"\x07junk" + wire)] == []  # damaged: counted
    assert dec.corrupt == 1 and [m.seq for m in dec.feed_datagram(wire)] == [5]


def test_a_good_frame_has_only_the_locked_flag():
    assert is_good(1) and not is_good(0)
    assert not is_good(1 | POLARITY_UNCERTAIN) and not is_good(1 | CLIPPED)
    assert not is_good(1 | 1 << 7)  # a bit this receiver does not know: not good either
