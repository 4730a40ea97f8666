"""The daemon's configuration: one TOML file, every key with a default, validated at start.

Each key is declared once below (table, name, default, check, what is allowed);
`load_config` refuses an unknown key or a bad value with one line naming the
key, the value and what is allowed. docs/RECORDERD.md and
systemd/recorderd.toml describe the same keys; a test keeps the three in step.
"""
from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass, field
from typing import Any, Callable

from .errors import ConfigError
from .formats import FORMATS

DEFAULT_PATH = "/etc/recorderd/recorderd.toml"
RATES_HZ = (44100, 48000, 88200, 96000)


@dataclass(frozen=True)
class CaptureConfig:
    device: str = "default"  # ALSA PCM name, e.g. "hw:1,0" or "plughw:CARD=Device"
    rate_hz: int = 48000
    channels: int = 2  # line-in: left = multiplexer, right = sync
    format: str = "S16_LE"  # S16_LE, S24_3LE, S32_LE or FLOAT_LE
    period_frames: int = 4096  # frames per read; the main loop's tick (85 ms at 48 kHz)
    periods: int = 4  # ALSA buffer = periods x period_frames
    reopen_max_s: float = 10.0  # longest wait between attempts to reopen a vanished device


@dataclass(frozen=True)
class SegmentConfig:
    dir: str = "/var/lib/recorderd/segments"
    prefix: str = "take"
    max_duration_s: float = 600.0
    max_bytes: int = 2_000_000_000  # below the 4 GiB a RIFF header can describe
    sync_interval_s: float = 2.0  # fdatasync + header patch: at most this much lost on power loss
    min_free_mb: float = 200.0  # stop writing (never delete a take) below this much free space
    purge_offloaded: bool = False  # instead, delete oldest segments marked NAME.offloaded


@dataclass(frozen=True)
class DecodeConfig:
    enabled: bool = False
    range_calibration: str = ""  # board calibration TOML (`mocap calibrate-range`); "" = none
    pose_calibration: str = ""  # session calibration TOML ("" = STATE_DIR/pose.toml when present)
    hello_interval_s: float = 1.0
    sensor_names: tuple[str, ...] = ("s1", "s2", "s3", "s4", "s5")  # told to receivers
    auto_pose_calibration: bool = False  # look for poses A then B at every start
    batch_s: float = 0.0  # decoder gathers this much audio per run (0: every period, lowest latency)
    send_late_frames: bool = False  # also send frames later than a period (or batch) + a cycle


@dataclass(frozen=True)
class OutputConfig:
    serial: str = ""  # pyserial URL or device path ("" = off)
    baud: int = 115200
    udp: tuple[str, ...] = ()  # "host:port" destinations, one datagram per message


@dataclass(frozen=True)
class ControlConfig:
    bind: str = "127.0.0.1"
    port: int = 0  # UDP control port (0 = off)


@dataclass(frozen=True)
class DaemonConfig:
    state_dir: str = "/var/lib/recorderd"
    status_file: str = ""  # JSON status written here every second ("" = off)
    log_level: str = "info"


@dataclass(frozen=True)
class LedConfig:
    name: str = ""  # status LED under sysfs_dir, e.g. "ACT" on a Raspberry Pi ("" = none)
    sysfs_dir: str = "/sys/class/leds"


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


def _int_in(lo: int, hi: int) -> tuple[Callable[[Any], bool], str]:
    return (lambda v: type(v) is int and lo <= v <= hi), f"an integer in {lo}..{hi}"


def _num_in(lo: float, hi: float) -> tuple[Callable[[Any], bool], str]:
    return ((lambda v: type(v) in (int, float) and lo <= v <= hi),
            f"a number in {lo:g}..{hi:g}")


def _host_port(v: Any) -> bool:
    if not isinstance(v, str) or ":" not in v:
        return False
    host, _, port = v.rpartition(":")
    return bool(host) and port.isdigit() and 1 <= int(port) <= 65535


_STR = (lambda v: isinstance(v, str), "a string")
_NONEMPTY = (lambda v: isinstance(v, str) and v != "", "a non-empty string")
_BOOL = (lambda v: isinstance(v, bool), "true or false")

# (table, key) -> (check, allowed)
_CHECKS: dict[tuple[str, str], tuple[Callable[[Any], bool], str]] = {
    ("capture", "device"): _NONEMPTY,
    ("capture", "rate_hz"): (lambda v: v in RATES_HZ and type(v) is int,
                             "one of " + ", ".join(map(str, RATES_HZ))),
    ("capture", "channels"): (lambda v: v == 2 and type(v) is int,
                              "2 (left = multiplexer, right = sync)"),
    ("capture", "format"): (lambda v: v in FORMATS, "one of " + ", ".join(FORMATS)),
    ("capture", "period_frames"): _int_in(32, 65536),
    ("capture", "periods"): _int_in(2, 64),
    ("capture", "reopen_max_s"): _num_in(0.1, 600),
    ("segments", "dir"): _NONEMPTY,
    ("segments", "prefix"): (lambda v: isinstance(v, str) and v != "" and v.replace("-", "").replace("_", "").isalnum(),
                             "letters, digits, '-' and '_'"),
    ("segments", "max_duration_s"): _num_in(0.001, 86400),
    ("segments", "max_bytes"): _int_in(4096, 4_000_000_000),
    ("segments", "sync_interval_s"): _num_in(0.01, 60),
    ("segments", "min_free_mb"): _num_in(0, 1e7),
    ("segments", "purge_offloaded"): _BOOL,
    ("decode", "enabled"): _BOOL,
    ("decode", "range_calibration"): _STR,
    ("decode", "pose_calibration"): _STR,
    ("decode", "hello_interval_s"): _num_in(0.1, 60),
    ("decode", "auto_pose_calibration"): _BOOL,
    ("decode", "batch_s"): _num_in(0, 5),
    ("decode", "send_late_frames"): _BOOL,
    ("decode", "sensor_names"): (lambda v: isinstance(v, list) and len(v) == 5
                                 and all(isinstance(x, str) and x for x in v),
                                 "a list of 5 non-empty strings"),
    ("output", "serial"): _STR,
    ("output", "baud"): (lambda v: type(v) is int and 1200 <= v <= 4_000_000, "an integer in 1200..4000000"),
    ("output", "udp"): (lambda v: isinstance(v, list) and all(_host_port(x) for x in v),
                        'a list of "host:port" strings'),
    ("control", "bind"): _NONEMPTY,
    ("control", "port"): _int_in(0, 65535),
    ("daemon", "state_dir"): _NONEMPTY,
    ("daemon", "status_file"): _STR,
    ("daemon", "log_level"): (lambda v: v in ("debug", "info", "warning", "error"),
                              "one of debug, info, warning, error"),
    ("led", "name"): _STR,
    ("led", "sysfs_dir"): _NONEMPTY,
}


def keys() -> list[str]:
    """Every config key as `table.key` (for the docs test)."""
    return [f"{t}.{k}" for t, k in _CHECKS]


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
        known = [k for tt, k in _CHECKS if tt == t]
        for k, v in given.items():
            if k not in known:
                raise ConfigError(f"{where}unknown key {t}.{k}; [{t}] takes " + ", ".join(known))
            check, allowed = _CHECKS[(t, k)]
            if not check(v):
                raise ConfigError(f"{where}{t}.{k} = {_show(v)}: expected {allowed}")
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
