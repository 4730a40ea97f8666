"""The segment writer: one thread that owns the files.

The capture loop hands it periods (`put`), losses (`gap`) and requests
(`rotate`, `close`); it cuts the one stream into WAV segments at exact frame
counts, so segment N+1 starts with the frame after segment N's last even when
a period straddles the boundary.

Crash safety, on every `sync_interval_s`: fdatasync the data, then patch the
header's sizes to what is now durable. The header therefore never claims more
than the disk holds; after power loss or kill -9 at most the last interval is
missing, and `repair_dir` at start-up fixes the header of whatever a crash left
(`NAME.wav.part`) and renames it. A file with no usable header is rebuilt from
its sidecar, or, without one, moved to `quarantine/` (never deleted).

An I/O error (EIO, a card gone read-only...) never stops the thread: it is
recorded in the status, logged once, the segment it hit is closed as well as
the disk allows (left as `.part` if it cannot be renamed), and the next data
starts a new segment; if that fails too, a new one is tried once per sync
interval, and the audio meanwhile is counted as dropped. ENOSPC/EDQUOT take the
disk-full path instead.
"""
from __future__ import annotations

import errno
import logging
import os
import queue
import threading
import time
from dataclasses import dataclass
from typing import Callable

from processing.core.wavheader import HEADER_BYTES, parse_header, wav_header

from . import __version__
from .capture import Granted
from .config import SegmentConfig
from .formats import FORMATS, SampleFormat
from .sidecar import SIDECAR_VERSION, read_sidecar, sidecar_path, write_sidecar
from .writer_state import Audio, DecodeState, Gap, Rotate, Stop, WriterFailure

NEW_SUFFIX = ".new"  # a segment file being created, before its header is in place

log = logging.getLogger("recorderd.segments")

_SILENCE_CHUNK_FRAMES = 1 << 16  # a long gap is written in pieces of this many frames
_RESUME_MIN_S = 1.0  # audio that must fit before writing resumes after a full disk
_FULL = (errno.ENOSPC, errno.EDQUOT)


def free_bytes(path: str) -> int:
    st = os.statvfs(path)
    return st.f_bavail * st.f_frsize


@dataclass(frozen=True)
class WriterStatus:
    segment: str  # name of the segment being written ("" when none)
    segments_done: int
    frames_written: int  # into segments, silence included
    frames_dropped: int  # not written: the disk was full or failing
    overruns: int
    overrun_frames: int
    disk_full: bool
    free_mb: float
    error: str  # the I/O error the writer is failing with ("" when writing works)


class _Segment:
    def __init__(self, part: str, fd: int, doc: dict):
        self.part, self.fd, self.doc = part, fd, doc
        self.final = part[: -len(".part")]
        self.sidecar = sidecar_path(self.final)
        self.frames = 0
        self.dirty = False  # sidecar has news (an overrun) not yet written
        self.failed = False  # an I/O error ended it: closing it cannot prove writing works again


class SegmentWriter(threading.Thread):
    def __init__(self, cfg: SegmentConfig, granted: Granted, *, calibration: dict | None = None,
                 free: Callable[[str], int] = free_bytes, clock: Callable[[], float] = time.monotonic):
        super().__init__(name="segment-writer", daemon=True)
        self.cfg, self.granted = cfg, granted
        self._calibration = calibration  # for the next segment's sidecar
        self._polarity: dict | None = None  # the decoder's latest decision
        self.fmt: SampleFormat = FORMATS[granted.format]
        self.fb = granted.channels * self.fmt.bytes
        self.limit = max(1, min(round(cfg.max_duration_s * granted.rate_hz),
                                (cfg.max_bytes - HEADER_BYTES) // self.fb))
        self._free, self._clock = free, clock
        self._q: queue.Queue = queue.Queue()
        self.ready = threading.Event()  # set once the first period is durable on disk
        os.makedirs(cfg.dir, exist_ok=True)
        self.stream = _stream_name(cfg.dir, cfg.prefix)
        self._cur: _Segment | None = None
        self._index = 0
        self._stream_frame = 0
        self._written = self._dropped = self._overruns = self._overrun_frames = 0
        self._done = 0
        self._free_mb = free(cfg.dir) / 1e6
        self._fail = WriterFailure()  # I/O errors and a full disk: writer_state.py
        self._last_sync = clock()

    # --- called from the capture thread -------------------------------------------------
    def put(self, data: bytes, t_mono: float, t_wall: float) -> None:
        self._q.put(Audio(data, t_mono, t_wall))

    def gap(self, frames: int, t_mono: float, t_wall: float) -> None:
        self._q.put(Gap(frames, t_mono, t_wall))

    def rotate(self) -> None:
        self._q.put(Rotate())

    def decode_state(self, state: DecodeState) -> None:
        """From the decoder's thread: the sidecars follow the calibration and the polarity."""
        self._q.put(state)

    def close(self, timeout: float = 2.0) -> None:
        self._q.put(Stop())
        self.join(timeout)

    def status(self) -> WriterStatus:
        cur = self._cur
        return WriterStatus(os.path.basename(cur.final) if cur else "", self._done, self._written,
                            self._dropped, self._overruns, self._overrun_frames,
                            self._fail.disk_full, self._free_mb, self._fail.error)

    # --- the thread ---------------------------------------------------------------------
    def run(self) -> None:
        while True:
            wait = max(0.0, self.cfg.sync_interval_s - (self._clock() - self._last_sync))
            try:
                item = self._q.get(timeout=wait)
            except queue.Empty:
                item = None
            if isinstance(item, Stop):
                self._guarded(self._finish)
                return
            self._guarded(self._handle, item)

    def _handle(self, item) -> None:
        if isinstance(item, Audio):
            self._write(item.data, item.t_mono, item.t_wall, silence=False)
        elif isinstance(item, Gap):
            self._gap(item.frames, item.t_mono, item.t_wall)
        elif isinstance(item, Rotate):
            self._finish()
        elif isinstance(item, DecodeState):
            self._follow_decoder(item)
        if self._clock() - self._last_sync >= self.cfg.sync_interval_s:
            self._sync()

    def _guarded(self, fn: Callable, *args) -> None:
        """The last line of defence: a bug must not end the thread (the queue would grow
        without bound and nothing more be written). I/O errors are handled where they happen."""
        try:
            fn(*args)
        except Exception as e:
            self._fail.io_error(f"segment writer: {type(e).__name__}: {e}")
            if self._fail.first_report(("bug", repr(e))):
                log.exception("segment writer: unexpected error, carrying on")
            if self._cur is not None:
                self._cur.failed = True
                try:
                    self._finish()
                except Exception:
                    self._cur = None
                    log.exception("segment writer: closing the segment failed too")

    def _gap(self, frames: int, t_mono: float, t_wall: float) -> None:
        self._overruns += 1
        self._overrun_frames += frames
        rate = self.granted.rate_hz
        done = 0
        while done < frames:
            k = min(_SILENCE_CHUNK_FRAMES, frames - done)
            self._write(bytes(k * self.fb), t_mono + done / rate, t_wall + done / rate, silence=True)
            done += k

    def _write(self, data: bytes, t_mono: float, t_wall: float, *, silence: bool) -> None:
        n, off, rate = len(data) // self.fb, 0, self.granted.rate_hz
        while off < n:
            if self._cur is None and not self._open(t_mono + off / rate, t_wall + off / rate):
                self._drop(n - off)
                return
            cur = self._cur
            k = min(n - off, self.limit - cur.frames)
            if silence:
                cur.doc["overruns"].append({"frame": cur.frames, "stream_frame": self._stream_frame,
                                            "frames": k})
                cur.dirty = True
            wrote = self._os_write(cur, data[off * self.fb:(off + k) * self.fb])
            cur.frames += wrote
            self._written += wrote
            self._stream_frame += wrote
            off += wrote
            if wrote < k:  # disk full or failing mid-write: keep what is whole, stop writing
                if silence:
                    cur.doc["overruns"][-1]["frames"] = wrote
                self._drop(n - off)
                cur.failed = True
                self._finish()
                return
            if not self.ready.is_set():
                try:
                    os.fdatasync(cur.fd)
                    self._patch(cur)
                except OSError as e:
                    self._io_error("sync", cur.part, e)
                    cur.failed = True
                    self._finish()
                    continue  # the rest of this block: into a new segment, or dropped
                self.ready.set()
            if cur.frames >= self.limit:
                self._finish()

    def _drop(self, frames: int) -> None:
        self._dropped += frames
        self._stream_frame += frames

    def _io_error(self, what: str, path: str, e: OSError) -> None:
        """Note an I/O error: full disk -> the disk-full state; anything else -> failing (see
        writer_state.py). Logged once per kind until writing works again."""
        if e.errno in _FULL:
            if self._fail.full():
                log.error("DISK FULL: %s failed: %s: %s; recording resumes when space returns",
                          what, path, e.strerror)
            return
        msg = f"{path}: {e.strerror or e}"
        self._fail.io_error(msg)
        if self._fail.first_report((what, e.errno)):
            log.error("%s failed: %s", what, msg)

    def _resumed(self, cur: _Segment) -> None:
        log.warning("recording resumed: %s written and synced (after: %s)",
                    os.path.basename(cur.final), self._fail.error)
        self._fail.resumed()

    def _follow_decoder(self, st: DecodeState) -> None:
        """The next segment's sidecar names the calibration; a new polarity decision is noted
        in the current one at once (written at the next sync), never silently."""
        self._calibration = st.calibration
        if st.polarity is not None and st.polarity != self._polarity:
            self._polarity = st.polarity
            if self._cur is not None:
                self._cur.doc["polarity"].append(st.polarity)
                self._cur.dirty = True

    def _os_write(self, cur: _Segment, buf: bytes) -> int:
        """Write whole frames; on an error return how many made it (a partial frame is cut off)."""
        view, done = memoryview(buf), 0
        try:
            while done < len(buf):
                done += os.write(cur.fd, view[done:])
            return len(buf) // self.fb
        except OSError as e:
            self._io_error("write", cur.part, e)
            whole = done // self.fb
            try:
                os.ftruncate(cur.fd, HEADER_BYTES + (cur.frames + whole) * self.fb)
            except OSError as e2:  # a partial frame may stay; repair_dir cuts it at start-up
                self._io_error("truncate", cur.part, e2)
            return whole

    def _may_write(self) -> bool:
        need = self.cfg.min_free_mb * 1e6
        if self._fail.disk_full:  # after ENOSPC, resume only with room for a second of audio
            need = max(need, _RESUME_MIN_S * self.granted.rate_hz * self.fb)
        try:
            free = self._free(self.cfg.dir)
            if free < need and self.cfg.purge_offloaded:
                free = _purge_offloaded(self.cfg.dir, need, self._free)
        except OSError as e:
            self._io_error("free space check", self.cfg.dir, e)
            if self._cur is not None:
                self._cur.failed = True  # _sync closes it
            return False
        self._free_mb = free / 1e6
        if free < need:
            if self._fail.full():
                log.error("DISK FULL: %.1f MB free in %s, below segments.min_free_mb = %g; "
                          "not writing (nothing deleted), still decoding and streaming",
                          free / 1e6, self.cfg.dir, self.cfg.min_free_mb)
            return False
        if self._fail.space_back():
            log.warning("disk space back (%.1f MB free): recording resumes", free / 1e6)
        return True

    def _open(self, t_mono: float, t_wall: float) -> bool:
        if not self._fail.may_start_segment:
            return False  # _sync re-checks the disk once per interval, not per period
        self._fail.segment_started()
        try:  # removed while recording (a clean-up gone too far): made again, as at start
            os.makedirs(self.cfg.dir, exist_ok=True)
        except OSError as e:
            self._io_error("making the segment directory", self.cfg.dir, e)
            return False
        if not self._may_write():
            return False
        index = self._index + 1  # taken only by a segment that starts: no gaps in the numbers
        part = os.path.join(self.cfg.dir, f"{self.stream}-{index:04d}.wav.part")
        g = self.granted
        doc = {"version": SIDECAR_VERSION, "segment": os.path.basename(part[:-5]),
               "stream": self.stream, "index": index, "first_frame": self._stream_frame,
               "monotonic_s": round(t_mono, 6), "wall_time_s": round(t_wall, 6),
               "wall_time": time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(t_wall))
               + f".{int(t_wall % 1 * 1e6):06d}Z",
               "rate_hz": g.rate_hz, "channels": g.channels, "format": g.format, "device": g.device,
               "period_frames": g.period_frames, "buffer_frames": g.buffer_frames,
               "overruns": [], "daemon_version": __version__, "calibration": self._calibration,
               "polarity": [self._polarity] if self._polarity else [],
               "frames": None, "complete": False}
        fd = None
        new = part + NEW_SUFFIX
        try:
            # the header is written under another name and the file renamed: a kill between
            # creating it and writing its header leaves no headerless segment, only a `.new`
            # that never held audio (repair_dir removes it)
            fd = os.open(new, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            os.write(fd, self._header(0))
            if os.path.exists(part):
                raise FileExistsError(errno.EEXIST, "segment exists", part)
            os.rename(new, part)
            new = None
            cur = _Segment(part, fd, doc)
            write_sidecar(cur.sidecar, doc)
        except OSError as e:
            self._io_error("starting a segment", part, e)
            if fd is not None:  # no audio in it yet
                for undo in (lambda: os.close(fd), lambda: os.unlink(new or part)):
                    try:
                        undo()
                    except OSError:
                        pass
            return False
        self._cur, self._index = cur, index
        log.info("segment %s started at stream frame %d", doc["segment"], self._stream_frame)
        return True

    def _header(self, n_frames: int) -> bytes:
        g = self.granted
        return wav_header(g.rate_hz, g.channels, self.fmt.bits, self.fmt.wav_tag, n_frames)

    def _patch(self, cur: _Segment) -> None:
        os.pwrite(cur.fd, self._header(cur.frames), 0)

    def _sync(self) -> None:
        self._last_sync = self._clock()
        self._fail.synced()  # while failing: one new segment per interval
        cur = self._cur
        if cur is not None:
            try:
                os.fdatasync(cur.fd)  # the data first ...
                self._patch(cur)  # ... then a header that claims no more than is durable
                if os.fstat(cur.fd).st_nlink == 0:  # writing on would go nowhere, unnoticed
                    raise OSError(errno.ENOENT, "deleted while being written; its audio is lost")
            except OSError as e:  # what the kernel could not write back is gone: end here
                self._io_error("sync", cur.part, e)
                cur.failed = True
                self._finish()
                cur = None
        if cur is not None:
            ok = True
            if cur.dirty:
                try:
                    write_sidecar(cur.sidecar, cur.doc)
                    cur.dirty = False
                except OSError as e:  # the audio is fine; tried again at the next sync
                    self._io_error("sidecar", cur.sidecar, e)
                    ok = False
            if ok and self._fail.failing and not cur.failed:
                self._resumed(cur)
        if not self._may_write() and self._cur is not None:
            self._finish()  # below the threshold during a segment: close it cleanly

    def _finish(self) -> None:
        """Close the segment as well as the disk allows. Whatever fails, the file stays (as
        `.part` if its header or rename may not have reached the disk: repair_dir fixes it)."""
        cur, self._cur = self._cur, None
        if cur is None:
            return
        ok, errors = True, self._fail.errors
        try:
            self._patch(cur)
            os.fdatasync(cur.fd)
        except OSError as e:
            self._io_error("closing", cur.part, e)
            ok = False
        try:
            os.close(cur.fd)
        except OSError as e:
            self._io_error("closing", cur.part, e)
            ok = False
        cur.doc.update(frames=cur.frames if ok else None, complete=ok)
        try:
            write_sidecar(cur.sidecar, cur.doc)
        except OSError as e:  # the start-of-segment sidecar is still there
            self._io_error("sidecar", cur.sidecar, e)
        name = cur.part
        if ok:
            try:
                os.replace(cur.part, cur.final)
                name = cur.final
                _fsync_dir(self.cfg.dir)
            except OSError as e:
                self._io_error("rename" if name == cur.part else "directory sync",
                               cur.part if name == cur.part else self.cfg.dir, e)
                ok = False
        self._done += 1
        if ok:
            log.info("segment %s closed: %d frames", os.path.basename(name), cur.frames)
            if self._fail.failing and not cur.failed and self._fail.errors == errors:
                self._resumed(cur)
        else:
            log.warning("segment %s closed after an I/O error: %d frames written",
                        os.path.basename(name), cur.frames)


def _stream_name(d: str, prefix: str) -> str:
    base = f"{prefix}-{time.strftime('%Y%m%dT%H%M%SZ', time.gmtime())}"
    names = os.listdir(d)
    name, i = base, 1
    while any(n.startswith(name + "-") for n in names):
        i += 1
        name = f"{base}.{i}"
    return name


def _fsync_dir(d: str) -> None:
    fd = os.open(d, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _purge_offloaded(d: str, need: float, free: Callable[[str], int]) -> int:
    """Delete segments marked offloaded (`NAME.offloaded`), oldest first (by when the
    segment was last written, not when it was marked), until `need` is free."""
    def age(mark: str) -> float:
        wav = os.path.join(d, mark[: -len(".offloaded")] + ".wav")
        return os.path.getmtime(wav if os.path.exists(wav) else os.path.join(d, mark))
    marks = sorted((n for n in os.listdir(d) if n.endswith(".offloaded")), key=age)
    have = free(d)
    for m in marks:
        if have >= need:
            break
        stem = os.path.join(d, m[: -len(".offloaded")])
        for p in (stem + ".wav", stem + ".json", stem + ".offloaded"):
            try:
                os.unlink(p)
            except FileNotFoundError:
                pass
        log.warning("purged offloaded segment %s", os.path.basename(stem))
        have = free(d)
    return have


# --- start-up repair -------------------------------------------------------------------

def repair_dir(d: str) -> list[str]:
    """Fix what a crash left in `d`; returns one line per action taken."""
    if not os.path.isdir(d):
        return []
    actions = []
    for n in sorted(os.listdir(d)):
        p = os.path.join(d, n)
        if n.endswith(".json.tmp"):
            os.unlink(p)
            continue
        if n.endswith(".wav.part" + NEW_SUFFIX):
            if os.path.getsize(p) <= HEADER_BYTES:
                os.unlink(p)  # killed before its header was in place: it never held audio
                continue
            # audio goes in only after the rename (never here), but kept if so: repaired as a part
            os.replace(p, p[: -len(NEW_SUFFIX)])
            p, n = p[: -len(NEW_SUFFIX)], n[: -len(NEW_SUFFIX)]
        if n.endswith(".wav.part") or n.endswith(".wav"):
            a = _repair_one(d, p)
            if a:
                actions.append(a)
                log.warning("%s", a)
    if actions:
        _fsync_dir(d)
    return actions


def _repair_one(d: str, p: str) -> str | None:
    part = p.endswith(".part")
    final = p[: -len(".part")] if part else p
    side = sidecar_path(final)
    doc = read_sidecar(side)
    size = os.path.getsize(p)
    with open(p, "rb") as f:
        hdr = parse_header(f.read(HEADER_BYTES))
    if hdr is None:
        fmt = FORMATS.get((doc or {}).get("format", ""))
        if fmt is None or not doc.get("rate_hz") or not doc.get("channels"):
            qd = os.path.join(d, "quarantine")
            os.makedirs(qd, exist_ok=True)
            os.replace(p, os.path.join(qd, os.path.basename(p)))
            if os.path.exists(side):
                os.replace(side, os.path.join(qd, os.path.basename(side)))
            return f"{os.path.basename(p)}: no WAV header and no sidecar; moved to quarantine/"
        channels, rate, claimed = doc["channels"], doc["rate_hz"], None
        data = max(0, size - HEADER_BYTES) if size >= HEADER_BYTES else 0
    else:
        tag, channels, rate, bits, claimed = hdr
        fmt = next((f for f in FORMATS.values() if f.wav_tag == tag and f.bits == bits), None)
        if fmt is None:
            return None  # not one of ours
        data = size - HEADER_BYTES
    fb = channels * fmt.bytes
    frames = data // fb
    if not part and claimed == frames * fb and data == claimed:
        return None  # a complete, consistent segment
    with open(p, "r+b") as f:
        if size < HEADER_BYTES:
            f.truncate(0)
        f.truncate(HEADER_BYTES + frames * fb)
        f.seek(0)
        f.write(wav_header(rate, channels, fmt.bits, fmt.wav_tag, frames))
        f.flush()
        os.fdatasync(f.fileno())
    if doc is not None:
        doc.update(frames=frames, complete=False,
                   repaired={"header_claimed_frames": None if claimed is None else claimed // fb,
                             "file_held_frames": frames})
        write_sidecar(side, doc)
    if part:
        os.replace(p, final)
    what = "no header" if claimed is None else f"header claimed {claimed // fb} frames"
    return f"{os.path.basename(p)}: {what}, file holds {frames}; repaired as {os.path.basename(final)}"
