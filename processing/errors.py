"""The desktop side's errors. The CLI prints any of them as one line and exits non-zero."""

import io
import json
import os
import tomllib


class MocapError(Exception):
    """Something the user can fix: the message names the thing and what was expected."""


class InputError(MocapError):
    """A file or argument is not what the command expects."""


def warn(msg: str) -> None:
    """Something the user must hear that does not stop the command (a file cut short): one line."""
    import sys
    print(f"warning: {msg}", file=sys.stderr, flush=True)


def open_input(path, what: str, mode: str = "rb"):
    """Open a file the user named; a missing file, a folder or a refusal is one InputError
    line naming the path (`what` says what kind of file was expected, e.g. "a WAV file").
    Text mode ("r") decodes the whole file here (UTF-8, universal newlines), so that binary
    content is that one line too rather than a UnicodeDecodeError in whoever reads it."""
    path = os.fspath(path)
    if mode == "r":
        with open_input(path, what) as f:
            raw = f.read()
        try:
            return io.StringIO(raw.decode("utf-8"), newline=None)
        except UnicodeDecodeError:
            raise InputError(f"{path}: not a text file (binary content); expected {what}") from None
    try:
        return open(path, mode)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory, expected {what}") from None
    except OSError as e:
        raise InputError(f"{path}: cannot open ({e.strerror})") from None


def read_toml(path, what: str) -> dict:
    """A TOML file the user named, parsed; unreadable or not TOML: one InputError line."""
    return _parsed(path, what, tomllib.loads, tomllib.TOMLDecodeError, lambda e: f"not valid TOML ({e})")


def read_json(path, what: str):
    """A JSON file the user named, parsed; unreadable or not JSON: one InputError line."""
    return _parsed(path, what, json.loads, json.JSONDecodeError, lambda e: f"not JSON ({e.msg}, line {e.lineno})")


def _parsed(path, what, parse, error, says):
    with open_input(path, what, "r") as f:
        text = f.read()
    try:
        return parse(text)
    except error as e:
        raise InputError(f"{os.fspath(path)}: {says(e)}") from None
