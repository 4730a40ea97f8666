"""`mocap`: the desktop command. Each subcommand lives in processing/commands/<name>.py
and exposes `add_parser(subparsers)` (which sets `func`); they are found by
name, so adding a command touches no other file. A command line naming a command
imports that command's module only: each pulls in its own libraries (scipy's parts,
matplotlib), and start-up is part of every run's time.
"""
from __future__ import annotations

import os

# BLAS on one thread unless the user says otherwise: the fits' vectors (joint fit, two-pass
# refinement) are ~10^4 long, where OpenBLAS's second thread only waits for a busy core (a
# 10-minute joint fit: 27 s on one thread, 97 s on two, docs/BENCHMARKS.md). Set before numpy
# is first imported, which is below.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import importlib
import pkgutil
import sys

from . import commands
from .errors import MocapError


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser of every command, or only of the one `argv` names (module `a_b` for `a-b`)."""
    names = sorted(m.name for m in pkgutil.iter_modules(commands.__path__) if not m.name.startswith("_"))
    word = argv[0] if argv else ""  # the top level has no options but -h: a command comes first
    if word[:1] not in ("", "_", "-") and word.replace("-", "_") in names:
        p, sub = _parser()
        importlib.import_module(f"{commands.__name__}.{word.replace('-', '_')}").add_parser(sub)
        if word in sub.choices:
            return p
    p, sub = _parser()
    for name in names:
        importlib.import_module(f"{commands.__name__}.{name}").add_parser(sub)
    return p


def _parser():
    p = argparse.ArgumentParser(prog="mocap", description="linein-mocap desktop processing")
    return p, p.add_subparsers(dest="command", metavar="COMMAND", required=True)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser(argv).parse_args(argv)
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
