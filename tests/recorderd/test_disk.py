"""A full disk stops writing without crashing, never deletes a take, and recording resumes when
space returns; the sidecars place the gap. A 1 MB tmpfs is the small filesystem (needs root;
skipped otherwise). An I/O error (injected: EIO, EROFS) does the same: the writer thread lives
on, says what failed, starts a later segment, and its health and the watchdog tell the truth."""
from __future__ import annotations

import errno
import logging
import os
import shutil
import subprocess
import sys
import time

import pytest

from recorderd import segments as segments_mod
from recorderd.capture import Granted
from recorderd.config import SegmentConfig
from recorderd.segments import SegmentWriter, repair_dir
from recorderd.service import Service
from recorderd.writer_state import Stop
from recorderd.status import Health, health_of
from pcm_doubles import FakeClock, fake_factory  # the PCM double
from processing.wav import read_info
from recorderd_helpers import frame_index, ramp, segments, sidecars


@pytest.fixture
def small_fs(tmp_path):
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mnt)],
                       capture_output=True)
    if r.returncode:
        pytest.skip("cannot mount a tmpfs here (not root)")
    yield mnt
    subprocess.run(["umount", str(mnt)], check=False)


class Pacing:
    """Wraps the fake PCM: a real 2 ms per period, and a hook on chosen reads (a hook that
    returns False is tried again at the next read: it waits for the service, not the clock)."""

    def __init__(self, factory, hooks):
        self.factory, self.hooks, self.reads = factory, dict(hooks), 0

    def __call__(self, cfg):
        pcm = self.factory(cfg)
        inner = pcm.read

        def read():
            self.reads += 1
            hook = self.hooks.pop(self.reads, None)
            if hook is not None and hook() is False:
                self.hooks[self.reads + 1] = hook
            time.sleep(0.002)
            return inner()
        pcm.read = read
        return pcm


READS = 350  # periods of the full-disk run (its segments must not fill the 1 MB disk again)


@pytest.mark.parametrize("how", ["threshold", "enospc"])
def test_full_disk_stops_and_resumes(small_fs, make_config, how):
    seg = small_fs / "seg"
    ballast = small_fs / "ballast"
    seen = []

    def fill():
        free = os.statvfs(small_fs).f_bavail * os.statvfs(small_fs).f_frsize
        keep = 100_000 if how == "threshold" else 0  # below min_free_mb, or nothing at all
        fd = os.open(ballast, os.O_WRONLY | os.O_CREAT)
        try:
            os.write(fd, b"\xff" * max(0, free - keep))
        except OSError:  # ENOSPC: the disk is as full as it gets
            pass
        os.close(fd)
        seen.append(sorted(p.name for p in seg.iterdir()))

    health = []

    def free_again():
        # once the full disk has been told (a loaded machine's writer may lag the capture: a
        # fixed read count then freed the disk before the writer ever found it full)
        if Health.DISK_FULL not in [s.health for s in health]:
            return False
        ballast.unlink()

    clock = FakeClock()
    factory, _ = fake_factory(clock, {})
    pcm = Pacing(factory, {100: fill, 200: free_again})
    cfg = make_config(capture={"period_frames": 480},
                      segments={"dir": str(seg), "max_duration_s": 0.1, "sync_interval_s": 0.02,
                                "min_free_mb": 0.2 if how == "threshold" else 0.0})
    svc = Service(cfg, pcm_factory=pcm, max_frames=READS * 480, on_status=lambda s: health.append(s))
    svc.capture._clock = clock
    assert svc.run() == 0  # no crash
    names = {p.name for p in seg.iterdir()}
    assert set(seen[0]) - {n for n in seen[0] if n.endswith(".part")} <= names  # nothing deleted
    st = svc.status
    assert not ballast.exists()  # freed before the end
    assert st.frames_dropped > 0 and st.frames_written + st.frames_dropped == READS * 480
    assert Health.DISK_FULL in [s.health for s in health] and health[-1].health is Health.STOPPING
    docs = sidecars(seg)
    for p, doc in zip(segments(seg), docs):  # every segment readable, holding exactly its frames
        info = read_info(p)
        with open(p, "rb") as f:
            f.seek(info.data_offset)
            idx = frame_index(f.read())
        assert (idx == list(range(doc["first_frame"], doc["first_frame"] + len(idx)))).all()
    starts = [d["first_frame"] for d in docs]
    ends = [d["first_frame"] + read_info(p).n_frames for p, d in zip(segments(seg), docs)]
    gaps = [b - a for a, b in zip(ends, starts[1:]) if b != a]
    assert len(gaps) == 1 and gaps[0] == st.frames_dropped  # one gap, placed by the sidecars
    assert ends[-1] == READS * 480  # recording resumed and ran to the end


# --- I/O errors: one EIO (or a disk gone read-only) must not stop the recording ---------------

G = Granted("fake", 48000, 2, "S16_LE", 480, 1920)
P = 480  # frames per period fed to the writer
SEG = 2000  # frames per segment: a rotation splits a period


class _OS:
    """`os` as recorderd.segments sees it, with some functions replaced."""

    def __init__(self, **over):
        self.__dict__.update(over)

    def __getattr__(self, name):
        return getattr(os, name)


class Fault:
    """Once armed, `name` (an `os` function of recorderd.segments, or its `_fsync_dir`) raises
    `err` on its next `times` calls (None: until disarmed) made from writer method `caller`."""

    def __init__(self, monkeypatch, name, caller=None, times=1, err=errno.EIO):
        self.caller, self.left, self.err = caller, times, err
        self.armed, self.fired = False, 0
        real = getattr(segments_mod, name) if name.startswith("_") else getattr(os, name)

        def fake(*a, **kw):
            if self.armed and self.left != 0 and \
                    (caller is None or sys._getframe(1).f_code.co_name == caller):
                self.fired += 1
                if self.left is not None:
                    self.left -= 1
                raise OSError(self.err, os.strerror(self.err))
            return real(*a, **kw)
        if name.startswith("_"):
            monkeypatch.setattr(segments_mod, name, fake)
        else:
            monkeypatch.setattr(segments_mod, "os", _OS(**{name: fake}))


def _writer(d):
    """A writer on a clock of its own: it syncs (every 0.05 s) only as the test moves the clock,
    so nothing can clear an error before the test has looked at it."""
    clock = FakeClock()
    cfg = SegmentConfig(dir=str(d), max_duration_s=SEG / 48000, sync_interval_s=0.05,
                        min_free_mb=0.0)
    w = SegmentWriter(cfg, G, clock=clock)
    w.clock = clock
    w.start()
    return w


def _feed(w, start, count, tick=True):
    """Periods start..start+count-1 of the ramp, each moving the writer's clock one period on."""
    for i in range(start, start + count):
        w.clock.t += P / 48000 if tick else 0.0
        w.put(ramp(P, i * P), w.clock.t, w.clock.t)
        time.sleep(0.001)
    return start + count


def _synced(w, total):
    """Wait for the writer to have handled `total` frames and then synced (clock moved on)."""
    assert _until(lambda: w.status().frames_written + w.status().frames_dropped == total)
    w.clock.t += 1.0


def _until(cond, timeout=2.0):
    end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > end:
            return False
        time.sleep(0.005)
    return True


def _check_files(d, total, dropped):
    """Every segment readable, holding exactly its frames of the ramp; the gaps are `dropped`."""
    assert not list(d.glob("*.part")) and not (d / "quarantine").exists()
    docs = sorted(sidecars(d), key=lambda doc: doc["index"])
    spans = []
    for doc in docs:
        p = d / doc["segment"]
        info = read_info(p)
        with open(p, "rb") as f:
            f.seek(info.data_offset)
            idx = frame_index(f.read())
        assert (idx == list(range(doc["first_frame"], doc["first_frame"] + len(idx)))).all()
        spans.append((doc["first_frame"], doc["first_frame"] + len(idx)))
    assert spans[0][0] == 0 and spans[-1][1] == total
    assert sum(b[0] - a[1] for a, b in zip(spans, spans[1:])) == dropped
    assert [doc["index"] for doc in docs] == list(range(1, len(docs) + 1))  # no number skipped
    return spans


@pytest.mark.parametrize("name,caller", [("_fsync_dir", None), ("fdatasync", "_sync"),
                                         ("write", "_os_write"), ("replace", "_finish")])
def test_one_io_error_does_not_stop_recording(tmp_path, monkeypatch, caplog, name, caller):
    d = tmp_path / "seg"
    fault = Fault(monkeypatch, name, caller)
    w = _writer(d)
    i = _feed(w, 0, 12)  # two segments closed, the third under way
    assert _until(lambda: w.status().frames_written == 12 * P) and w.status().error == ""
    w.clock.t += 0.06  # one sync interval (and a bit: float sums)
    assert _until(lambda: w._last_sync == w.clock.t)  # synced; the clock stands still from here
    fault.armed = True
    if name == "fdatasync":
        w.clock.t += 0.06  # one more sync: it fails
    while not fault.fired and i < 30:  # else one period at a time until it hits
        i = _feed(w, i, 0 if name == "fdatasync" else 1, tick=False)
        _until(lambda: fault.fired, 0.2)
    assert fault.fired == 1
    assert _until(lambda: w.status().error)  # no sync since: nothing can have cleared it
    err = w.status().error
    assert err.endswith(os.strerror(errno.EIO))
    assert (str(d) if name == "_fsync_dir" else ".wav.part") in err
    assert w.is_alive()
    i = _feed(w, i, 60 - i)
    _synced(w, 60 * P)
    assert _until(lambda: w.status().error == "")  # a later segment written and synced
    st = w.status()
    assert w.is_alive() and st.frames_dropped == (P if name == "write" else 0)  # the write lost
    w.close()
    assert not w.is_alive()
    # the rename that failed left a .part: the start-up repair makes it a segment
    actions = repair_dir(str(d))
    assert len(actions) == (1 if name == "replace" else 0)
    spans = _check_files(d, 60 * P, st.frames_dropped)
    assert len([a for a, _ in spans if a >= 12 * P]) >= 2  # later audio: later segments
    errors = [r for r in caplog.records if r.levelno >= logging.ERROR]
    assert len(errors) == 1 and os.strerror(errno.EIO) in errors[0].getMessage()
    assert any("recording resumed" in r.getMessage() for r in caplog.records)


def test_read_only_card_does_not_spin(tmp_path, monkeypatch, caplog):
    d = tmp_path / "seg"
    opens = Fault(monkeypatch, "open", "_open", times=None, err=errno.EROFS)
    w = _writer(d)
    i = _feed(w, 0, 10)
    assert _until(lambda: w.status().frames_written == 10 * P)
    opens.armed = True
    i = _feed(w, i, 100)  # 1 s of a card that refuses every new file: 20 sync intervals
    assert _until(lambda: w.status().frames_written + w.status().frames_dropped == 110 * P)
    assert w.is_alive() and "Read-only file system" in w.status().error
    assert 10 <= opens.fired <= 22  # one try per sync interval, not one per period
    opens.armed = False
    i = _feed(w, i, 40)
    _synced(w, 150 * P)
    assert _until(lambda: w.status().error == "")
    st = w.status()
    w.close()
    assert st.frames_dropped > 0 and st.frames_written + st.frames_dropped == 150 * P
    assert repair_dir(str(d)) == []
    _check_files(d, 150 * P, st.frames_dropped)
    assert len([r for r in caplog.records if r.levelno >= logging.ERROR]) == 1  # logged once


@pytest.mark.parametrize("what", ["directory", "segment"])
def test_a_segment_deleted_while_written_is_noticed_and_recording_goes_on(tmp_path, caplog, what):
    """Someone deletes the segment directory, or the segment being written, mid-take: the
    writer says so at the next sync (writing on into a deleted file would lose the rest of the
    segment unnoticed, health 'recording'), makes the directory again and records on."""
    d = tmp_path / "seg"
    w = _writer(d)
    i = _feed(w, 0, 12)  # two segments closed, the third under way
    _synced(w, 12 * P)
    assert _until(lambda: w._last_sync == w.clock.t) and w.status().error == ""
    if what == "directory":
        shutil.rmtree(d)
    else:
        next(d.glob("*.wav.part")).unlink()
    w.clock.t += 0.06  # the next sync (no audio needed: the writer's own timeout) sees it
    assert _until(lambda: "deleted while being written" in w.status().error)
    assert w.is_alive()
    i = _feed(w, i, 30)
    _synced(w, i * P)
    assert _until(lambda: w.status().error == "")  # a new segment written and synced
    w.close()
    assert d.is_dir()
    later = [doc for doc in sidecars(d) if doc["first_frame"] >= 13 * P]
    assert later and later[-1]["first_frame"] + later[-1]["frames"] == i * P
    assert any("recording resumed" in r.getMessage() for r in caplog.records)


def test_unexpected_error_does_not_end_the_thread(tmp_path, caplog):
    d = tmp_path / "seg"
    w = _writer(d)
    i = _feed(w, 0, 7)
    w.put(None, 0.0, 0.0)  # a bug: not bytes
    assert _until(lambda: "TypeError" in w.status().error) and w.is_alive()
    i = _feed(w, i, 30)
    _synced(w, 37 * P)
    assert _until(lambda: w.status().error == "")
    st = w.status()
    w.close()
    assert st.frames_written + st.frames_dropped == 37 * P
    assert repair_dir(str(d)) == []
    _check_files(d, 37 * P, st.frames_dropped)
    assert any(r.exc_info for r in caplog.records)  # the traceback is in the log


def _service_with_hooks(make_config, hooks, reads):
    clock = FakeClock()
    factory, _ = fake_factory(clock, {})
    cfg = make_config(capture={"period_frames": 480},
                      segments={"max_duration_s": 0.1, "sync_interval_s": 0.02})
    seen = []
    svc = Service(cfg, pcm_factory=Pacing(factory, hooks), max_frames=reads * 480,
                  on_status=seen.append)
    svc.capture._clock = clock
    return svc, seen


def test_failing_writer_reports_error_and_keeps_the_watchdog(notify_socket, make_config,
                                                             monkeypatch):
    monkeypatch.setenv("WATCHDOG_USEC", "100000")  # ping every 50 ms
    fault = Fault(monkeypatch, "write", "_os_write", times=None)
    when = {}

    def arm():
        fault.armed, when["on"] = True, time.monotonic()

    def disarm():
        fault.armed, when["off"] = False, time.monotonic()
    svc, seen = _service_with_hooks(make_config, {60: arm, 260: disarm}, 360)
    assert svc.run() == 0
    timed = notify_socket(with_times=True)
    pings = [t for t, m in timed if m == "WATCHDOG=1"]
    assert len([t for t in pings if when["on"] + 0.06 < t < when["off"]]) >= 3  # alive: pinged
    health = [s.health for s in seen]
    failing = [s for s in seen if s.health is Health.ERROR]
    assert failing and all(os.strerror(errno.EIO) in s.error for s in failing)
    assert Health.RECORDING in health[health.index(Health.ERROR):]  # and back once writes work
    st = svc.status
    assert st.frames_dropped > 0 and st.frames_written + st.frames_dropped == 360 * 480
    assert st.error == "" and health[-1] is Health.STOPPING


def test_dead_writer_is_not_recording_and_stops_the_watchdog(notify_socket, make_config,
                                                             monkeypatch):
    monkeypatch.setenv("WATCHDOG_USEC", "100000")  # ping every 50 ms
    assert health_of(device_ok=True, ready=True, disk_full=False, locked=None,
                     writer_ok=False) is Health.ERROR
    when = {}

    def kill():  # the thread ends (as a bug past every handler would end it)
        svc.writer._q.put(Stop())
        svc.writer.join(1.0)
        assert not svc.writer.is_alive()
        when["dead"] = time.monotonic()
    svc, seen = _service_with_hooks(make_config, {100: kill}, 300)
    assert svc.run() == 0
    timed = notify_socket(with_times=True)
    pings = [t for t, m in timed if m == "WATCHDOG=1"]
    assert len([t for t in pings if t < when["dead"]]) >= 2
    assert [t for t in pings if t > when["dead"] + 0.02] == []  # systemd would restart us
    health = [s.health for s in seen]
    assert Health.RECORDING in health and Health.ERROR in health
    after = health[health.index(Health.ERROR):-1]
    assert after and all(h is Health.ERROR for h in after) and health[-1] is Health.STOPPING


def test_purge_deletes_the_oldest_offloaded_segments_first(tmp_path):
    """Oldest by the segment itself, whatever order the offload marked them in."""
    from recorderd.segments import _purge_offloaded
    for i, name in enumerate(["take-a-0001", "take-a-0002", "take-a-0003"]):
        for ext in (".wav", ".json"):
            (tmp_path / f"{name}{ext}").write_bytes(b"x")
            os.utime(tmp_path / f"{name}{ext}", (1000 + i, 1000 + i))
        (tmp_path / f"{name}.offloaded").write_text("{}")
        os.utime(tmp_path / f"{name}.offloaded", (2000 - i, 2000 - i))  # marked newest first
    left = lambda d: 3 - len(list(tmp_path.glob("*.wav")))  # noqa: E731  free = segments gone
    assert _purge_offloaded(str(tmp_path), 2, left) == 2
    assert sorted(p.name for p in tmp_path.glob("*.wav")) == ["take-a-0003.wav"]


def test_a_card_failing_from_the_start_still_sends_ready(notify_socket, make_config, monkeypatch):
    """No period ever reaches the disk: the daemon is still up (streaming, retrying), so it
    tells systemd READY=1, with the error in STATUS, rather than time out into restarts."""
    fault = Fault(monkeypatch, "write", "_os_write", times=None)
    fault.armed = True
    svc, seen = _service_with_hooks(make_config, {}, 100)
    assert svc.run() == 0
    msgs = notify_socket()
    ready = [m for m in msgs if m.startswith("READY=1")]
    assert ready and "STATUS=error" in ready[0] and os.strerror(errno.EIO) in ready[0]
    assert svc.status.frames_written == 0
