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
                decode = f"on, {cal.payload} frames, calibration {cal.identity or 'none'}"
            print(f"{cfg.path}: ok: {c.device} {c.rate_hz} Hz {c.format}, segments of "
                  f"{s.max_duration_s:g} s in {s.dir}, decode {decode}")
            return 0
        logging.basicConfig(stream=sys.stderr, level=cfg.daemon.log_level.upper(),
                            format="%(levelname)s %(name)s: %(message)s")
        from .led import LedSettings, StatusLed
        from .service import Service
        svc = Service(cfg)
        led = StatusLed.from_settings(LedSettings(name=cfg.led.name, sysfs_dir=cfg.led.sysfs_dir))
        svc.add_status_listener(led.on_status)
        signal.signal(signal.SIGTERM, svc.request_stop)
        signal.signal(signal.SIGINT, svc.request_stop)
        signal.signal(signal.SIGHUP, svc.request_reload)
        signal.signal(signal.SIGUSR1, svc.request_rotate)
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
