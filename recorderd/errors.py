"""The daemon's errors. The CLI prints any of them as one line and exits non-zero.

RecorderError
 ├── ConfigError   the TOML file: names the key, the value and what is allowed
 └── CaptureError  the ALSA device: could not open, granted something else, vanished

Outputs (serial, UDP) raise nothing: a port that is missing or a name that does not
resolve is retried while the recording goes on (sinks.py).
"""


class RecorderError(Exception):
    """Something the operator can fix; the message is one line."""


class ConfigError(RecorderError):
    pass


class CaptureError(RecorderError):
    pass
