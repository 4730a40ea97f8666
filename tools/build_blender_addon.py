"""Zip the Blender add-on for Edit > Preferences > Get Extensions > Install from Disk
(`make blender-addon`): blender_manifest.toml at the zip's root, no caches.

    python tools/build_blender_addon.py blender/linein_mocap out/linein_mocap.zip
"""
import sys
import zipfile
from pathlib import Path


def build(src: Path, out: Path) -> int:
    if not (src / "blender_manifest.toml").is_file():
        sys.exit(f"{src}: no blender_manifest.toml (not an extension folder)")
    files = sorted(p for p in src.rglob("*") if p.is_file() and "__pycache__" not in p.parts)
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for p in files:
            z.write(p, p.relative_to(src))
    print(f"{out}: {len(files)} files")
    return 0


if __name__ == "__main__":
    sys.exit(build(Path(sys.argv[1]), Path(sys.argv[2])))
