"""WAV files: a streaming reader (PCM 16/24/32-bit, IEEE float 32/64) and a writer.

Written here rather than with the standard `wave` module because recorders
write 32-bit float and WAVE_FORMAT_EXTENSIBLE, which `wave` refuses, and the
decoder wants blocks as float32 without a whole-file copy.
"""
from __future__ import annotations

import os
import struct
from dataclasses import dataclass
from typing import Iterator

import numpy as np

from .core.samples import to_float32
from .core.wavheader import EXTENSIBLE, IEEE_FLOAT, PCM, wav_header  # noqa: F401 (PCM: re-exported)
from .errors import InputError, open_input



@dataclass(frozen=True)
class WavInfo:
    path: str
    rate: int  # samples per second per channel
    channels: int
    bits: int
    is_float: bool
    n_frames: int  # sample frames (one sample per channel): the whole ones the file holds
    data_offset: int  # byte offset of the first sample
    claimed_frames: int | None = None  # what the header claims, when the file holds fewer (cut short)

    @property
    def frame_bytes(self) -> int:
        return self.channels * self.bits // 8

    @property
    def duration_s(self) -> float:
        return self.n_frames / self.rate

    @property
    def truncation(self) -> str | None:
        """"truncated WAV data (header claims N frames, file holds M)", or None for a whole file."""
        if self.claimed_frames is None:
            return None
        return f"truncated WAV data (header claims {self.claimed_frames} frames, file holds {self.n_frames})"

    @property
    def format_name(self) -> str:
        return f"float{self.bits}" if self.is_float else f"int{self.bits}"


def read_info(path: str | os.PathLike, *, allow_truncated: bool = False) -> WavInfo:
    """Parse the RIFF header; every way a file can be wrong is one InputError line.

    A file holding fewer frames than its header claims (a recorder that lost power, a copy cut
    short) is refused, or with `allow_truncated` read as the whole frames it holds (a frame cut
    mid-way dropped, as recorderd's repair of an open segment does), `claimed_frames` and
    `truncation` saying so."""
    path = os.fspath(path)
    with open_input(path, "a WAV file") as f:
        size = os.fstat(f.fileno()).st_size
        head = f.read(12)
        if len(head) < 12 or head[:4] not in (b"RIFF", b"RF64") or head[8:12] != b"WAVE":
            raise InputError(f"{path}: not a WAV file (no RIFF/WAVE header)")
        fmt = None
        while True:
            ch = f.read(8)
            if len(ch) < 8:
                if fmt is None:
                    raise InputError(f"{path}: truncated WAV header (no 'fmt ' chunk)")
                raise InputError(f"{path}: truncated WAV header (no 'data' chunk)")
            cid, clen = ch[:4], struct.unpack("<I", ch[4:])[0]
            if cid == b"fmt ":
                body = f.read(clen)
                if len(body) < 16:
                    raise InputError(f"{path}: truncated WAV header ('fmt ' chunk of {len(body)} bytes)")
                tag, channels, rate, _, _, bits = struct.unpack("<HHIIHH", body[:16])
                if tag == EXTENSIBLE and len(body) >= 26:
                    tag = struct.unpack("<H", body[24:26])[0]
                fmt = (tag, channels, rate, bits)
                f.seek(clen & 1, 1)
            elif cid == b"data":
                if fmt is None:
                    raise InputError(f"{path}: 'data' chunk before 'fmt ' chunk")
                data_offset = f.tell()
                break
            else:
                f.seek(clen + (clen & 1), 1)
    tag, channels, rate, bits = fmt
    if tag == PCM and bits in (16, 24, 32):
        is_float = False
    elif tag == IEEE_FLOAT and bits in (32, 64):
        is_float = True
    elif tag == PCM and bits == 8:
        raise InputError(f"{path}: 8-bit WAV; expected 16- or 24-bit integer or 32-bit float")
    else:
        raise InputError(f"{path}: unsupported WAV encoding (format {tag:#x}, {bits} bits); "
                         "expected 16/24-bit integer or 32-bit float")
    if channels < 1 or rate <= 0:
        raise InputError(f"{path}: WAV header claims {channels} channels at {rate} Hz")
    frame_bytes = channels * bits // 8
    available = (size - data_offset) // frame_bytes
    claimed = clen // frame_bytes
    # 0 and 0xFFFFFFFF are what streaming writers leave before they know the length.
    if clen in (0, 0xFFFFFFFF) or head[:4] == b"RF64":
        claimed = available
    info = WavInfo(path, rate, channels, bits, is_float, min(claimed, available), data_offset,
                   claimed if claimed > available else None)
    if info.truncation and not allow_truncated:
        raise InputError(f"{path}: {info.truncation}")
    return info


def read_salvaged(path: str | os.PathLike, warn) -> WavInfo:
    """read_info, a file cut short read as the whole frames it holds: `warn` (a callable taking one
    line) is told once, naming the file and both counts."""
    info = read_info(path, allow_truncated=True)
    if info.truncation:
        warn(f"{info.path}: {info.truncation}; reading the {info.n_frames} whole frames there")
    return info


def _to_float32(raw: bytes, info: WavInfo, native: bool = False) -> np.ndarray:
    if native and not info.is_float and info.bits in (16, 32):
        return np.frombuffer(raw, f"<i{info.bits // 8}").reshape(-1, info.channels)
    return to_float32(raw, info.bits, info.is_float, info.channels)


def iter_blocks(info: WavInfo, block_frames: int = 1 << 16, native: bool = False) -> Iterator[np.ndarray]:
    """Yield float32 blocks of shape (n, channels), full scale = ±1; with
    `native`, 16- and 32-bit integer files yield their integers as stored."""
    with open(info.path, "rb") as f:
        f.seek(info.data_offset)
        left = info.n_frames
        while left > 0:
            n = min(block_frames, left)
            raw = f.read(n * info.frame_bytes)
            if not raw:
                return
            n = len(raw) // info.frame_bytes
            yield _to_float32(raw[: n * info.frame_bytes], info, native)
            left -= n


def read_wav(path: str | os.PathLike) -> tuple[int, np.ndarray]:
    """The whole file as (rate, float32 array (n, channels))."""
    info = read_info(path)
    blocks = list(iter_blocks(info, 1 << 20))
    data = np.concatenate(blocks) if blocks else np.zeros((0, info.channels), np.float32)
    return info.rate, data


def _encode(data: np.ndarray, fmt: str) -> tuple[bytes, int, int]:
    if fmt == "float32":
        return np.asarray(data, "<f4").tobytes(), IEEE_FLOAT, 32
    x = np.clip(np.asarray(data, np.float64), -1.0, 1.0)
    if fmt == "int16":
        return np.clip(np.round(x * 32768), -32768, 32767).astype("<i2").tobytes(), PCM, 16
    if fmt == "int24":
        v = np.clip(np.round(x * 8388608), -8388608, 8388607).astype("<i4")
        return v.view(np.uint8).reshape(-1, 4)[:, :3].tobytes(), PCM, 24
    raise ValueError(f"fmt must be 'int16', 'int24' or 'float32', not {fmt!r}")


def write_wav(path: str | os.PathLike, rate: int, data: np.ndarray, fmt: str = "int16") -> None:
    """Write float data (full scale ±1, shape (n, channels)); integers are clipped."""
    data = np.asarray(data)
    if data.ndim == 1:
        data = data[:, None]
    raw, tag, bits = _encode(data, fmt)
    with open(path, "wb") as f:
        f.write(wav_header(rate, data.shape[1], bits, tag, data.shape[0]))
        f.write(raw)
