"""The unit's SystemCallFilter= against what the daemon really calls: the decoding daemon
(numpy, scipy, ALSA, the UDP sink, the segment writer) is run under strace the way the unit
runs it, and every system call it makes must be one the filter lets through (a filtered
call fails with EPERM, quietly breaking whatever made it); and every file it writes must lie
in its segment or state directory, the only ones ProtectSystem=strict leaves writable."""
from __future__ import annotations

import os
import re
import shutil
import signal
import socket
import subprocess
from functools import lru_cache
from pathlib import Path

import pytest

from test_daemon_as_unit import UNIT, rendered, running_unit, seconds, unit_value

pytestmark = [
    pytest.mark.skipif(shutil.which("strace") is None, reason="strace missing (tools/install-system-deps)"),
    pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="systemd-analyze missing"),
]


@lru_cache(maxsize=None)
def expand(item: str) -> frozenset:
    """A syscall group (@name, recursively) or a single call, as systemd defines it."""
    if not item.startswith("@"):
        return frozenset([item])
    out = subprocess.run(["systemd-analyze", "syscall-filter", item], capture_output=True,
                         text=True, check=True).stdout.splitlines()[1:]
    names = [w.strip() for w in out if w.strip() and not w.strip().startswith("#")]
    return frozenset().union(*(expand(n) for n in names)) if names else frozenset()


def unit_allows() -> set:
    """The unit's SystemCallFilter= lines in order: an allow list, then removals (~) and
    additions, as systemd.exec(5) describes them."""
    allowed = None
    for line in UNIT.read_text().splitlines():
        if not line.startswith("SystemCallFilter="):
            continue
        v = line.split("=", 1)[1].strip()
        deny = v.startswith("~")
        names = set().union(*(expand(i) for i in v.lstrip("~").split()))
        if allowed is None:
            assert not deny, "the first SystemCallFilter= must be an allow list"
            allowed = names
        else:
            allowed = allowed - names if deny else allowed | names
    return allowed


CALL = re.compile(r"^\d+\s+(?:<\.\.\. )?([a-z0-9_]+)(?:\(| resumed>)")


def test_expansion_sanity():
    assert {"read", "write", "openat"} <= unit_allows()
    assert "reboot" not in unit_allows() and "setrlimit" not in unit_allows()


def test_decoding_daemon_calls_only_what_the_filter_allows(tmp_path):
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    log = tmp_path / "strace.txt"
    extra = f'[decode]\nenabled = true\n[output]\nudp = ["127.0.0.1:{rx.getsockname()[1]}"]\n'
    tracer = ("strace", "-f", "-qq", "-o", str(log))
    with running_unit(tmp_path, extra, tracer, rendered()) as (proc, notify, _, _s):
        t_ready = notify.wait_for("READY=1", timeout=seconds(unit_value("TimeoutStartSec")))
        notify.pump(t_ready + 4.0)
        # SIGTERM to the daemon (strace's child), as systemd would send it; strace follows.
        kids = Path(f"/proc/{proc.pid}/task/{proc.pid}/children").read_text().split()
        assert kids, "strace has no child"
        os.kill(int(kids[0]), signal.SIGTERM)
        proc.communicate(timeout=seconds(unit_value("TimeoutStopSec")) + 10)
    rx.close()
    assert any("frames/s" in m and not m.endswith(" 0.0 frames/s") for _, m in notify.got
               if m.startswith("STATUS=")), "the daemon never decoded"
    used = {m.group(1) for line in log.read_text().splitlines() if (m := CALL.match(line))}
    assert len(used) > 20, used
    blocked = sorted(used - unit_allows())
    assert blocked == [], f"called but filtered by the unit: {blocked}"

    # ProtectSystem=strict: the only places written are the configured segment and state
    # directories (the unit's StateDirectory=), and /dev/null (the test's ALSA file PCM).
    writable = (str(tmp_path / "segments") + "/", str(tmp_path / "state") + "/", "/dev/null")
    written = set()
    for line in log.read_text().splitlines():
        m = WRITE.match(line)
        if m and " = -1 " not in line:
            written.update(p for p in m.groups() if p)
    outside = sorted(p for p in written
                     if not (p + "/").startswith(writable) and not p.startswith(writable)
                     and not p.endswith(".pyc") and ".pyc." not in p)  # Python's cache: optional
    assert written and outside == [], outside


WRITE = re.compile(r'^\d+\s+(?:openat\(AT_FDCWD, "([^"]+)", [^)]*O_(?:WRONLY|RDWR|CREAT)'
                   r'|(?:mkdir|unlink|rmdir|rename)\("([^"]+)"(?:, "([^"]+)")?)')
