"""`mocap receive`: counts lost and corrupt messages, writes the directions CSV of `mocap
orient` (good frames only) or a capture CSV for raw frames, one-line errors."""
from __future__ import annotations

import socket
import threading
import time

import numpy as np

from processing.cli import main as mocap
from processing.directions import read_directions
from processing.receive import Receiver
from processing.core.wire import CLIPPED, LOCKED, Frame, FrameEncoder
from wire_samples import HELLO, directions_frame

ENC = FrameEncoder(48000)


def test_lost_and_corrupt_are_counted_and_only_good_frames_written(tmp_path):
    rx = Receiver()
    wire = bytearray(b"\0" + ENC.encode(HELLO))
    sent = {}
    for i in range(20):
        if i in (5, 6):  # never sent: lost
            continue
        f = directions_frame(i)
        if i == 9:
            f = Frame(f.seq, f.sample_index, f.time_s, LOCKED | CLIPPED, f.direction, f.quat, f.dyn)
        sent[i] = f
        m = bytearray(ENC.encode(f))
        if i == 12:
            m[10] ^= 0x40  # damaged on the line: corrupt, and then lost
        wire += m
    rx.feed(bytes(wire))
    st = rx.stats()
    assert (st.frames, st.lost, st.corrupt, st.hellos) == (17, 3, 1, 1)
    assert st.line() == "17 frames (directions), 3 lost, 1 corrupt, 1 hellos"
    d = rx.directions()
    assert 9 not in d.seq and len(d.seq) == 16  # the clipped frame is not a good frame
    from processing.directions import write_directions
    write_directions(tmp_path / "d.csv", d)
    back = read_directions(tmp_path / "d.csv")
    assert np.array_equal(back.seq, d.seq) and np.allclose(back.direction, d.direction, atol=1e-6)
    assert np.allclose(back.time_s, [sent[s].time_s for s in d.seq], atol=1e-7)


def test_cli_over_udp_with_count(tmp_path, capsys):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    out = tmp_path / "f.csv"
    t = threading.Thread(target=mocap, args=(["receive", "--udp", f"127.0.0.1:{port}", "--count", "30",
                                              "--duration", "10", "-o", str(out)],))
    t.start()
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    seq = 0
    while t.is_alive():  # a daemon streaming: a hello, then frames, until the receiver has enough
        tx.sendto(ENC.encode(HELLO), ("127.0.0.1", port))
        for _ in range(10):
            tx.sendto(ENC.encode(directions_frame(seq)), ("127.0.0.1", port))
            seq += 1
        t.join(0.05)
    tx.close()
    assert len(read_directions(out).seq) >= 30
    assert f"{out}: " in capsys.readouterr().out


def test_cli_nothing_received_is_an_error(tmp_path, capsys):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    assert mocap(["receive", "--udp", f"127.0.0.1:{port}", "--duration", "0.3",
                  "-o", str(tmp_path / "x.csv")]) == 2
    assert capsys.readouterr().err == (f"mocap receive: error: nothing received from 127.0.0.1:{port}: no frames "
                                       "(0 hellos, 0 corrupt messages); is recorderd decoding and sending "
                                       "here?\n")
    assert not (tmp_path / "x.csv").exists()


def test_cli_errors_are_one_line(tmp_path, capsys):
    assert mocap(["receive", "--udp", "nonsense", "-o", str(tmp_path / "x.csv")]) == 2
    assert capsys.readouterr().err == ("mocap receive: error: --udp 'nonsense': expected HOST:PORT, "
                                       "e.g. 0.0.0.0:9000\n")
    assert mocap(["receive", "--serial", str(tmp_path / "ttyUSB7"), "-o", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"mocap receive: error: --serial {tmp_path / 'ttyUSB7'}: cannot open") \
        and err.count("\n") == 1


def test_cli_refuses_an_output_it_cannot_write_before_listening(tmp_path, capsys):
    """Frames received must not be lost at the end for want of a place to write them."""
    t0 = time.monotonic()
    assert mocap(["receive", "--udp", "127.0.0.1:0", "--idle", "5", "-o",
                  str(tmp_path / "no" / "x.csv")]) == 2
    assert time.monotonic() - t0 < 2  # refused at once, not after the idle time
    err = capsys.readouterr().err
    assert err.startswith(f"mocap receive: error: -o {tmp_path / 'no' / 'x.csv'}: no directory") \
        and err.count("\n") == 1
    assert mocap(["receive", "--udp", "127.0.0.1:0", "-o", str(tmp_path)]) == 2
    assert "is a directory" in capsys.readouterr().err


def test_live_view_plots_the_elevation_of_good_frames_over_a_window(monkeypatch):
    """`--plot`: each limb's elevation, the last WINDOW_S seconds, locked frames only."""
    import math

    import matplotlib
    matplotlib.use("Agg")  # no display here
    from processing.receive import LiveView
    view = LiveView()
    monkeypatch.setattr(view, "REDRAW_S", 0.0)
    up = math.sin(math.radians(30))
    frames = [Frame(seq=i, sample_index=i * 800, time_s=i / 60, flags=LOCKED,
                    direction=((math.cos(math.radians(30)), 0.0, up),) * 5, quat=((1.0, 0, 0, 0),) * 5,
                    dyn=(0.0,) * 5) for i in range(900)]  # 15 s
    frames[-1] = Frame(**{**frames[-1].__dict__, "flags": LOCKED | CLIPPED})  # not good: left out
    view.update(frames)
    x, y = view.lines[0].get_data()
    assert len(x) == 601 and abs(x[-1] - 898 / 60) < 1e-9 and x[-1] - x[0] <= view.WINDOW_S
    assert np.allclose(y, 30.0)


def test_cli_serial_port_that_goes_away_keeps_what_was_received(tmp_path, capsys):
    """The USB serial adapter pulled mid-take: the frames received until then are written,
    and a one-line error names the port (pyserial's 'device reports readiness to read but
    returned no data' ended the command and lost them all)."""
    import os
    master, slave = os.openpty()
    out = tmp_path / "f.csv"
    rc = []
    t = threading.Thread(target=lambda: rc.append(mocap(
        ["receive", "--serial", os.ttyname(slave), "--duration", "20", "-o", str(out)])))
    t.start()
    time.sleep(0.3)  # the receiver opens its port
    os.write(master, b"\0" + ENC.encode(HELLO) + b"".join(ENC.encode(directions_frame(s))
                                                            for s in range(12)))
    time.sleep(1.0)  # the receiver reads them (it polls every 0.1 s) ...
    os.close(master)  # ... then the cable is pulled
    os.close(slave)
    t.join(15)
    err = capsys.readouterr().err
    assert rc == [2] and "went away" in err and "Traceback" not in err, err
    assert list(read_directions(out).seq) == list(range(12))
