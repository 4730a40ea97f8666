"""The daemon's configuration: one TOML file, every key with a default, validated at start.

Each key is declared once below: its dataclass field carries the default, the check and
what is allowed (`_key`);
`load_config` refuses an unknown key or a bad value with one line naming the
key, the value and what is allowed. docs/RECORDERD.md and
systemd/recorderd.toml describe the same keys; a test keeps the three in step.
"""
from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass, field, fields
from typing import Any, Callable

from processing.core.address import split_host_port

from .errors import ConfigError
from .formats import FORMATS

DEFAULT_PATH = "/etc/recorderd/recorderd.toml"
RATES_HZ = (44100, 48000, 88200, 96000)


def _int_in(lo: int, hi: int) -> tuple[Callable[[Any], bool], str]:
    return (lambda v: type(v) is int and lo <= v <= hi), f"an integer in {lo}..{hi}"


def _num_in(lo: float, hi: float) -> tuple[Callable[[Any], bool], str]:
    return ((lambda v: type(v) in (int, float) and lo <= v <= hi),
            f"a number in {lo:g}..{hi:g}")


def _one_of(*values) -> tuple[Callable[[Any], bool], str]:
    shown = ", ".join(map(str, values))
    return (lambda v: type(v) in {type(x) for x in values} and v in values), f"one of {shown}"


def is_host_port(v: Any) -> bool:
    try:
        split_host_port(v)
    except ValueError:
        return False
    return True


_STR = (lambda v: isinstance(v, str), "a string")
_NONEMPTY = (lambda v: isinstance(v, str) and v != "", "a non-empty string")
_BOOL = (lambda v: isinstance(v, bool), "true or false")


def _key(default, check: tuple[Callable[[Any], bool], str]):
    """A config key: its default and its check (predicate, what is allowed), declared together."""
    ok, allowed = check
    return field(default=default, metadata={"ok": ok, "allowed": allowed})


@dataclass(frozen=True)
class CaptureConfig:
    device: str = _key("default", _NONEMPTY)  # ALSA PCM name, e.g. "hw:1,0" or "plughw:CARD=Device"
    rate_hz: int = _key(48000, (lambda v: v in RATES_HZ and type(v) is int,
                                "one of " + ", ".join(map(str, RATES_HZ))))
    channels: int = _key(2, (lambda v: v == 2 and type(v) is int,
                             "2 (left = multiplexer, right = sync)"))
    format: str = _key("S16_LE", (lambda v: v in FORMATS, "one of " + ", ".join(FORMATS)))
    period_frames: int = _key(4096, _int_in(32, 65536))  # frames per read; the main loop's tick
    periods: int = _key(4, _int_in(2, 64))  # ALSA buffer = periods x period_frames
    reopen_max_s: float = _key(10.0, _num_in(0.1, 600))  # longest wait between reopen attempts


@dataclass(frozen=True)
class SegmentConfig:
    dir: str = _key("/var/lib/recorderd/segments", _NONEMPTY)
    prefix: str = _key("take", (lambda v: isinstance(v, str) and v != ""
                                and v.replace("-", "").replace("_", "").isalnum(),
                                "letters, digits, '-' and '_'"))
    max_duration_s: float = _key(600.0, _num_in(0.001, 86400))
    max_bytes: int = _key(2_000_000_000, _int_in(4096, 4_000_000_000))  # a RIFF header: < 4 GiB
    sync_interval_s: float = _key(2.0, _num_in(0.01, 60))  # fdatasync + header patch: power loss
    min_free_mb: float = _key(200.0, _num_in(0, 1e7))  # stop writing (never delete) below this
    purge_offloaded: bool = _key(False, _BOOL)  # instead, delete oldest segments marked offloaded


@dataclass(frozen=True)
class DecodeConfig:
    enabled: bool = _key(False, _BOOL)
    range_calibration: str = _key("", _STR)  # board calibration TOML; "" = none
    pose_calibration: str = _key("", _STR)  # session TOML ("" = STATE_DIR/pose.toml when present)
    hello_interval_s: float = _key(1.0, _num_in(0.1, 60))
    sensor_names: tuple[str, ...] = _key(("s1", "s2", "s3", "s4", "s5"), (
        lambda v: isinstance(v, (list, tuple)) and len(v) == 5
        and all(isinstance(x, str) and x for x in v), "a list of 5 non-empty strings"))
    auto_pose_calibration: bool = _key(False, _BOOL)  # look for poses A then B at every start
    batch_s: float = _key(0.0, _num_in(0, 5))  # audio per decoder run (0: every period)
    send_late_frames: bool = _key(False, _BOOL)  # also frames later than a period (batch) + a cycle
    inverted: str = _key("auto", _one_of("auto", "yes", "no"))  # does the recorder invert its input
    sync_channel: str = _key("auto", _one_of("auto", "left", "right"))  # which channel holds sync

    def decoder_polarity(self) -> dict:
        """The decoder's settings for these keys: `inverted`, `sync_channel` (None = find it)."""
        return {"inverted": {"auto": None, "yes": True, "no": False}[self.inverted],
                "sync_channel": {"auto": None, "left": 0, "right": 1}[self.sync_channel]}


@dataclass(frozen=True)
class OutputConfig:
    serial: str = _key("", _STR)  # pyserial URL or device path ("" = off)
    baud: int = _key(115200, _int_in(1200, 4_000_000))
    udp: tuple[str, ...] = _key((), (lambda v: isinstance(v, (list, tuple))
                                     and all(is_host_port(x) for x in v),
                                     'a list of "host:port" strings'))  # one datagram per message


@dataclass(frozen=True)
class ControlConfig:
    bind: str = _key("127.0.0.1", _NONEMPTY)
    port: int = _key(0, _int_in(0, 65535))  # UDP control port (0 = off)


@dataclass(frozen=True)
class DaemonConfig:
    state_dir: str = _key("/var/lib/recorderd", _NONEMPTY)
    status_file: str = _key("", _STR)  # JSON status written here every second ("" = off)
    log_level: str = _key("info", _one_of("debug", "info", "warning", "error"))


@dataclass(frozen=True)
class LedConfig:
    name: str = _key("", _STR)  # status LED under sysfs_dir, e.g. "ACT" on a Pi ("" = none)
    sysfs_dir: str = _key("/sys/class/leds", _NONEMPTY)


@dataclass(frozen=True)
class Config:
    capture: CaptureConfig = field(default_factory=CaptureConfig)
    segments: SegmentConfig = field(default_factory=SegmentConfig)
    decode: DecodeConfig = field(default_factory=DecodeConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    control: ControlConfig = field(default_factory=ControlConfig)
    daemon: DaemonConfig = field(default_factory=DaemonConfig)
    led: LedConfig = field(default_factory=LedConfig)
    path: str = ""  # where it was read from


_TABLES = {"capture": CaptureConfig, "segments": SegmentConfig, "decode": DecodeConfig,
           "output": OutputConfig, "control": ControlConfig, "daemon": DaemonConfig,
           "led": LedConfig}


def keys() -> list[str]:
    """Every config key as `table.key` (for the docs test)."""
    return [f"{t}.{f.name}" for t, cls in _TABLES.items() for f in fields(cls)]


def parse_config(doc: dict, path: str = "<config>") -> Config:
    """Validate a parsed TOML document; the first problem is a one-line ConfigError."""
    where = f"{path}: "
    for t, v in doc.items():
        if t not in _TABLES:
            raise ConfigError(f"{where}unknown table [{t}]; expected one of "
                              + ", ".join(f"[{n}]" for n in _TABLES))
        if not isinstance(v, dict):
            raise ConfigError(f"{where}{t} = {v!r}: expected a table [{t}]")
    tables = {}
    for t, cls in _TABLES.items():
        given = doc.get(t, {})
        known = {f.name: f.metadata for f in fields(cls)}
        for k, v in given.items():
            if k not in known:
                raise ConfigError(f"{where}unknown key {t}.{k}; [{t}] takes " + ", ".join(known))
            if not known[k]["ok"](v):
                raise ConfigError(f"{where}{t}.{k} = {_show(v)}: expected {known[k]['allowed']}")
        vals = {k: (tuple(v) if isinstance(v, list) else v) for k, v in given.items()}
        tables[t] = cls(**vals)
    cfg = Config(**tables, path=path)
    _cross_checks(cfg, where)
    return cfg


def _show(v: Any) -> str:
    return f'"{v}"' if isinstance(v, str) else repr(v).replace("True", "true").replace("False", "false")


def _cross_checks(cfg: Config, where: str) -> None:
    c = cfg.capture
    frame_bytes = c.channels * FORMATS[c.format].bytes
    if cfg.segments.max_bytes < 44 + frame_bytes:
        raise ConfigError(f"{where}segments.max_bytes = {cfg.segments.max_bytes}: expected at "
                          f"least one frame ({44 + frame_bytes})")
    for name in ("range_calibration", "pose_calibration"):
        p = getattr(cfg.decode, name)
        if p and cfg.decode.enabled and not os.path.isfile(p):
            raise ConfigError(f'{where}decode.{name} = "{p}": no such file; expected a '
                              'calibration TOML or ""')


def load_config(path: str | os.PathLike = DEFAULT_PATH) -> Config:
    path = os.fspath(path)
    try:
        with open(path, "rb") as f:
            doc = tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such config file") from None
    except OSError as e:
        raise ConfigError(f"{path}: cannot read ({e.strerror})") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML ({e})") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text file (binary content); expected a TOML config") from None
    return parse_config(doc, path)
