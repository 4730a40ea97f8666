"""The actor's performance: one sensor's calibrated accelerations over time.

From a take folder (its segments decoded as one stream, its board calibration;
docs/TAKE.md) or from a capture file plus a calibration file (a board file from
`mocap calibrate-range` or a session file). The sensor is named s1..s5, or by
the rig bone it drives when the take has a rig. Only good frames are used
(locked, not clipped, not suspect).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.layout import N_SENSORS
from ..errors import InputError, MocapError
from .readings import channel_times, slot_timing

SENSORS = tuple(f"s{i + 1}" for i in range(N_SENSORS))
MIN_FRAMES = 8
RANGE_G = 2.0  # the accelerometer's full scale (SIGNAL.md: about +-2 g); beyond it an axis saturates
SATURATION_MARGIN_G = 0.03  # a saturated axis calibrates to within the range calibration's error of it


@dataclass(frozen=True)
class Performance:
    time_s: np.ndarray  # (n,) good frames' times
    acc_g: np.ndarray  # (n, 3) the sensor's calibrated specific force, g, sensor frame
    sensor: str
    saturated: np.ndarray | None = None  # (n,) bool: an axis at the rail (|f| only a lower bound)

    @property
    def span(self) -> tuple[float, float]:
        return float(self.time_s[0]), float(self.time_s[-1])

    def cut(self, t0: float, t1: float) -> "Performance":
        """Only the acted part (a take begins with its calibration poses)."""
        if not t1 > t0:
            raise MocapError(f"--span {t0:g}:{t1:g}: the end must come after the start")
        sel = (self.time_s >= t0) & (self.time_s <= t1)
        if sel.sum() < MIN_FRAMES:
            a, b = self.span
            raise MocapError(f"--span {t0:g}:{t1:g} holds {int(sel.sum())} good frames; "
                             f"the performance spans {a:.2f}-{b:.2f} s")
        return Performance(self.time_s[sel], self.acc_g[sel], self.sensor,
                           None if self.saturated is None else self.saturated[sel])


def saturated(acc_g: np.ndarray) -> np.ndarray:
    """(n, 3) bool: the axes that read at the sensor's rail, where the true specific force may
    be larger (the magnitude there is only a lower bound)."""
    return np.abs(np.asarray(acc_g, float)) >= RANGE_G - SATURATION_MARGIN_G


def sensor_index(name: str, bones: dict[str, str] | None = None, where: str = "the take") -> int:
    """'s3' -> 2; a rig bone's name -> its sensor's index."""
    if bones and name in bones:
        name = bones[name]
    if name in SENSORS:
        return SENSORS.index(name)
    extra = f", or a sensed bone ({', '.join(sorted(bones))})" if bones else ""
    raise MocapError(f"sensor {name!r} is not in {where} (sensors: {', '.join(SENSORS)}{extra})")


def from_frames(frames, calibration, sensor: str, bones: dict[str, str] | None = None,
                where: str = "the capture") -> Performance:
    k = sensor_index(sensor, bones, where)
    good = frames.good
    if good.sum() < MIN_FRAMES:
        raise InputError(f"{where}: only {int(good.sum())} good frames; a performance needs at least {MIN_FRAMES}")
    acc = calibration.apply(frames.values[good])[:, k]
    # the sensor's three slots' middle, on a board that reads each input in its own slot
    t = channel_times(frames.time_s[good], slot_timing(calibration))[:, 3 * k + 1]
    keep = np.r_[True, np.diff(t) > 0]
    return Performance(t[keep], acc[keep], SENSORS[k], saturated(acc[keep]).any(axis=1))


def from_capture(capture_path, calibration_path, sensor: str) -> Performance:
    from ..capture import read_capture
    from ..calibfile import read_range

    frames, _ = read_capture(capture_path)
    cal, _ = read_range(calibration_path)
    return from_frames(frames, cal, sensor, where=str(capture_path))


def from_take(take_path, sensor: str) -> Performance:
    from ..calibfile import read_range
    from ..rig import load_rig
    from ..take import load_take, take_frames

    cfg = load_take(take_path)
    try:
        rig = load_rig(cfg.rig)
        bones = {b.name: b.sensor for b in rig.bones if b.sensor}
    except MocapError:
        bones = None
    frames = take_frames(take_path)  # through the take's decode cache
    cal, _ = read_range(cfg.range)
    return from_frames(frames, cal, sensor, bones, where=f"take {take_path}")
