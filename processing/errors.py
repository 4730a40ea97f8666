"""The desktop side's errors. The CLI prints any of them as one line and exits non-zero."""

import io
import json
import os
import tomllib


class MocapError(Exception):
    """Something the user can fix: the message names the thing and what was expected."""


class InputError(MocapError):
    """A file or argument is not what the command expects."""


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
    with open_input(path, what, "r") as f:
        text = f.read()
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{os.fspath(path)}: not valid TOML ({e})") from None


def read_json(path, what: str):
    """A JSON file the user named, parsed; unreadable or not JSON: one InputError line."""
    with open_input(path, what, "r") as f:
        text = f.read()
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise InputError(f"{os.fspath(path)}: not JSON ({e.msg}, line {e.lineno})") from None
