"""`recorderd --config PATH [--check-config]`: the device daemon's entry point."""
from __future__ import annotations

import argparse
import logging
import signal
import sys

from . import __version__
from .config import DEFAULT_PATH, load_config
from .errors import RecorderError


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="recorderd", description="line-in recorder daemon")
    p.add_argument("--config", default=DEFAULT_PATH, metavar="PATH",
                   help=f"TOML configuration (default {DEFAULT_PATH})")
    p.add_argument("--check-config", action="store_true",
                   help="validate the configuration, print a summary and exit")
    p.add_argument("--version", action="version", version=f"recorderd {__version__}")
    return p


def install_handlers(svc) -> None:
    """The handlers only set flags, and a signal must never change the samples. A read a
    signal interrupts can hand back a period of stale memory (ALSA's `file` PCM ignores its
    infile's EINTR). So SIGHUP and SIGUSR1 are SA_RESTART: the kernel resumes the read and
    Python runs the handler as soon as it returns, within one period. SIGTERM and SIGINT
    still interrupt, so that a stalled device cannot hold up a stop; the service then
    discards the period read while the stop arrived (service.py)."""
    for sig, handler, restart in ((signal.SIGTERM, svc.request_stop, False),
                                  (signal.SIGINT, svc.request_stop, False),
                                  (signal.SIGHUP, svc.request_reload, True),
                                  (signal.SIGUSR1, svc.request_rotate, True)):
        signal.signal(sig, handler)
        signal.siginterrupt(sig, not restart)  # after signal(), which resets it to "interrupt"


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        cfg = load_config(args.config)
        if args.check_config:
            c, s = cfg.capture, cfg.segments
            decode = "off"
            if cfg.decode.enabled:  # the calibration files must read, too
                from .live import load_calibration
                cal = load_calibration(cfg)
                d = cfg.decode
                decode = (f"on, {cal.payload} frames, calibration {cal.identity or 'none'}, "
                          f"inverted {d.inverted}, sync channel {d.sync_channel}")
            from .capture import device_absent
            absent = device_absent(c.device)
            note = (f'; but capture device "{c.device}" is absent now ({absent}): recorderd '
                    "starts and waits for it" if absent else "")
            print(f"{cfg.path}: ok: {c.device} {c.rate_hz} Hz {c.format}, segments of "
                  f"{s.max_duration_s:g} s in {s.dir}, decode {decode}{note}")
            return 0
        logging.basicConfig(stream=sys.stderr, level=cfg.daemon.log_level.upper(),
                            format="%(levelname)s %(name)s: %(message)s")
        from .led import LedSettings, StatusLed
        from .service import Service
        svc = Service(cfg)
        led = StatusLed.from_settings(LedSettings(name=cfg.led.name, sysfs_dir=cfg.led.sysfs_dir))
        svc.add_status_listener(led.on_status)
        install_handlers(svc)
        try:
            return svc.run()
        finally:
            led.close()
    except RecorderError as e:
        print(f"recorderd: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        where = f"{e.filename}: " if e.filename else ""
        print(f"recorderd: error: {where}{e.strerror or e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
