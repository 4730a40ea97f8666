"""The Blender add-on's tests: Blender as a Python module (bpy) in its own venv
(.venv-blender, made by `make test`), calling the main venv's `mocap` (LINEIN_MOCAP, default
REPO/.venv/bin/mocap). Without bpy (the main venv) this folder is not collected."""
from __future__ import annotations

import importlib.util
import os
import subprocess
import tempfile
from pathlib import Path

import pytest

if importlib.util.find_spec("bpy") is None:
    collect_ignore_glob = ["test_*.py"]
else:
    # Blender's user folders (where the extension gets installed) in a scratch place, before bpy loads
    _USER = tempfile.mkdtemp(prefix="linein-blender-user-")
    os.environ.setdefault("BLENDER_USER_RESOURCES", _USER)
    os.environ.setdefault("BLENDER_USER_CONFIG", os.path.join(_USER, "config"))
    os.environ.setdefault("BLENDER_USER_EXTENSIONS", os.path.join(_USER, "extensions"))

REPO = Path(__file__).resolve().parents[2]
ADDON_ZIP = REPO / "out" / "linein_mocap.zip"
ADDON = "bl_ext.user_default.linein_mocap"


def mocap_path() -> str:
    return os.environ.get("LINEIN_MOCAP", str(REPO / ".venv" / "bin" / "mocap"))


def mocap(*args, check=True) -> subprocess.CompletedProcess:
    done = subprocess.run([mocap_path(), *map(str, args)], capture_output=True, text=True)
    if check and done.returncode:
        raise AssertionError(f"mocap {' '.join(map(str, args))}: {done.stderr.strip()}")
    return done


@pytest.fixture(scope="session")
def addon():
    """The add-on installed from the zip `make blender-addon` builds, as a user would."""
    import bpy

    if not Path(mocap_path()).is_file():
        pytest.fail(f"{mocap_path()}: the main venv's mocap is missing (make env, or set LINEIN_MOCAP)")
    if not ADDON_ZIP.is_file():
        pytest.fail(f"{ADDON_ZIP}: build it with `make blender-addon`")
    bpy.ops.extensions.package_install_files(filepath=str(ADDON_ZIP), repo="user_default",
                                             enable_on_install=True)
    prefs = bpy.context.preferences.addons[ADDON].preferences
    prefs.mocap_path = mocap_path()
    return prefs


@pytest.fixture
def scene(addon):
    """An empty scene for each test."""
    import bpy

    for coll in (bpy.data.objects, bpy.data.actions, bpy.data.armatures):
        for item in list(coll):
            coll.remove(item)
    sc = bpy.context.scene
    sc.timeline_markers.clear()
    sc.frame_set(1)
    s = sc.linein
    s.take_dir, s.sensor, s.bone, s.whole_armature = "", "", "", False
    s.last_command = s.last_error = s.last_output = s.constraints = ""
    return sc


def make_take(base: Path, motion: str, fps: int, *recorder: str) -> Path:
    """A simulated take folder: `mocap simulate take` (with its truth), a range recording and
    its board calibration, take.toml."""
    base.mkdir(parents=True, exist_ok=True)
    mocap("simulate", "range", "--board-seed", 5, "-o", base / "range")
    mocap("calibrate-range", base / "range.wav", "-o", base / "board.toml")
    mocap("simulate", "take", "--motion", motion, "--speed", 0.5, "--board-seed", 5, *recorder, "-o", base / "src" / "rec")
    take = base / "take"
    take.mkdir()
    (take / "rec.wav").symlink_to(base / "src" / "rec.wav")
    (take / "take.toml").write_text(f'range = "{base / "board.toml"}"\nrig = "full_body"\n[export]\nfps = {fps}\n')
    return take


@pytest.fixture(scope="session")
def take(tmp_path_factory):
    return make_take(tmp_path_factory.mktemp("blender") / "wave", "arm-wave", 30)


def addon_module(name: str):
    """A module of the installed add-on (for its helpers: F-curves across Blender versions)."""
    import importlib

    return importlib.import_module(f"{ADDON}.{name}")
