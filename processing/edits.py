"""A take's edits file (`edits.toml`): every user edit, kept apart from the captured data so
that edits are non-destructive and re-applied whenever anything upstream is recomputed.

Sections (docs/TAKE.md):
- `[[heading]]`: bone, interp ("linear" | "cubic"), keys = [[time_s, degrees], ...] (eq. 17);
- `[[warp]]`: pose constraints, validated by processing/warp.py (bone, at, dir or pos, mode, radius);
- `[retime]`: retiming peak edits, an opaque table owned by processing/retime;
- anything else is kept as it is and written back unchanged.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

import tomli_w

from .errors import InputError, MocapError, read_toml
from .heading import INTERPOLATIONS, HeadingCurve

_HEADING_KEYS = {"bone", "interp", "keys"}


@dataclass
class Edits:
    headings: dict[str, HeadingCurve] = field(default_factory=dict)
    warp: list[dict] = field(default_factory=list)  # raw [[warp]] tables (processing/warp.py parses them)
    retime: dict | None = None
    other: dict = field(default_factory=dict)  # sections we do not know: kept intact

    def set_heading(self, bone: str, keys, interp: str = "cubic") -> None:
        self.headings[bone] = HeadingCurve(bone, keys, interp)

    def warp_constraints(self):
        """The [[warp]] entries as processing.warp constraints (validated there)."""
        if not self.warp:
            return []
        from .warp import parse_constraints
        return parse_constraints(self.warp)

    def check(self, rig) -> None:
        """Every edited bone must be in the rig."""
        for name in self.headings:
            if name not in rig.names:
                raise InputError(f"[[heading]] for bone {name!r}: the rig {rig.name!r} has no such bone "
                                 f"(bones: {', '.join(rig.names)})")
        for i, c in enumerate(self.warp_constraints(), 1):
            if c.bone not in rig.names:
                raise InputError(f"[[warp]] entry {i}: the rig {rig.name!r} has no bone {c.bone!r}")

    def to_toml(self) -> dict:
        out = dict(self.other)
        if self.headings:
            out["heading"] = [{"bone": c.bone, "interp": c.interp, "keys": c.keys.tolist()}
                              for c in self.headings.values()]
        if self.warp:
            out["warp"] = self.warp
        if self.retime is not None:
            out["retime"] = self.retime
        return out


def parse_edits(data: dict, where: str = "edits") -> Edits:
    e = Edits(other={k: v for k, v in data.items() if k not in ("heading", "warp", "retime")})
    heading = data.get("heading", [])
    if not isinstance(heading, list):
        raise InputError(f"{where}: [[heading]] must be an array of tables")
    for i, h in enumerate(heading, 1):
        if not isinstance(h, dict) or "bone" not in h or "keys" not in h:
            raise InputError(f"{where}: [[heading]] entry {i} needs 'bone' and 'keys' "
                             "(keys = [[time_s, degrees], ...])")
        extra = sorted(set(h) - _HEADING_KEYS)
        if extra:
            raise InputError(f"{where}: [[heading]] entry {i}: unknown key {extra[0]!r} "
                             f"(expected {', '.join(sorted(_HEADING_KEYS))})")
        if h["bone"] in e.headings:
            raise InputError(f"{where}: two [[heading]] entries for bone {h['bone']!r}; merge their keys")
        interp = h.get("interp", "cubic")
        if interp not in INTERPOLATIONS:
            raise InputError(f"{where}: [[heading]] for bone {h['bone']!r}: interp must be one of "
                             f"{', '.join(INTERPOLATIONS)}, got {interp!r}")
        try:
            e.set_heading(h["bone"], h["keys"], interp)
        except (ValueError, TypeError):
            raise InputError(f"{where}: [[heading]] for bone {h['bone']!r}: keys must be a list of "
                             "[time_s, degrees]") from None
        except InputError as err:
            raise InputError(f"{where}: {err}") from None
    warp = data.get("warp", [])
    if not isinstance(warp, list) or not all(isinstance(w, dict) for w in warp):
        raise InputError(f"{where}: [[warp]] must be an array of tables")
    e.warp = warp
    try:
        e.warp_constraints()
    except MocapError as err:
        raise InputError(f"{where}: {err}") from None
    retime = data.get("retime")
    if retime is not None and not isinstance(retime, dict):
        raise InputError(f"{where}: [retime] must be a table")
    if retime is not None and "slow" in retime:  # take.toml's key, ignored here without a word
        raise InputError(f"{where}: [retime] slow names the slow pass in the take's take.toml, not in its "
                         f"edits (this [retime] holds retiming peak edits); move it there")
    e.retime = retime
    return e


def load_edits(path: str | os.PathLike) -> Edits:
    """The edits file; a missing file is no edits."""
    path = os.fspath(path)
    if not os.path.lexists(path):
        return Edits()
    return parse_edits(read_toml(path, "an edits file (TOML)"), path)


def save_edits(path: str | os.PathLike, edits: Edits) -> None:
    """Write atomically (a crash leaves the old file or the new one)."""
    path = os.fspath(path)
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:
        tomli_w.dump(edits.to_toml(), f)
    os.replace(tmp, path)
