"""tools/offload: finished segments and sidecars copied and confirmed, then marked with the
`NAME.offloaded` file that the daemon's optional purge looks for; the segment being written
is left alone, a second run copies nothing, a failed copy marks nothing."""
from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from recorderd import segments as recorder_segments

REPO = Path(__file__).resolve().parents[2]
OFFLOAD = REPO / "tools" / "offload"

pytestmark = pytest.mark.skipif(shutil.which("rsync") is None,
                                reason="rsync missing (tools/install-system-deps installs it)")


def offload(*args) -> subprocess.CompletedProcess:
    return subprocess.run([str(OFFLOAD), *map(str, args)], capture_output=True, text=True,
                          timeout=60)


@pytest.fixture
def segdir(tmp_path):
    d = tmp_path / "segments"
    d.mkdir()
    for i, stem in enumerate(["take-0001", "take-0002"]):
        (d / f"{stem}.wav").write_bytes(bytes([i]) * (1000 + i))
        (d / f"{stem}.json").write_text(json.dumps({"segment": stem, "complete": True}))
    (d / "take-0003.wav.part").write_bytes(b"still being written")
    (d / "take-0003.json").write_text(json.dumps({"segment": "take-0003", "complete": False}))
    return d


def test_copies_finished_segments_and_marks_them(segdir, tmp_path):
    dest = tmp_path / "usb" / "takes"
    r = offload(dest, "--dir", segdir)
    assert r.returncode == 0, r.stderr
    assert "2 of 2 segments copied" in r.stdout
    assert sorted(p.name for p in dest.iterdir()) == [
        "take-0001.json", "take-0001.wav", "take-0002.json", "take-0002.wav"]
    for stem in ("take-0001", "take-0002"):
        assert (dest / f"{stem}.wav").read_bytes() == (segdir / f"{stem}.wav").read_bytes()
        mark = json.loads((segdir / f"{stem}.offloaded").read_text())
        assert mark["dest"] == str(dest)
        assert mark["files"] == {f"{stem}.wav": (segdir / f"{stem}.wav").stat().st_size,
                                 f"{stem}.json": (segdir / f"{stem}.json").stat().st_size}
    assert not (segdir / "take-0003.offloaded").exists()


def test_second_run_copies_nothing_and_a_new_segment_alone(segdir, tmp_path):
    dest = tmp_path / "dest"
    assert offload(dest, "--dir", segdir).returncode == 0
    r = offload(dest, "--dir", segdir)
    assert r.returncode == 0 and "nothing to copy" in r.stdout
    (segdir / "take-0003.wav.part").rename(segdir / "take-0003.wav")  # the writer closed it
    r = offload(dest, "--dir", segdir, "--dry-run")
    assert r.stdout.split() == ["take-0003.wav", "take-0003.json"]
    assert not (dest / "take-0003.wav").exists()
    r = offload(dest, "--dir", segdir)
    assert "1 of 1 segments copied" in r.stdout and (segdir / "take-0003.offloaded").exists()


def test_a_failed_copy_marks_nothing(segdir, tmp_path):
    blocker = tmp_path / "not-a-dir"
    blocker.write_text("")
    r = offload(blocker, "--dir", segdir)
    assert r.returncode == 2
    assert r.stderr.strip() == f"offload: error: {blocker}: exists and is not a directory"
    r = offload("nosuchhost.invalid:takes/", "--dir", segdir)
    assert r.returncode == 2 and r.stderr.startswith("offload: error: rsync to nosuchhost.invalid:takes/ failed")
    assert not list(segdir.glob("*.offloaded"))
    r = offload(tmp_path / "d", "--dir", tmp_path / "nope")
    assert r.stderr.strip() == f"offload: error: {tmp_path / 'nope'}: no such segments directory"


def test_the_daemons_purge_takes_only_marked_segments(segdir, tmp_path):
    """The marker contract with recorderd's segments.purge_offloaded."""
    assert offload(tmp_path / "dest", "--dir", segdir).returncode == 0
    (segdir / "take-0003.wav.part").rename(segdir / "take-0003.wav")  # finished, not offloaded
    recorder_segments._purge_offloaded(str(segdir), need=float("inf"), free=lambda d: 0)
    left = sorted(p.name for p in segdir.iterdir())
    assert left == ["take-0003.json", "take-0003.wav"]
