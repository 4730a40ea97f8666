"""The thesis's retiming (§5.3): paired peaks and linear redistribution.

The k-th peak of the keyed object's curve is paired with the k-th peak of the
sensor's curve; keys at an object peak move to its sensor peak's time, keys
between two peaks are spread linearly between the two new times, which is a
piecewise linear time map through the pairs.

First and last keys: keys before the first pair keep their spacing and move by
the first pair's shift (slope 1), keys after the last pair by the last pair's
shift. The thesis does not say; this keeps the animator's timing where the
sensor gives no evidence. A key that the rule puts outside the performance is
an error, not a silent clamp.

The peaks file (JSON) holds both peak lists; the user edits it (adds, deletes
or moves a peak on either curve) and `mocap retime --peaks FILE` re-applies it
instead of detecting peaks again. With a take folder the same table lives in
the take's edits.toml as [retime] (docs/TAKE.md), next to the other edits.
"""
from __future__ import annotations

import json
import os

import numpy as np

from ..errors import InputError, MocapError, read_json
from .timemap import TimeMap, piecewise_linear

FORMAT = "linein-mocap-peaks"
VERSION = 1
POLICIES = ("strict", "in-order")


def pair(object_s: np.ndarray, sensor_s: np.ndarray, policy: str = "strict") -> tuple[np.ndarray, np.ndarray]:
    """Pairs (object time, sensor time). "strict" needs equal counts (the thesis: the user
    fixes the peaks until they match); "in-order" pairs the first min(n, m) of each,
    which is what the method does unattended when the counts differ."""
    object_s, sensor_s = np.sort(np.asarray(object_s, float)), np.sort(np.asarray(sensor_s, float))
    if policy not in POLICIES:
        raise MocapError(f"pairing {policy!r}: expected one of {', '.join(POLICIES)}")
    if object_s.size == 0 or sensor_s.size == 0:
        raise MocapError("peak pairing needs at least one peak on each curve")
    if object_s.size != sensor_s.size and policy == "strict":
        raise MocapError(f"cannot pair peaks: the keyed object has {object_s.size}, the sensor "
                         f"{sensor_s.size}; edit the peaks file (--peaks) or use --method dtw")
    k = min(object_s.size, sensor_s.size)
    return object_s[:k], sensor_s[:k]


def peaks_map(object_s: np.ndarray, sensor_s: np.ndarray) -> TimeMap:
    """Piecewise linear through the pairs; slope 1 beyond the first and last (see above)."""
    if object_s.size == 1:
        return TimeMap(np.r_[object_s[0], object_s[0] + 1.0], np.r_[sensor_s[0], sensor_s[0] + 1.0],
                       np.full(2, np.nan))
    return piecewise_linear(object_s, sensor_s)


def peaks_table(object_name: str, sensor_name: str, object_s, sensor_s, settings: dict) -> dict:
    """The peaks as one JSON/TOML table (the peaks file, or a take's edits.toml [retime])."""
    return {"object": object_name, "sensor": sensor_name,
            "object_peaks_s": [round(float(t), 4) for t in object_s],
            "sensor_peaks_s": [round(float(t), 4) for t in sensor_s],
            "detection": {k: v for k, v in settings.items() if v is not None}}


def peaks_from_table(doc: dict, where: str) -> tuple[np.ndarray, np.ndarray]:
    try:
        obj = np.sort(np.asarray(doc["object_peaks_s"], float).ravel())
        sen = np.sort(np.asarray(doc["sensor_peaks_s"], float).ravel())
    except (KeyError, TypeError, ValueError):
        raise InputError(f"{where}: object_peaks_s and sensor_peaks_s must be lists of seconds") from None
    return obj, sen


def write_peaks(path: str | os.PathLike, object_name: str, sensor_name: str, object_s, sensor_s,
                settings: dict) -> None:
    doc = {"format": FORMAT, "version": VERSION,
           "note": "edit either list (add, delete or move peaks, times in seconds); "
                   "`mocap retime ... --peaks THIS_FILE` re-applies it",
           **peaks_table(object_name, sensor_name, object_s, sensor_s, settings)}
    with open(path, "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")


def read_peaks(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    where = os.fspath(path)
    doc = read_json(path, "a peaks file (JSON)")
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise InputError(f"{where}: not a peaks file (expected \"format\": \"{FORMAT}\")")
    return peaks_from_table(doc, where)
