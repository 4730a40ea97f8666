"""The desktop side's errors. The CLI prints any of them as one line and exits non-zero."""


class MocapError(Exception):
    """Something the user can fix: the message names the thing and what was expected."""


class InputError(MocapError):
    """A file or argument is not what the command expects."""
