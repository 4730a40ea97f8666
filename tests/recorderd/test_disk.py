"""A full disk stops writing without crashing, never deletes a take, and recording resumes when
space returns; the sidecars place the gap. A 1 MB tmpfs is the small filesystem (needs root;
skipped otherwise)."""
from __future__ import annotations

import os
import subprocess
import time

import pytest

from recorderd.service import Service
from recorderd.status import Health
from test_capture import FakeClock, fake_factory  # the PCM double
from processing.wav import read_info
from recorderd_helpers import frame_index, segments, sidecars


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
    """Wraps the fake PCM: a real 2 ms per period, and a hook on chosen reads."""

    def __init__(self, factory, hooks):
        self.factory, self.hooks, self.reads = factory, hooks, 0

    def __call__(self, cfg):
        pcm = self.factory(cfg)
        inner = pcm.read

        def read():
            self.reads += 1
            if self.reads in self.hooks:
                self.hooks[self.reads]()
            time.sleep(0.002)
            return inner()
        pcm.read = read
        return pcm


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

    clock = FakeClock()
    factory, _ = fake_factory(clock, {})
    pcm = Pacing(factory, {100: fill, 200: lambda: ballast.unlink()})
    cfg = make_config(capture={"period_frames": 480},
                      segments={"dir": str(seg), "max_duration_s": 0.1, "sync_interval_s": 0.02,
                                "min_free_mb": 0.2 if how == "threshold" else 0.0})
    health = []
    svc = Service(cfg, pcm_factory=pcm, max_frames=350 * 480, on_status=lambda s: health.append(s))
    svc.capture._clock = clock
    assert svc.run() == 0  # no crash
    names = {p.name for p in seg.iterdir()}
    assert set(seen[0]) - {n for n in seen[0] if n.endswith(".part")} <= names  # nothing deleted
    st = svc.status
    assert st.frames_dropped > 0 and st.frames_written + st.frames_dropped == 350 * 480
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
    assert ends[-1] == 350 * 480  # recording resumed and ran to the end
