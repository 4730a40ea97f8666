"""The frames wire format (docs/PROTOCOL.md): pure encode/decode, no I/O.

The contract between the device (recorderd sends) and the desktop (`mocap receive`
reads), so it lives in the shared core. It loads light: msgpack, zlib and struct at
import; numpy only when frames are packed (`pack_frames`).

    wire = FrameEncoder().encode(msg)            # bytes: COBS(msgpack body + CRC-32) + 0x00
    msgs = FrameDecoder().feed(received_bytes)   # any chunking; corrupt messages counted, skipped

The same bytes go over serial (a stream: the 0x00 delimiter resynchronises
after any damaged or dropped byte) and over UDP (one message per datagram).
Field encodings are chosen for the serial budget: five sensors at 60 Hz must
use at most 60 % of 115200 baud, so directions and quaternions travel as
int16 fixed point in one msgpack `bin` (docs/PROTOCOL.md has the measured size).
"""
from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass

import msgpack

from .layout import N_SENSORS, N_VALUES

SCHEMA_VERSION = 1
HELLO, DIRECTIONS, RAW = 0, 1, 2

UNIT_SCALE = 32767  # direction and quaternion components in [-1, 1] -> int16
DYN_SCALE = 64  # dynamic acceleration, g -> uint8 steps of 1/64 g (saturates at 3.98 g)
RAW_SCALE = 8192  # raw values, WAV full scale -> int16 (range +-4 full scale)

# Frame flag bits. A good frame's flags are exactly LOCKED, so a receiver that knows fewer
# bits than the sender still takes none of the frames a new bit marks.
LOCKED, CLIPPED, SUSPECT, UNCALIBRATED = 1, 2, 4, 8
POLARITY_UNCERTAIN = 16  # decoded before the decoder was sure of the recorder's polarity
FLAG_NAMES = {LOCKED: "locked", CLIPPED: "clipped", SUSPECT: "suspect",
              UNCALIBRATED: "uncalibrated", POLARITY_UNCERTAIN: "polarity_uncertain"}


def is_good(flags: int) -> bool:
    """A frame fit to use as a measurement: timed from the sync and nothing else flagged."""
    return flags == LOCKED

_SENSOR = struct.Struct("<3h4hB")  # direction x,y,z; quaternion w,x,y,z; dyn
_RAW = struct.Struct(f"<{N_VALUES}h")
_CRC = struct.Struct("<I")


@dataclass(frozen=True)
class Hello:
    """Sent at start and every decode.hello_interval_s, so a receiver joining late can read frames."""
    stream: str  # the recording's stream name (segment prefix + start time)
    sensors: tuple[str, ...]  # names of the five sensors (bones), in frame order
    sample_rate_hz: int
    cycle_hz: float  # the decoder's current estimate of the multiplexer cycle rate
    payload: str  # "directions" or "raw": what the frames carry
    calibration: str  # identity of the range + pose calibration in use ("" = none)
    daemon_version: str
    schema: int = SCHEMA_VERSION
    # the decoder's polarity decision (hello keys added in schema 1: absent from older senders)
    inverted: bool | None = None  # None: not decided yet
    polarity_certain: bool = False  # False: frames carry POLARITY_UNCERTAIN
    polarity_reversals: int = 0  # decisions reversed since the stream began


@dataclass(frozen=True)
class Frame:
    """One multiplexer cycle. Directions frames carry direction/quat/dyn, raw frames values."""
    seq: int  # cycle number since the stream began, lost cycles counted
    sample_index: int  # the sample at or before the start of the cycle's slot 0, since the stream began
    time_s: float  # that instant in seconds on the audio clock, to 1/256 sample
    # (sent as sample_index + a fraction in 1/256 sample: the hello's rate turns it into seconds)
    flags: int  # LOCKED | CLIPPED | SUSPECT | UNCALIBRATED | POLARITY_UNCERTAIN
    direction: tuple | None = None  # 5 x (x, y, z): unit vector of each bone, world frame, z up
    quat: tuple | None = None  # 5 x (w, x, y, z): tilt, scalar first, rotating limb -> world
    dyn: tuple | None = None  # 5 dynamic accelerations, g
    values: tuple | None = None  # 15 raw values (input minus reference), WAV full scale

    @property
    def kind(self) -> int:
        return RAW if self.values is not None else DIRECTIONS


class ProtocolError(ValueError):
    """A message that passed its CRC but is not a valid message of this schema."""


# --- COBS (consistent overhead byte stuffing): no 0x00 inside an encoded message ----------

def cobs_encode(data: bytes) -> bytes:
    """Each run of up to 254 non-zero bytes is prefixed by its length + 1; zeros vanish.

    Split on the zeros in C rather than walking bytes in Python: the device
    encodes every frame it sends."""
    out = bytearray()
    for run in data.split(b"\0"):
        while len(run) >= 254:  # a full block (code 0xFF) implies no zero after it
            out.append(0xFF)
            out += run[:254]
            run = run[254:]
        out.append(len(run) + 1)
        out += run
    return bytes(out)


def cobs_decode(data: bytes) -> bytes:
    out = bytearray()
    i, n = 0, len(data)
    while i < n:
        code = data[i]
        end = i + code
        if code == 0 or end > n or 0 in data[i + 1:end]:
            raise ProtocolError("bad COBS block")
        out += data[i + 1:end]
        i = end
        if code < 0xFF and i < n:
            out.append(0)
    return bytes(out)


# --- messages <-> bodies -----------------------------------------------------------------

def _dq(v: int, scale: float, lo: int) -> float:
    return float("nan") if v == lo else v / scale


SUBSAMPLE = 256  # the fraction of a sample carried with sample_index

_SENSOR_FIELDS = [("d", "<i2", 3), ("q", "<i2", 4), ("dyn", "u1")]  # = _SENSOR, packed


def pack_frames(rate_hz: int, seq, sample_index, time_s, flags, *, direction=None, quat=None,
                dyn=None, values=None) -> list[bytes]:
    """msgpack bodies of n frames from arrays: seq, sample_index, time_s, flags (n,), and
    direction (n, 5, 3), quat (n, 5, 4), dyn (n, 5) for directions frames or values
    (n, 15) for raw ones. Quantised together, so a period's frames cost a few numpy calls.
    (numpy is imported here, not above: the record-only daemon loads this module light.)"""
    import numpy as np

    def int16(x, scale: float):
        """Fixed point in steps of 1/scale, saturating; NaN (no reading) is -32768."""
        x = np.asarray(x, float)
        v = np.clip(np.round(np.nan_to_num(x * scale)), -32767, 32767).astype("<i2")
        v[np.isnan(x)] = -32768
        return v

    sample = np.asarray(sample_index, np.int64)
    t = np.asarray(time_s, float)
    # The time to the nearest 1/256 sample, from the exact sample index so that long
    # streams keep their precision; a fraction that rounds up to a whole sample carries.
    frac = np.round((t * rate_hz - sample) * SUBSAMPLE)
    ticks = sample * SUBSAMPLE + np.where(np.isnan(t), 0, frac).astype(np.int64)
    if values is not None:
        kind, blob = RAW, int16(values, RAW_SCALE)
    else:
        kind = DIRECTIONS
        g = np.asarray(dyn, float)
        blob = np.empty(g.shape, np.dtype(_SENSOR_FIELDS))
        blob["d"] = int16(direction, UNIT_SCALE)
        blob["q"] = int16(quat, UNIT_SCALE)
        blob["dyn"] = np.where(np.isnan(g), 255, np.clip(np.round(np.nan_to_num(g) * DYN_SCALE), 0, 254))
    rows = blob.reshape(len(sample), -1).view(np.uint8).reshape(len(sample), -1)
    pack = msgpack.Packer().pack
    return [pack([kind, q, tk // SUBSAMPLE, tk % SUBSAMPLE, fl, r.tobytes()])
            for q, tk, fl, r in zip(np.asarray(seq).tolist(), ticks.tolist(),
                                    np.asarray(flags).tolist(), rows)]


def pack_message(msg: Hello | Frame, rate_hz: int | None = None) -> bytes:
    """The msgpack body (no CRC, no framing); frames need the stream's sample rate."""
    if isinstance(msg, Hello):
        return msgpack.packb([HELLO, {
            "schema": msg.schema, "stream": msg.stream, "sensors": list(msg.sensors),
            "rate": msg.sample_rate_hz, "cycle_hz": round(float(msg.cycle_hz), 4),
            "payload": msg.payload, "cal": msg.calibration, "version": msg.daemon_version,
            "scale": [UNIT_SCALE, DYN_SCALE, RAW_SCALE], "inverted": msg.inverted,
            "polarity_certain": msg.polarity_certain, "reversals": msg.polarity_reversals}])
    if msg.kind == RAW:
        payload = {"values": [msg.values]}
    else:
        payload = {"direction": [msg.direction], "quat": [msg.quat], "dyn": [msg.dyn]}
    return pack_frames(rate_hz, [int(msg.seq)], [int(msg.sample_index)], [msg.time_s],
                       [int(msg.flags)], **payload)[0]


def unpack_message(body: bytes, rate_hz: int | None = None) -> Hello | Frame:
    """A message; frames' time_s is NaN until the rate is known (from a hello)."""
    try:
        m = msgpack.unpackb(body, raw=False, strict_map_key=True)
    except Exception as e:
        raise ProtocolError(f"not msgpack ({e})") from None
    if not isinstance(m, list) or not m or not isinstance(m[0], int):
        raise ProtocolError("not a message array")
    if m[0] == HELLO:
        if len(m) != 2 or not isinstance(m[1], dict):
            raise ProtocolError("bad hello")
        h = m[1]
        try:
            if h["schema"] != SCHEMA_VERSION:
                raise ProtocolError(f"schema version {h['schema']}, this receiver reads {SCHEMA_VERSION}")
            return Hello(stream=str(h["stream"]), sensors=tuple(h["sensors"]),
                         sample_rate_hz=int(h["rate"]), cycle_hz=float(h["cycle_hz"]),
                         payload=str(h["payload"]), calibration=str(h["cal"]),
                         daemon_version=str(h["version"]), schema=int(h["schema"]),
                         inverted=None if h.get("inverted") is None else bool(h["inverted"]),
                         polarity_certain=bool(h.get("polarity_certain", False)),
                         polarity_reversals=int(h.get("reversals", 0)))
        except (KeyError, TypeError, ValueError) as e:
            raise ProtocolError(f"bad hello ({e})") from None
    if m[0] not in (DIRECTIONS, RAW) or len(m) != 6 or not isinstance(m[5], bytes) \
            or not all(isinstance(v, int) for v in m[1:5]):
        raise ProtocolError("bad frame")
    kind, seq, sample, sub, flags, blob = m
    t = (sample + sub / SUBSAMPLE) / rate_hz if rate_hz else float("nan")
    if kind == RAW:
        if len(blob) != _RAW.size:
            raise ProtocolError(f"raw frame of {len(blob)} bytes, expected {_RAW.size}")
        return Frame(seq, sample, t, flags,
                     values=tuple(_dq(v, RAW_SCALE, -32768) for v in _RAW.unpack(blob)))
    if len(blob) != N_SENSORS * _SENSOR.size:
        raise ProtocolError(f"directions frame of {len(blob)} bytes, expected {N_SENSORS * _SENSOR.size}")
    d, q, g = [], [], []
    for k in range(N_SENSORS):
        v = _SENSOR.unpack_from(blob, k * _SENSOR.size)
        d.append(tuple(_dq(c, UNIT_SCALE, -32768) for c in v[0:3]))
        q.append(tuple(_dq(c, UNIT_SCALE, -32768) for c in v[3:7]))
        g.append(float("nan") if v[7] == 255 else v[7] / DYN_SCALE)
    return Frame(seq, sample, t, flags, direction=tuple(d), quat=tuple(q), dyn=tuple(g))


# --- framing -----------------------------------------------------------------------------

class FrameEncoder:
    def __init__(self, sample_rate_hz: int):
        self.rate = sample_rate_hz

    def encode(self, msg: Hello | Frame) -> bytes:
        return self._wire(pack_message(msg, self.rate))

    def encode_frames(self, seq, sample_index, time_s, flags, **payload) -> list[bytes]:
        """Many frames from arrays (see pack_frames): the device's path."""
        return [self._wire(b) for b in pack_frames(self.rate, seq, sample_index, time_s, flags,
                                                    **payload)]

    @staticmethod
    def _wire(body: bytes) -> bytes:
        return cobs_encode(body + _CRC.pack(zlib.crc32(body))) + b"\0"


class FrameDecoder:
    """Feed bytes in any chunking; get back the messages whose CRC and schema check out.

    `corrupt` counts messages thrown away (bad COBS, CRC, msgpack or schema);
    `messages` those returned. The bytes before the first delimiter are
    discarded unless `synced=True` (a datagram always starts a message).
    `hello` is the last hello seen; frames get their time_s from its rate."""

    MAX_MESSAGE = 1024  # longer runs without a delimiter are garbage: drop and resync

    def __init__(self, synced: bool = False):
        self._buf = bytearray()
        self._synced = synced
        self.corrupt = 0
        self.messages = 0
        self.hello: Hello | None = None

    def feed_datagram(self, data: bytes) -> list[Hello | Frame]:
        """One UDP datagram: it starts a message, whatever came before."""
        self._synced = True
        return self.feed(data)

    def feed(self, data: bytes) -> list[Hello | Frame]:
        out = []
        self._buf += data
        while True:
            i = self._buf.find(0)
            if i < 0:
                if len(self._buf) > self.MAX_MESSAGE:
                    self._buf.clear()
                    self.corrupt += 1
                    self._synced = False
                break
            chunk = bytes(self._buf[:i])
            del self._buf[: i + 1]
            if not self._synced:  # the tail of a message we joined halfway
                self._synced = True
                if chunk:
                    continue
            if not chunk:
                continue
            msg = self._one(chunk, self.hello.sample_rate_hz if self.hello else None)
            if msg is None:
                self.corrupt += 1
            else:
                self.messages += 1
                if isinstance(msg, Hello):
                    self.hello = msg
                out.append(msg)
        return out

    @staticmethod
    def _one(chunk: bytes, rate_hz: int | None):
        try:
            raw = cobs_decode(chunk)
        except ProtocolError:
            return None
        if len(raw) < 5:
            return None
        body, crc = raw[:-4], _CRC.unpack(raw[-4:])[0]
        if zlib.crc32(body) != crc:
            return None
        try:
            return unpack_message(body, rate_hz)
        except ProtocolError:
            return None
