"""Rigs: the skeleton a take animates (docs/RIG.md).

A rig is a TOML file: a root joint (fixed or keyed position), bones with a
parent, a length, a rest direction and optionally the sensor that drives
them, and the axis convention of the export. Everything is in the project's
world frame (SIGNAL.md: right-handed, z up, x the actor's facing during
calibration) and in metres; the export converts.

Ready rigs live in processing/rigs/ and are loaded by name (`arm`,
`arm_leg`, `full_body`).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .core.layout import N_SENSORS
from .errors import InputError, read_toml

PRESET_DIR = Path(__file__).with_name("rigs")
SENSORS = tuple(f"s{i + 1}" for i in range(N_SENSORS))
UNSENSED_RULES = ("parent", "rest")  # follow the parent's rotation / keep the rest direction in the world
ROOT = "root"  # the parent name of bones attached to the root joint

_BONE_KEYS = {"name", "parent", "length_m", "rest", "sensor", "unsensed", "offset_m", "joint"}
JOINTS = ("ball", "hinge")  # the joint at a bone's start: any turn / about one axis across the bones (a knee)
_ROOT_KEYS = {"name", "position_m", "keys"}
_EXPORT_KEYS = {"units_per_m", "x", "y", "z", "euler"}
EULER_ORDERS = ("auto", "XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
_TOP_KEYS = {"name", "description", "root", "export", "bone"}


@dataclass(frozen=True)
class Bone:
    name: str
    parent: int  # index into Rig.bones, -1: starts at the root joint
    length_m: float
    rest: np.ndarray  # (3,) unit direction of the bone in the rest pose, world frame
    sensor: str | None  # "s1".."s5", or None
    unsensed: str  # what an undriven bone does: "parent" or "rest"
    offset_m: np.ndarray  # (3,) start offset from the root joint (root children only)
    joint: str = "ball"  # the joint at the bone's start: "ball" or "hinge" (hinge.py)


@dataclass(frozen=True)
class Rig:
    name: str
    bones: tuple[Bone, ...]  # parents before children
    root_name: str
    root_position_m: np.ndarray  # (3,)
    root_keys: np.ndarray | None  # (k, 4): time_s, x, y, z (m); None: the root stays put
    export_axes: np.ndarray  # (3, 3) world vector -> export vector (a proper rotation)
    units_per_m: float  # export length unit (100: centimetres)
    euler_order: str = "auto"  # BVH rotation order for every joint, or "auto": per bone (export.py)

    @property
    def names(self) -> list[str]:
        return [b.name for b in self.bones]

    def index(self, name: str) -> int:
        for i, b in enumerate(self.bones):
            if b.name == name:
                return i
        raise InputError(f"rig {self.name!r} has no bone {name!r} (bones: {', '.join(self.names)})")

    def children(self, i: int) -> list[int]:
        return [k for k, b in enumerate(self.bones) if b.parent == i]

    @property
    def sensors(self) -> list[str]:
        return sorted({b.sensor for b in self.bones if b.sensor})

    def check_sensors(self, available, where: str = "the capture") -> None:
        """Every sensor a bone needs must be in `available` (e.g. the directions' sensors)."""
        available = set(available)
        for b in self.bones:
            if b.sensor and b.sensor not in available:
                raise InputError(f"rig {self.name!r}: bone {b.name!r} is driven by sensor {b.sensor}, "
                                 f"which {where} does not have (it has {', '.join(sorted(available)) or 'none'})")

    def root_positions(self, times_s: np.ndarray) -> np.ndarray:
        """(n, 3) root joint position at each time (keys linearly interpolated, held at the ends)."""
        t = np.asarray(times_s, float)
        if self.root_keys is None:
            return np.broadcast_to(self.root_position_m, (len(t), 3)).copy()
        k = self.root_keys
        return np.stack([np.interp(t, k[:, 0], k[:, 1 + a]) for a in range(3)], axis=1)

    def rest_vectors(self) -> np.ndarray:
        """(bones, 3) length × rest direction."""
        return np.array([b.length_m * b.rest for b in self.bones])


def load_rig(source: str | os.PathLike) -> Rig:
    """A rig from a TOML file, or a preset by name (`arm`, `arm_leg`, `full_body`)."""
    path = Path(source)
    if not path.is_file() and (PRESET_DIR / f"{source}.toml").exists():  # (a folder named so is not a rig)
        path = PRESET_DIR / f"{source}.toml"
    if not path.exists():
        raise InputError(f"{path}: no such rig file (presets: {', '.join(presets())})")
    data = read_toml(path, "a rig file (TOML)")
    try:
        return parse_rig(data, default_name=path.stem)
    except InputError as e:
        raise InputError(f"{path}: {e}") from None


def presets() -> list[str]:
    return sorted(p.stem for p in PRESET_DIR.glob("*.toml"))


def _vec(value, what: str, unit: bool = False) -> np.ndarray:
    try:
        v = np.asarray(value, float)
    except (TypeError, ValueError):
        v = None
    if v is None or v.shape != (3,) or not np.all(np.isfinite(v)):
        raise InputError(f"{what} must be three numbers, got {value!r}")
    if unit:
        n = np.linalg.norm(v)
        if n < 1e-9:
            raise InputError(f"{what} must be a non-zero direction, got {value!r}")
        v = v / n
    return v


def _unknown(table: dict, allowed: set, what: str) -> None:
    extra = sorted(set(table) - allowed)
    if extra:
        raise InputError(f"{what}: unknown key {extra[0]!r} (expected {', '.join(sorted(allowed))})")


def _axes(table: dict) -> np.ndarray:
    """`x = "+z"` means: world x becomes export +Z. Default: Y up, facing +Z (BVH's usual frame)."""
    spec = {"x": table.get("x", "+z"), "y": table.get("y", "+x"), "z": table.get("z", "+y")}
    m = np.zeros((3, 3))
    for col, (world_axis, target) in enumerate(spec.items()):
        if not (isinstance(target, str) and len(target) == 2 and target[0] in "+-"
                and target[1].lower() in "xyz"):
            raise InputError(f"[export] {world_axis} must be like \"+y\" or \"-z\", got {target!r}")
        m["xyz".index(target[1].lower()), col] = 1.0 if target[0] == "+" else -1.0
    if not np.isclose(abs(np.linalg.det(m)), 1.0) or np.linalg.det(m) < 0:
        raise InputError(f"[export] axes {spec} must map world x, y, z to three different export axes "
                         "keeping handedness (a rotation, not a mirror)")
    return m


def parse_rig(data: dict, default_name: str = "rig") -> Rig:
    _unknown(data, _TOP_KEYS, "rig")
    name = str(data.get("name", default_name))
    root = data.get("root", {})
    _unknown(root, _ROOT_KEYS, "[root]")
    export = data.get("export", {})
    _unknown(export, _EXPORT_KEYS, "[export]")
    units = export.get("units_per_m", 100.0)
    if not isinstance(units, (int, float)) or not units > 0:
        raise InputError(f"[export] units_per_m must be a positive number, got {units!r}")

    euler = export.get("euler", "auto")
    if euler not in EULER_ORDERS:
        raise InputError(f"[export] euler must be one of {', '.join(EULER_ORDERS)}, got {euler!r}")
    keys = None
    if "keys" in root:
        try:
            keys = np.asarray(root["keys"], float)
        except (TypeError, ValueError):
            keys = np.zeros((0, 0))
        if keys.ndim != 2 or keys.shape[1] != 4 or len(keys) == 0:
            raise InputError("[root] keys must be a list of [time_s, x, y, z]")
        if np.any(np.diff(keys[:, 0]) <= 0):
            raise InputError("[root] keys must have strictly increasing times")

    raw = data.get("bone", [])
    if not raw:
        raise InputError("rig has no [[bone]] entries")
    by_name: dict[str, dict] = {}
    for k, b in enumerate(raw):
        if not isinstance(b, dict) or "name" not in b:
            raise InputError(f"[[bone]] number {k + 1} has no name")
        _unknown(b, _BONE_KEYS, f"bone {b['name']!r}")
        if b["name"] in by_name or b["name"] == ROOT:
            raise InputError(f"bone name {b['name']!r} is used twice (or is the reserved name 'root')")
        by_name[b["name"]] = b
    order = _topological(by_name)
    index = {n: i for i, n in enumerate(order)}
    bones = []
    for n in order:
        b = by_name[n]
        length = b.get("length_m")
        if not isinstance(length, (int, float)) or not length > 0:
            raise InputError(f"bone {n!r}: length_m must be a positive number of metres, got {length!r}")
        sensor = b.get("sensor")
        if sensor is not None and sensor not in SENSORS:
            raise InputError(f"bone {n!r}: sensor must be one of {', '.join(SENSORS)}, got {sensor!r}")
        rule = b.get("unsensed", "parent")
        if rule not in UNSENSED_RULES:
            raise InputError(f"bone {n!r}: unsensed must be one of {', '.join(UNSENSED_RULES)}, got {rule!r}")
        parent = b.get("parent", ROOT)
        joint = b.get("joint", "ball")
        if joint not in JOINTS:
            raise InputError(f"bone {n!r}: joint must be one of {', '.join(JOINTS)}, got {joint!r}")
        if joint == "hinge" and not (sensor and parent != ROOT and by_name[parent].get("sensor")):
            raise InputError(f"bone {n!r}: a hinge joint needs a sensor on the bone and on its parent "
                             f"(it sets which way the bone leans from the two sensors' tilts)")
        if parent != ROOT and "offset_m" in b:
            raise InputError(f"bone {n!r}: offset_m is only for bones attached to the root "
                             f"(it starts where {parent!r} ends)")
        bones.append(Bone(name=n, parent=-1 if parent == ROOT else index[parent], length_m=float(length),
                          rest=_vec(b.get("rest"), f"bone {n!r}: rest", unit=True), sensor=sensor,
                          unsensed=rule, offset_m=_vec(b.get("offset_m", [0, 0, 0]), f"bone {n!r}: offset_m"),
                          joint=joint))
    used = [b.sensor for b in bones if b.sensor]
    dup = sorted({s for s in used if used.count(s) > 1})
    if dup:
        raise InputError(f"sensor {dup[0]} drives more than one bone")
    return Rig(name=name, bones=tuple(bones), root_name=str(root.get("name", "root")),
               root_position_m=_vec(root.get("position_m", [0, 0, 0]), "[root] position_m"),
               root_keys=keys, export_axes=_axes(export), units_per_m=float(units),
               euler_order=euler)


def _topological(by_name: dict[str, dict]) -> list[str]:
    """Bone names, parents first (file order otherwise); unknown parents and cycles are errors."""
    for n, b in by_name.items():
        p = b.get("parent", ROOT)
        if p != ROOT and p not in by_name:
            raise InputError(f"bone {n!r}: unknown parent {p!r} (bones: {', '.join(by_name)}, or 'root')")
    order: list[str] = []
    state: dict[str, int] = {}  # 1: on the path being visited, 2: done

    def visit(n: str, path: list[str]) -> None:
        if state.get(n) == 2:
            return
        if state.get(n) == 1:
            cyc = path[path.index(n):] + [n]
            raise InputError(f"bones form a cycle: {' -> '.join(cyc)} (each bone needs a parent chain "
                             "ending at 'root')")
        state[n] = 1
        p = by_name[n].get("parent", ROOT)
        if p != ROOT:
            visit(p, path + [n])
        state[n] = 2
        order.append(n)

    for n in by_name:
        visit(n, [])
    return order
