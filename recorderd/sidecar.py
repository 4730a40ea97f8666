"""The JSON sidecar beside each segment (`NAME.json` for `NAME.wav`): what `mocap decode`
needs to stitch segments and place gaps. Keys are documented in docs/RECORDERD.md.

Written atomically (temporary file, fsync, rename) so that a crash leaves
either the old or the new sidecar, never half of one.
"""
from __future__ import annotations

import json
import os

SIDECAR_VERSION = 1


def sidecar_path(wav_path: str) -> str:
    base = wav_path[: -len(".part")] if wav_path.endswith(".part") else wav_path
    return (base[: -len(".wav")] if base.endswith(".wav") else base) + ".json"


def write_sidecar(path: str, doc: dict) -> None:
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(doc, f, indent=1, sort_keys=True)
        f.write("\n")
        f.flush()
        os.fdatasync(f.fileno())
    os.replace(tmp, path)


def read_sidecar(path: str) -> dict | None:
    """The sidecar, or None if missing or unreadable (repair then works from the WAV alone)."""
    try:
        with open(path) as f:
            doc = json.load(f)
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) else None
