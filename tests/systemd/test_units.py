"""The unit files checked by systemd's own tools: `systemd-analyze verify` with an ExecStart
that exists here (stderr must be empty: unknown keys only warn), and
`systemd-analyze security --offline` at exposure <= 2.0; plus the properties the issue
asks for, read from the file so that an edit that drops one fails here."""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SYSTEMD = REPO / "systemd"
UNIT = SYSTEMD / "recorderd.service"

pytestmark = pytest.mark.skipif(shutil.which("systemd-analyze") is None,
                                reason="systemd-analyze missing (tools/install-system-deps)")


def runnable_copy(tmp_path: Path, text: str | None = None) -> Path:
    """The unit with ExecStart pointed at this environment's recorderd (which exists)."""
    exe = Path(sys.executable).parent / "recorderd"
    assert exe.exists()
    text = (UNIT.read_text() if text is None else text).replace(
        "/opt/linein-mocap/bin/recorderd", str(exe))
    p = tmp_path / "recorderd.service"
    p.write_text(text)
    return p


def analyze(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["systemd-analyze", *args], capture_output=True, text=True, timeout=60)


def directives(text: str) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for line in text.splitlines():
        if "=" in line and not line.lstrip().startswith(("#", ";", "[")):
            k, v = line.split("=", 1)
            out.setdefault(k.strip(), []).append(v.strip())
    return out


def test_verify_is_clean(tmp_path):
    r = analyze("verify", str(runnable_copy(tmp_path)))
    assert r.returncode == 0 and r.stderr == "" and r.stdout == "", r.stderr + r.stdout


def test_verify_would_catch_a_typo(tmp_path):
    """The check above can fail: an unknown key is only a warning, on stderr."""
    bad = UNIT.read_text().replace("NoNewPrivileges=yes", "NoNewPrivilege=yes")
    r = analyze("verify", str(runnable_copy(tmp_path, bad)))
    assert "Unknown key" in r.stderr


def exposure(unit: Path, *extra: str) -> tuple[int, float]:
    r = analyze("security", "--offline=yes", "--threshold=20", *extra, str(unit))
    m = re.search(r"Overall exposure level for \S+: (\d+\.\d)", r.stdout)
    assert m, r.stdout + r.stderr
    return r.returncode, float(m.group(1))


def test_security_exposure_at_most_2(tmp_path):
    rc, level = exposure(runnable_copy(tmp_path))
    assert rc == 0 and level <= 2.0, level


def test_security_threshold_is_real(tmp_path):
    """Without the hardening the same command fails: the threshold is enforced."""
    plain = "[Service]\nType=notify\nExecStart=/opt/linein-mocap/bin/recorderd\n"
    rc, level = exposure(runnable_copy(tmp_path, plain))
    assert rc != 0 and level > 2.0


def test_the_properties_the_device_needs():
    d = directives(UNIT.read_text())
    one = {k: v[-1] for k, v in d.items()}
    assert one["Type"] == "notify" and one["WatchdogSec"] and one["Restart"] == "on-failure"
    assert one["User"] == "recorderd" and set(one["SupplementaryGroups"].split()) >= {"audio", "dialout"}
    assert one["ProtectSystem"] == "strict" and one["NoNewPrivileges"] == "yes"
    assert one["DevicePolicy"] == "closed" and "PrivateDevices" not in d
    allowed = {v.split()[0] for v in d["DeviceAllow"]}
    assert "char-alsa" in allowed and {"char-ttyUSB", "char-ttyACM"} <= allowed
    assert one["CapabilityBoundingSet"] == ""
    assert set(one["RestrictAddressFamilies"].split()) == {"AF_UNIX", "AF_INET", "AF_INET6"}
    assert one["IPAddressDeny"] == "any" and "localhost" in one["IPAddressAllow"]
    assert "@system-service" in d["SystemCallFilter"]
    assert one["StateDirectory"] == "recorderd" and d["ReadWritePaths"]
    # Recording starts at boot with or without a network.
    for k in ("After", "Wants", "Requires", "BindsTo"):
        assert all("network" not in v for v in d.get(k, []))


def test_restarts_never_trip_the_start_limit():
    """Automatic restarts come at least RestartSec apart, so within StartLimitIntervalSec at
    most interval/RestartSec + 1 starts happen: fewer than StartLimitBurst."""
    d = {k: v[-1] for k, v in directives(UNIT.read_text()).items()}
    sec = lambda v: float(v.rstrip("s"))  # noqa: E731
    assert sec(d["StartLimitIntervalSec"]) > 0  # limited, not disabled...
    assert sec(d["StartLimitIntervalSec"]) // sec(d["RestartSec"]) + 1 < int(d["StartLimitBurst"])
    assert sec(d["TimeoutStopSec"]) <= 30


def test_sysusers_and_tmpfiles_agree_with_the_unit():
    users = (SYSTEMD / "sysusers.d" / "recorderd.conf").read_text()
    assert re.search(r"^u\s+recorderd\s", users, re.M)
    assert re.search(r"^m\s+recorderd\s+audio$", users, re.M)
    assert re.search(r"^m\s+recorderd\s+dialout$", users, re.M)
    tmp = (SYSTEMD / "tmpfiles.d" / "recorderd.conf").read_text()
    seg = re.search(r"^d\s+(/var/lib/recorderd/segments)\s+(\d+)\s+recorderd\s+recorderd", tmp, re.M)
    assert seg, tmp
    from recorderd.config import SegmentConfig, DaemonConfig
    assert seg.group(1) == SegmentConfig().dir  # the daemon's default is where the unit writes
    assert DaemonConfig().state_dir == "/var/lib/" + directives(UNIT.read_text())["StateDirectory"][-1]
