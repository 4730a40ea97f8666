"""CSV files with a metadata preamble: `# key: JSON value` lines, then a header row.

The capture (`mocap decode`) and directions (`mocap orient`) files share it.
"""
from __future__ import annotations

import json


def meta_lines(meta: dict | None) -> str:
    return "".join(f"# {k}: {json.dumps(v)}\n" for k, v in (meta or {}).items())


def split_meta_csv(lines) -> tuple[dict, list[str] | None, list[str]]:
    """(metadata, header columns or None, data lines) from an iterable of lines."""
    meta, header, rows = {}, None, []
    for line in lines:
        if line.startswith("#"):
            k, _, v = line[1:].partition(":")
            try:
                meta[k.strip()] = json.loads(v)
            except json.JSONDecodeError:
                meta[k.strip()] = v.strip()
        elif header is None:
            header = line.strip().split(",")
        elif line.strip():
            rows.append(line)
    return meta, header, rows
