"""`mocap`: the desktop command. Each subcommand lives in processing/commands/<name>.py
and exposes `add_parser(subparsers)` (which sets `func`); they are found by
name, so adding a command touches no other file.
"""
from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from . import commands
from .errors import MocapError


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mocap", description="linein-mocap desktop processing")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for m in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if not m.name.startswith("_"):
            importlib.import_module(f"{commands.__name__}.{m.name}").add_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except MocapError as e:
        print(f"mocap {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"mocap {args.command}: interrupted", file=sys.stderr)
        return 130
    except OSError as e:
        # Disk full, permission denied...: the file and the reason, not a traceback.
        where = f"{e.filename}: " if e.filename else ""
        print(f"mocap {args.command}: error: {where}{e.strerror or e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
