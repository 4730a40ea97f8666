"""CSV files with metadata: the header row, then `# key: JSON value` lines, then the rows.

The capture (`mocap decode`) and directions (`mocap orient`) files share it. The header
comes first so that the usual one-liners read the files as they are:
`np.loadtxt(p, delimiter=",", comments="#", skiprows=1)` (skiprows counts comment lines
too, so metadata above the header broke it), `np.genfromtxt(p, delimiter=",", names=True)`,
pandas `read_csv(p, comment="#")`. Files written with the metadata above the header
(before 18 Dec 2026) still read here.
"""
from __future__ import annotations

import json


def meta_lines(meta: dict | None) -> str:
    return "".join(f"# {k}: {json.dumps(v)}\n" for k, v in (meta or {}).items())


def head_lines(header, meta: dict | None) -> str:
    """The header row, then the metadata lines: what a file starts with."""
    return ",".join(header) + "\n" + meta_lines(meta)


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
