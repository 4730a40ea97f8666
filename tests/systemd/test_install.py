"""tools/install-device into a scratch root (DESTDIR-style; no running systemd needed), the
tree it leaves, a second run that changes nothing, drop-ins that follow the config, and
tools/uninstall-device, which removes it all but the recordings.

One real install per module (~20 s: a venv and pip install of the device extra); the tests
below run in file order against it, the last one uninstalls."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PREFIX = "opt/linein-mocap"

pytestmark = [
    pytest.mark.skipif(os.geteuid() != 0, reason="tmpfiles in a scratch root chowns: needs root"),
    pytest.mark.skipif(shutil.which("systemd-sysusers") is None, reason="systemd missing"),
]


def install(root: Path, *args: str) -> subprocess.CompletedProcess:
    r = subprocess.run([str(SRC / "tools" / "install-device"), "--root", str(root), *args],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    return r


def snapshot(root: Path) -> dict[str, tuple]:
    """Every path with its type, mode, owner, size, mtime and link target."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for n in dirnames + filenames:
            p = Path(dirpath) / n
            st = p.lstat()
            out[str(p.relative_to(root))] = (st.st_mode, st.st_uid, st.st_gid, st.st_size,
                                             st.st_mtime_ns, os.readlink(p) if p.is_symlink() else "")
    return out


def passwd_entry(root: Path, name: str, db: str = "passwd") -> list[str]:
    for line in (root / "etc" / db).read_text().splitlines():
        f = line.split(":")
        if f[0] == name:
            return f
    raise AssertionError(f"{name} not in {db}")


SRC = REPO  # replaced by a snapshot of the checkout in the fixture


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    """A snapshot of the checkout (so that the sources cannot change between two runs),
    installed into an empty scratch root."""
    global SRC
    SRC = tmp_path_factory.mktemp("checkout")
    for part in ("pyproject.toml", "README.md", "processing", "recorderd", "tools", "systemd"):
        src = REPO / part
        if src.is_dir():
            shutil.copytree(src, SRC / part, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(src, SRC / part)
    root = tmp_path_factory.mktemp("scratch-root")
    yield root, install(root)


def test_tree_has_unit_user_dirs_config_and_is_enabled(root):
    root, _ = root
    unit = root / "usr/local/lib/systemd/system/recorderd.service"
    assert unit.read_text() == (SRC / "systemd/recorderd.service").read_text()
    assert (root / "usr/local/lib/sysusers.d/recorderd.conf").read_bytes() == \
        (SRC / "systemd/sysusers.d/recorderd.conf").read_bytes()
    assert (root / "usr/local/lib/tmpfiles.d/recorderd.conf").read_bytes() == \
        (SRC / "systemd/tmpfiles.d/recorderd.conf").read_bytes()
    default = (SRC / "systemd/recorderd.toml").read_text()
    assert (root / "etc/recorderd/recorderd.toml").read_text() == default
    assert (root / PREFIX / "share/linein-mocap/recorderd.toml").read_text() == default
    wants = root / "etc/systemd/system/multi-user.target.wants/recorderd.service"
    assert wants.is_symlink() and os.readlink(wants).endswith("/systemd/system/recorderd.service")

    user = passwd_entry(root, "recorderd")
    assert user[5:] == ["/var/lib/recorderd", "/usr/sbin/nologin"]
    for g in ("audio", "dialout"):
        assert "recorderd" in passwd_entry(root, g, "group")[3].split(",")
    seg = (root / "var/lib/recorderd/segments").stat()
    assert oct(seg.st_mode & 0o7777) == "0o2770"
    assert (seg.st_uid, seg.st_gid) == (int(user[2]), int(user[3]))
    assert os.access(root / PREFIX / "bin/recorderd-offload", os.X_OK)


def test_the_installed_environment_checks_the_installed_config(root):
    root, _ = root
    r = subprocess.run([str(root / PREFIX / "bin/recorderd"), "--check-config",
                        "--config", str(root / "etc/recorderd/recorderd.toml")],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and ": ok: " in r.stdout, r.stdout + r.stderr


def test_the_environment_holds_the_device_extra_only(root):
    root, _ = root
    py = str(root / PREFIX / "bin/python")
    r = subprocess.run([py, "-m", "pip", "list", "--format=freeze"], capture_output=True,
                       text=True, timeout=60)
    have = {line.split("==")[0].lower().replace("_", "-") for line in r.stdout.split()}
    assert {"linein-mocap", "pyalsaaudio", "pyserial", "numpy", "scipy"} <= have
    assert not have & {"matplotlib", "dtaidistance", "pytest", "hypothesis", "bvhio"}
    r = subprocess.run([py, "-c", "import alsaaudio, recorderd.service"], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr


def test_second_run_changes_nothing(root):
    root, _ = root
    before = snapshot(root)
    r = install(root)
    assert snapshot(root) == before
    assert "installed " not in r.stdout and "nothing changed" in r.stdout, r.stdout


def test_drop_ins_follow_the_config(root):
    root, _ = root
    config = root / "etc/recorderd/recorderd.toml"
    default = config.read_text()
    dropin = root / "etc/systemd/system/recorderd.service.d/50-network.conf"
    try:
        assert "output" not in tomllib.loads(default)  # so a table can be appended
        config.write_text(default + '\n[output]\nudp = ["192.168.7.2:9000", "127.0.0.1:9001"]\n')
        install(root, "--allow", "10.0.0.0/24")
        text = dropin.read_text()
        assert re.findall(r"^IPAddressAllow=(\S+)$", text, re.M) == ["192.168.7.2/32", "10.0.0.0/24"]
        # The edited config is never overwritten by a re-run, and --allow is remembered.
        assert "192.168.7.2" in config.read_text()
        install(root)
        assert dropin.read_text() == text
        r = subprocess.run(["systemd-analyze", "security", "--offline=yes", "--threshold=20",
                            f"--root={root}", "recorderd.service"],
                           capture_output=True, text=True, timeout=60)
        level = float(re.search(r"Overall exposure level for \S+: (\d+\.\d)", r.stdout).group(1))
        assert r.returncode == 0 and level <= 2.0, r.stdout
    finally:
        config.write_text(default)
        (root / "etc/recorderd/allow.conf").unlink()
    install(root)
    assert not dropin.exists()


@pytest.mark.parametrize("bad,error", [
    ('[led]\nname = 5\n', "led.name = 5: expected a string"),
    ('[output\nudp = ["10.0.0.2:9000"]\n', "not valid TOML"),
    ('output = 5\n', "output = 5: expected a table [output]"),
])
def test_a_broken_config_stops_the_install_before_any_drop_in(root, bad, error):
    """The daemon's one-line error, no traceback, and no drop-in derived from what it refuses
    (a wrong-typed led.name wrote an LED drop-in and tmpfiles rule before the check failed)."""
    root, _ = root
    config = root / "etc/recorderd/recorderd.toml"
    default = config.read_text()
    before = snapshot(root / "etc")
    try:
        config.write_text(bad)
        r = subprocess.run([str(SRC / "tools" / "install-device"), "--root", str(root)],
                           capture_output=True, text=True, timeout=600)
    finally:
        config.write_text(default)
    assert r.returncode != 0 and error in r.stderr and "Traceback" not in r.stderr, r.stderr
    after = snapshot(root / "etc")
    assert {k for k in after if "recorderd.toml" not in k} == \
        {k for k in before if "recorderd.toml" not in k}  # nothing added, nothing removed
    assert not (root / "etc/tmpfiles.d/recorderd-led.conf").exists()


def test_uninstall_removes_it_and_keeps_the_recordings(root):
    root, _ = root
    take = root / "var/lib/recorderd/segments/take-20261213-0001.wav"
    take.write_bytes(b"RIFF")
    r = subprocess.run([str(SRC / "tools/uninstall-device"), "--root", str(root)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    for gone in ("usr/local/lib/systemd/system/recorderd.service",
                 "usr/local/lib/sysusers.d/recorderd.conf", "usr/local/lib/tmpfiles.d/recorderd.conf",
                 "etc/systemd/system/multi-user.target.wants/recorderd.service",
                 "etc/recorderd/recorderd.toml", PREFIX):
        assert not (root / gone).exists() and not (root / gone).is_symlink(), gone
    assert take.read_bytes() == b"RIFF"
    before = snapshot(root)
    r = subprocess.run([str(SRC / "tools/uninstall-device"), "--root", str(root)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and snapshot(root) == before
