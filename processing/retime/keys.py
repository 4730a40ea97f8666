"""Keyframed animation: the JSON key format, and a BVH read as keys.

The JSON key format (what the Blender add-on will exchange; docs/RETIMING.md)::

    {
      "format": "linein-mocap-keys",
      "version": 1,
      "unit_m": 0.01,            # metres per position unit (default 1)
      "up": "z",                 # the positions' up axis: x, y or z (default z)
      "objects": {
        "hand": {
          "location_x": {"interpolation": "cubic", "keys": [[0.0, 12.5], [0.4, 20.1]]},
          "location_y": {...}, "location_z": {...},
          "rotation_euler_x": {"interpolation": "linear", "keys": [[t, v], ...]}
        }
      }
    }

Keys are [time_s, value] pairs in increasing time. "linear" channels are
evaluated piecewise linearly, "cubic" ones as a C2 cubic spline through the
keys (natural ends, scipy CubicSpline); both hold their end values outside
the keys. An object's world position is its location_x/y/z channels (world
space: a parented object should be exported baked). Any other channel is
carried along and retimed with the same map.

A BVH is keyed on every frame: the object is a named joint, its world position
is the joint's by forward kinematics (processing.bvh), in the file's units
(cm by default) with Y up.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from ..errors import InputError, MocapError, read_json

FORMAT = "linein-mocap-keys"
VERSION = 1
INTERPOLATIONS = ("linear", "cubic")
POSITION = ("location_x", "location_y", "location_z")
AXES = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0]), "z": np.array([0.0, 0.0, 1.0])}


@dataclass(frozen=True)
class Channel:
    times: np.ndarray  # key times, s, strictly increasing
    values: np.ndarray
    interpolation: str = "cubic"

    def __post_init__(self) -> None:
        if self.interpolation not in INTERPOLATIONS:
            raise MocapError(f"interpolation {self.interpolation!r}: expected linear or cubic")
        if self.times.size == 0 or np.any(np.diff(self.times) <= 0):
            raise MocapError("channel key times must be strictly increasing (and at least one key)")

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        t = np.clip(np.asarray(t, float), self.times[0], self.times[-1])
        if self.interpolation == "linear" or self.times.size < 3:
            return np.interp(t, self.times, self.values)
        return CubicSpline(self.times, self.values, bc_type="natural")(t)

    def with_times(self, times: np.ndarray) -> "Channel":
        return Channel(np.asarray(times, float), self.values, self.interpolation)


@dataclass(frozen=True)
class KeyedAnimation:
    objects: dict[str, dict[str, Channel]]
    unit_m: float = 1.0
    up: str = "z"

    def object(self, name: str) -> dict[str, Channel]:
        if name not in self.objects:
            raise MocapError(f"no object named {name!r} in the keys (objects: {', '.join(self.objects) or 'none'})")
        return self.objects[name]

    def span(self, name: str) -> tuple[float, float]:
        ch = [self.object(name)[c] for c in POSITION if c in self.object(name)]
        return min(c.times[0] for c in ch), max(c.times[-1] for c in ch)

    def position(self, name: str, t: np.ndarray) -> np.ndarray:
        """(n, 3) world position of the object at times t (a missing axis is 0)."""
        obj = self.object(name)
        if not any(c in obj for c in POSITION):
            raise MocapError(f"object {name!r} has no location_x/y/z channel to take an acceleration from")
        t = np.asarray(t, float)
        return np.stack([obj[c].evaluate(t) if c in obj else np.zeros(t.size) for c in POSITION], axis=1)

    @property
    def up_vector(self) -> np.ndarray:
        return AXES[self.up]

    def retimed(self, new_time) -> "KeyedAnimation":
        """Every key of every channel moved to new_time(old time)."""
        return KeyedAnimation({o: {c: ch.with_times(new_time(ch.times)) for c, ch in chans.items()}
                               for o, chans in self.objects.items()}, self.unit_m, self.up)

    def key_times(self) -> np.ndarray:
        return np.unique(np.concatenate([ch.times for chans in self.objects.values() for ch in chans.values()]))


def to_json(anim: KeyedAnimation) -> dict:
    return {"format": FORMAT, "version": VERSION, "unit_m": anim.unit_m, "up": anim.up,
            "objects": {o: {c: {"interpolation": ch.interpolation,
                                "keys": [[round(float(t), 6), float(v)] for t, v in zip(ch.times, ch.values)]}
                            for c, ch in chans.items()} for o, chans in anim.objects.items()}}


def from_json(doc: dict, where: str = "keys") -> KeyedAnimation:
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise InputError(f"{where}: not a key file (expected \"format\": \"{FORMAT}\")")
    if doc.get("version") != VERSION:
        raise InputError(f"{where}: version {doc.get('version')!r}; expected {VERSION}")
    up = doc.get("up", "z")
    if up not in AXES:
        raise InputError(f"{where}: up = {up!r}; expected x, y or z")
    objects: dict[str, dict[str, Channel]] = {}
    for oname, chans in (doc.get("objects") or {}).items():
        objects[oname] = {}
        for cname, ch in chans.items():
            try:
                keys = np.asarray(ch["keys"], float).reshape(-1, 2)
                objects[oname][cname] = Channel(keys[:, 0], keys[:, 1], ch.get("interpolation", "cubic"))
            except (KeyError, TypeError, ValueError) as e:
                raise InputError(f"{where}: object {oname!r} channel {cname!r}: expected "
                                 f"{{\"interpolation\": ..., \"keys\": [[t, v], ...]}} ({e})")
            except MocapError as e:
                raise InputError(f"{where}: object {oname!r} channel {cname!r}: {e}")
    if not objects:
        raise InputError(f"{where}: no objects")
    try:
        unit_m = float(doc.get("unit_m", 1.0))
    except (TypeError, ValueError):
        raise InputError(f"{where}: unit_m must be a number (metres per position unit)")
    return KeyedAnimation(objects, unit_m, up)


def read_keys(path: str | os.PathLike) -> KeyedAnimation:
    doc = read_json(path, "a key file (JSON)")
    return from_json(doc, os.fspath(path))


def write_keys(path: str | os.PathLike, anim: KeyedAnimation) -> None:
    with open(path, "w") as f:
        json.dump(to_json(anim), f, indent=1)
        f.write("\n")


def bvh_joint_position(motion, joint: str) -> np.ndarray:
    """(n_frames, 3) world position of a BVH joint (file units, file axes)."""
    return motion.world_position(motion.index(joint))


@dataclass(frozen=True)
class ObjectPath:
    """The keyed object's world position sampled every 1/rate_hz s from t0_s."""
    t0_s: float
    position: np.ndarray  # (n, 3), file units
    unit_m: float
    up: np.ndarray  # unit vector
    key_times: np.ndarray  # the keys' times (for matching the sensor's smoothing)


# A BVH's Frame Time is printed rounded (0.0333333, .0083333, 0.016667: up to 2e-5 of
# itself), so its frames' span in grid steps is a hair short of the true count
# (99.9999 for 51 frames at 30 fps). The grid covers the last key: its count is rounded UP,
# less this fraction of slack, so it ends on the last frame, never a step before it (whose
# map then ends a step early, and a map ending on the performance's last sample pushed
# that frame outside it: issue 14, point 7).
FRAME_TIME_PRINT_REL = 5e-5


def _grid(t0: float, t1: float, rate_hz: float, slack_rel: float = FRAME_TIME_PRINT_REL) -> np.ndarray:
    """Every 1/rate_hz s from t0 up to the first sample at or after t1 (less the slack)."""
    steps = (t1 - t0) * rate_hz
    n = int(np.ceil(steps - min(0.5, max(1e-9, slack_rel * steps)))) + 1
    if n < 3:
        raise MocapError(f"the keys span {t1 - t0:.3f} s: too short to retime (need 3 samples at {rate_hz:g} Hz)")
    return t0 + np.arange(n) / rate_hz


def object_path_from_keys(anim: KeyedAnimation, name: str, rate_hz: float) -> ObjectPath:
    t0, t1 = anim.span(name)
    grid = _grid(t0, t1, rate_hz)
    times = np.unique(np.concatenate([anim.object(name)[c].times for c in POSITION if c in anim.object(name)]))
    return ObjectPath(t0, anim.position(name, grid), anim.unit_m, anim.up_vector, times)


def object_path_from_bvh(motion, joint: str, rate_hz: float, unit_m: float = 0.01, up: str = "y") -> ObjectPath:
    p = bvh_joint_position(motion, joint)
    t = motion.times
    grid = _grid(t[0], t[-1], rate_hz)  # may end past the last frame: the spline extends
    pos = CubicSpline(t, p, axis=0, bc_type="natural")(grid) if len(t) >= 3 else np.interp(grid, t, p)
    return ObjectPath(float(t[0]), pos, unit_m, AXES[up], t)
