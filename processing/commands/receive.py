"""`mocap receive --udp HOST:PORT | --serial DEV [--baud N] -o frames.csv [--plot]`.

Listens to a running recorderd (docs/PROTOCOL.md), checks every message's CRC
and schema, and writes the good frames: directions frames as the CSV `mocap
orient` writes, raw values frames as the capture CSV `mocap decode` writes.
Stops after --duration, --count, --idle seconds without data, Ctrl-C or SIGTERM;
then prints how many frames arrived, were lost (gaps in seq) and were corrupt.
A serial port that goes away (the adapter pulled) ends it too: the frames
received until then are written, and the exit status is non-zero.
"""
from __future__ import annotations

import os
import signal
import socket
import threading

from ..errors import InputError


def add_parser(sub):
    p = sub.add_parser("receive", help="frames from recorderd over UDP or serial",
                       description=__doc__)
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--udp", metavar="HOST:PORT", help="listen for datagrams here")
    src.add_argument("--serial", metavar="DEV", help="serial device or pyserial URL")
    p.add_argument("--baud", type=int, default=115200)
    p.add_argument("-o", "--out", required=True, help="CSV to write")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    p.add_argument("--count", type=int, metavar="N", help="stop after N frames")
    p.add_argument("--idle", type=float, metavar="S", help="stop after S seconds without data")
    p.add_argument("--plot", action="store_true", help="show a live view of the limbs' elevation")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..receive import Receiver, open_serial, open_udp, run_receiver

    if args.baud <= 0:
        raise InputError(f"--baud {args.baud}: expected a positive number")
    _check_writable(args.out)  # before listening: frames received are not to be lost after
    if args.udp:
        sock = open_udp(args.udp)
        sock.settimeout(0.1)

        def read():
            try:
                return sock.recv(65536)
            except socket.timeout:
                return b""
        rx, close = Receiver(datagrams=True), sock.close
    else:
        port = open_serial(args.serial, args.baud)
        rx, close = Receiver(), port.close

        def read():
            return port.read(4096)
    view = None
    if args.plot:
        from ..receive import LiveView  # matplotlib, only when asked

        view = LiveView()
    src = args.udp or args.serial
    gone = ""  # why receiving stopped early: the frames until then are still written
    main = threading.current_thread() is threading.main_thread()  # signals: main thread only
    old_term = signal.signal(signal.SIGTERM, _interrupt) if main else None  # `timeout`: as Ctrl-C
    try:
        run_receiver(rx, read, duration_s=args.duration, count=args.count, idle_s=args.idle,
                     on_frames=view.update if view else None)
    except KeyboardInterrupt:
        pass
    except OSError as e:  # the USB serial adapter pulled (pyserial's SerialException)
        gone = f"{src}: the port went away ({e})"
    finally:
        if main:
            signal.signal(signal.SIGTERM, old_term)
        try:
            close()
        except OSError:
            pass
    st = rx.stats()
    if not st.frames:
        if gone:
            raise InputError(f"{gone}: nothing received before")
        raise InputError(f"nothing received from {src}: no frames ({st.hellos} hellos, "
                         f"{st.corrupt} corrupt messages); is recorderd decoding and sending here?")
    _write(args.out, rx)
    print(f"{args.out}: {st.line()}")
    if gone:
        raise InputError(f"{gone}: stopped receiving; the frames before are in {args.out}")
    return 0


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def _check_writable(path) -> None:
    d = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(path):
        raise InputError(f"-o {path}: is a directory; expected a CSV file to write")
    if not os.path.isdir(d):
        raise InputError(f"-o {path}: no directory {d}; expected a CSV file to write")
    if not os.access(path if os.path.exists(path) else d, os.W_OK):
        raise InputError(f"-o {path}: not writable")


def _write(path, rx) -> None:
    if rx.hello is not None and rx.hello.payload == "raw":
        from ..capture import write_capture

        write_capture(path, rx.raw_frames(), {"source": "recorderd", "stream": rx.hello.stream})
    else:
        from ..directions import write_directions

        write_directions(path, rx.directions())
