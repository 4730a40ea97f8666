"""The desktop side's errors. The CLI prints any of them as one line and exits non-zero."""

import os


class MocapError(Exception):
    """Something the user can fix: the message names the thing and what was expected."""


class InputError(MocapError):
    """A file or argument is not what the command expects."""


def open_input(path, what: str, mode: str = "rb"):
    """Open a file the user named; a missing file, a folder or a refusal is one InputError
    line naming the path (`what` says what kind of file was expected, e.g. "a WAV file")."""
    path = os.fspath(path)
    try:
        return open(path, mode)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory, expected {what}") from None
    except OSError as e:
        raise InputError(f"{path}: cannot open ({e.strerror})") from None
