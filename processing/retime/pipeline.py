"""From the keyed object's curve and the sensor's curve to a time map.

Both curves are sampled uniformly at `rate_hz`: the keyed one in the keys'
time from `key_t0_s`, the sensor's in the performance's time from
`perf_t0_s`. Methods:
- "peaks": the thesis's (§5.3): eq. 19 on the object, eq. 21 on the sensor,
  eq. 20 peaks on both, paired in order, linear in between (pairing.py);
- "dtw": its future work (§7): banded, slope-limited DTW of amplitude-invariant
  features (features.py) of the object's PREDICTED sensor curve
  | |a - g| - 1 g | (and its sign) and the sensor's eq. 21 curve (and its
  sign), after taking out a large overall pace difference, optionally through
  the paired peaks as anchors.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.ndimage import maximum_filter1d
from scipy.signal import savgol_filter

from ..errors import MocapError
from . import accel
from .dtw import DtwSettings, align
from .ends import held_ends, matched_span
from .features import FeatureSettings, features
from .pairing import pair, peaks_map
from .peaks import PeakSettings, find_peaks
from .performance import RANGE_G, SATURATION_MARGIN_G
from .timemap import TimeMap, from_path, with_confidence

METHODS = ("dtw", "peaks")
PRESCALE_ABOVE = 1.6  # overall pace ratios beyond this (either way) are taken out before DTW
RAIL_EXCESS_G = RANGE_G - SATURATION_MARGIN_G - 1.0  # |f| - 1 g where an axis reads at its rail
HOLD_KEY_SPACING_S = 1 / 24  # keys this dense (every frame of an animation) get held ends
GAP_CYCLES = 1.6  # a hole between good frames longer than this many cycles is no measurement
SATURATION_REACH_S = 0.15  # a saturated sample spoils the features this far (their smoothing window)
OBJECT_CURVES = ("sensor", "eq19")


@dataclass(frozen=True)
class RetimeSettings:
    method: str = "dtw"
    rate_hz: float = 60.0  # both curves are resampled to this rate
    object_curve: str | None = None  # "sensor" (predicted eq. 21) or "eq19"; None: dtw->sensor, peaks->eq19
    features: FeatureSettings = field(default_factory=FeatureSettings)
    dtw: DtwSettings = field(default_factory=DtwSettings)
    open_s: float = 0.5  # DTW: the match may start/end this much into the performance
    rest_keep_s: float = 0.3  # DTW: a rest at a performance end beyond the keys' own by more than
    # open_s is cut to this much (ends.matched_span)
    peaks: PeakSettings = field(default_factory=PeakSettings)
    sensor_peaks: PeakSettings | None = None  # None: same as `peaks`
    pairing: str = "strict"  # "strict" or "in-order" (pairing.py)
    anchor_peaks: bool = False  # DTW through the paired peaks
    map_smooth_s: float = 0.5  # smoothing of the DTW path (it is a staircase)
    segment_s: float = 1.0  # length of a confidence segment, keyed time
    prescale: bool = True  # dtw: remove the overall pace difference first (see retime)
    check_span: bool = True  # peaks: refuse a map that moves keys outside the performance
    sensor_smooth_keys: float = 2.0  # sensor vector smoothing window, in key spacings (make_curves)
    key_hold_s: float = 0.5  # dtw on dense keys: the keyed curve may be extended by its held end poses
    # by at most this much (hold_s; never more than open_s)
    hold: str = "still"  # how much of that each end gets (ends.held_ends): "still" the rest the performance
    # has there beyond the keys' own; "always" all of it; "never"
    saturation: str = "cap"  # saturated sensor samples (make_curves' sensor_saturated): "cap" both
    # curves at the rail, "weight" trust them less in the DTW, both, or "ignore"


@dataclass(frozen=True)
class Curves:
    rate_hz: float
    key_t0_s: float
    key_eq19: np.ndarray  # object |a| in g (eq. 19)
    key_sensor: np.ndarray  # object's predicted | |a - g| - 1 | in g
    perf_t0_s: float
    perf: np.ndarray  # sensor | |a| - 1 | in g (eq. 21)
    key_signed: np.ndarray | None = None  # the object's predicted |a - g| - 1, signed
    perf_signed: np.ndarray | None = None  # the sensor's |a| - 1, signed
    perf_weight: np.ndarray | None = None  # trust in each sensor sample, [0, 1] (0: saturated)
    held_s: tuple[float, float] = (0.0, 0.0)  # held end poses added before the first key, after the last

    def key_curve(self, which: str) -> np.ndarray:
        return self.key_sensor if which == "sensor" else self.key_eq19

    @property
    def key_end_s(self) -> float:
        return self.key_t0_s + (len(self.key_eq19) - 1) / self.rate_hz

    @property
    def perf_end_s(self) -> float:
        return self.perf_t0_s + (len(self.perf) - 1) / self.rate_hz


@dataclass(frozen=True)
class Result:
    time_map: TimeMap
    method: str
    object_peaks_s: np.ndarray | None
    sensor_peaks_s: np.ndarray | None
    pairs: tuple[np.ndarray, np.ndarray] | None  # (object time, sensor time)
    cost: float = float("nan")  # DTW mean cost per unit weight


def make_curves(position: np.ndarray, key_t0_s: float, unit_m: float, up: np.ndarray,
                sensor_t_s: np.ndarray, sensor_acc_g: np.ndarray, rate_hz: float,
                sensor_smooth_s: float = 0.0, sensor_saturated: np.ndarray | None = None,
                saturation: str = "cap", key_hold_s: float = 0.0, hold: str = "still") -> Curves:
    """`position`: (n, 3) the object's world position sampled at rate_hz from key_t0_s;
    `sensor_acc_g`: (m, 3) calibrated accelerations at times sensor_t_s.
    `sensor_smooth_s`: Savitzky-Golay window applied to the acceleration VECTOR before
    eq. 21, matching the smoothing that sparse keys impose on the keyed curve (a
    spline through keys every d seconds has no detail much finer than d).
    `sensor_saturated` (m,) bool: samples with an axis at the sensor's rail (or that the
    decoder could not trust). Their |f| is only a lower bound. With "cap" in `saturation`
    both curves are capped at the rail: min(|f|, rail) is what the sensor CAN report
    whatever its orientation (an axis saturates only when |f| exceeds the rail, and then
    the reading's |f| is at least the rail), so the two curves agree there again; with
    "weight" those samples (widened by the smoothing windows) count less in the DTW.
    `key_hold_s`: the keyed curve may start up to this much before the first key and end up
    to this much after the last, the object held still there (keys hold their end values), so
    the keys' own ends are matched inside the curves, not at their edges; `hold` says how much
    of it each end gets (held_ends; RetimeSettings.hold)."""
    dt = 1.0 / rate_hz
    grid, f = accel.resample_uniform(sensor_t_s, sensor_acc_g, rate_hz)
    win = int(round(sensor_smooth_s * rate_hz)) | 1
    if win > 3 and win < len(f):
        f = savgol_filter(f, win, 2, axis=0, mode="interp")
    signed = accel.sensor_excess(f)
    key_signed = accel.predicted_sensor_excess(position, dt, unit_m, up)
    h0, h1 = held_ends(position, unit_m, key_signed, signed, rate_hz, key_hold_s, hold)
    if h0 or h1:
        position = np.concatenate([np.repeat(position[:1], h0, 0), position, np.repeat(position[-1:], h1, 0)])
        key_t0_s = key_t0_s - h0 * dt
        key_signed = accel.predicted_sensor_excess(position, dt, unit_m, up)
    weight = None
    if sensor_saturated is not None and saturation != "ignore":
        if "cap" in saturation:
            rail = RAIL_EXCESS_G
            signed, key_signed = np.minimum(signed, rail), np.minimum(key_signed, rail)
        if "weight" in saturation:
            _, sat = accel.resample_uniform(sensor_t_s, np.asarray(sensor_saturated, float), rate_hz)
            # frames the decoder dropped (clipped recording, gaps) leave holes the resampling
            # bridges by a straight line: not a measurement either
            cycle = float(np.median(np.diff(sensor_t_s)))
            k = np.clip(np.searchsorted(sensor_t_s, grid), 1, len(sensor_t_s) - 1)
            hole = (sensor_t_s[k] - sensor_t_s[k - 1]) > GAP_CYCLES * cycle
            sat = np.maximum(sat, hole)
            reach = max(win, int(round(SATURATION_REACH_S * rate_hz))) | 1
            weight = 1.0 - np.clip(maximum_filter1d(sat, reach, mode="nearest"), 0.0, 1.0)
    return Curves(rate_hz, key_t0_s, accel.object_magnitude(position, dt, unit_m), np.abs(key_signed),
                  float(grid[0]), np.abs(signed), key_signed, signed, weight, (h0 * dt, h1 * dt))


def curves_for(path, perf, settings: RetimeSettings) -> Curves:
    """The two curves of a keyed object's path (keys.ObjectPath) and a performance
    (performance.Performance) as `mocap retime` builds them from its settings."""
    rate = settings.rate_hz
    pace = (perf.span[1] - perf.span[0]) / max((len(path.position) - 1) / rate, 1e-9)
    return make_curves(path.position, path.t0_s, path.unit_m, path.up, perf.time_s, perf.acc_g, rate,
                       sensor_smooth_s(path.key_times, settings, pace), perf.saturated, settings.saturation,
                       hold_s(path.key_times, settings), settings.hold)


def hold_s(key_times_s: np.ndarray, settings: RetimeSettings) -> float:
    """The most the keyed curve may be extended by its held end poses: key_hold_s (at most
    open_s) for DTW on dense keys (a BVH: every frame a key); held_ends decides how much of it
    each end gets. Sparse keys are never extended: on keys every 0.1 s held ends broke a
    walking hand cut mid-stride (p95 8.6 to 35 frames, whether held always or by the data's
    rest; docs/BENCHMARKS.md)."""
    d = np.diff(np.unique(np.asarray(key_times_s, float)))
    if settings.method != "dtw" or not d.size or np.median(d) > HOLD_KEY_SPACING_S:
        return 0.0
    return min(settings.key_hold_s, settings.open_s)


def sensor_smooth_s(key_times_s: np.ndarray, settings: RetimeSettings,
                    pace: float = 1.0) -> float:
    """The sensor smoothing window matched to the keys' median spacing, as it will be in the
    performance: `pace` = performance duration / keys' duration, counted only where the
    DTW pre-scales (a slow-motion capture's keys are 4x sparser in performance time)."""
    d = np.diff(np.unique(np.asarray(key_times_s, float)))
    if not d.size:
        return 0.0
    if not (settings.prescale and not (1 / PRESCALE_ABOVE < pace < PRESCALE_ABOVE)):
        pace = 1.0
    return settings.sensor_smooth_keys * float(np.median(d)) * pace


def object_curve_for(settings: RetimeSettings) -> str:
    which = settings.object_curve or ("sensor" if settings.method == "dtw" else "eq19")
    if which not in OBJECT_CURVES:
        raise MocapError(f"object curve {which!r}: expected one of {', '.join(OBJECT_CURVES)}")
    return which


def detect_peaks(curves: Curves, settings: RetimeSettings, which: str):
    key = find_peaks(curves.key_curve(which), curves.rate_hz, settings.peaks, curves.key_t0_s,
                     name="keyed object's acceleration")
    perf = find_peaks(curves.perf, curves.rate_hz, settings.sensor_peaks or settings.peaks,
                      curves.perf_t0_s, name="sensor's acceleration")
    return key, perf


def retime(curves: Curves, settings: RetimeSettings = RetimeSettings(),
           given_peaks: tuple[np.ndarray, np.ndarray] | None = None) -> Result:
    """The time map for the chosen method. `given_peaks`: (object, sensor) peak times from
    a peaks file, used instead of detection."""
    if settings.method not in METHODS:
        raise MocapError(f"retime method {settings.method!r}: expected one of {', '.join(METHODS)}")
    which = object_curve_for(settings)
    obj_pk = sen_pk = pairs = None
    if given_peaks is not None:
        obj_pk, sen_pk = given_peaks
    elif settings.method == "peaks" or settings.anchor_peaks:
        k, p = detect_peaks(curves, settings, which)
        obj_pk, sen_pk = k.time_s, p.time_s
    if obj_pk is not None and (settings.method == "peaks" or settings.anchor_peaks):
        pairs = pair(obj_pk, sen_pk, settings.pairing)
    if settings.method == "peaks":
        tm = peaks_map(*pairs)
        return Result(_check_span(tm, curves) if settings.check_span else tm, "peaks", obj_pk, sen_pk, pairs)
    r = curves.rate_hz
    use_sign = which == "sensor"
    if curves.key_signed is not None and curves.perf_signed is not None:
        curves = _cut_rest(curves, *matched_span(curves.key_signed, curves.perf_signed, r, settings.open_s,
                                                 settings.rest_keep_s))
    key_h, key_s = curves.key_curve(which), curves.key_signed if use_sign else None
    # Pre-scale: play the keys at the performance's overall pace first, so the slope limit
    # and the feature windows act on the local tempo error only (a slow-motion capture
    # retimed to real time is 4x off overall). Accelerations scale with the pace squared,
    # which the features ignore.
    n, m = len(key_h), len(curves.perf)
    scale = (m - 1) / (n - 1)
    if settings.prescale and not (1 / PRESCALE_ABOVE < scale < PRESCALE_ABOVE):
        u = np.linspace(0, n - 1, m)
        key_h = np.interp(u, np.arange(n), key_h)
        key_s = None if key_s is None else np.interp(u, np.arange(n), key_s)
    else:
        scale = 1.0
    fx = features(key_h, r, settings.features, key_s)
    fy = features(curves.perf, r, settings.features, curves.perf_signed if use_sign else None)
    anchors = None
    if pairs is not None:
        anchors = [(int(round((a - curves.key_t0_s) * r * scale)), int(round((b - curves.perf_t0_s) * r)))
                   for a, b in zip(*pairs)]
    dtw = DtwSettings(**{**settings.dtw.__dict__, "open_ends": int(round(settings.open_s * r))})
    path, cost = align(fx, fy, dtw, anchors, curves.perf_weight)
    tm = from_path(path, r, 0.0, curves.perf_t0_s, settings.map_smooth_s)
    tm = TimeMap(curves.key_t0_s + tm.src_s / scale, tm.dst_s, tm.confidence)
    fx0 = fx if scale == 1.0 else features(curves.key_curve(which), r, settings.features,
                                            curves.key_signed if use_sign else None)
    tm = with_confidence(tm, fx0, fy, r, curves.key_t0_s, curves.perf_t0_s, settings.segment_s)
    if any(curves.held_s):  # the held poses only helped the match: the map covers the keys
        tm = tm.between(curves.key_t0_s + curves.held_s[0], curves.key_end_s - curves.held_s[1])
    return Result(tm, "dtw", obj_pk, sen_pk, pairs, cost)


def _cut_rest(curves: Curves, i0: int, i1: int) -> Curves:
    """The curves with the performance cut to samples [i0, i1) (ends.matched_span)."""
    if i0 == 0 and i1 == len(curves.perf):
        return curves
    cut = {name: None if getattr(curves, name) is None else getattr(curves, name)[i0:i1]
           for name in ("perf", "perf_signed", "perf_weight")}
    return replace(curves, perf_t0_s=curves.perf_t0_s + i0 / curves.rate_hz, **cut)


def _check_span(tm: TimeMap, curves: Curves) -> TimeMap:
    """The thesis's first/last-key rule can push keys outside the performance: say so."""
    tol = 0.5 / curves.rate_hz
    first, last = tm(np.array([curves.key_t0_s, curves.key_end_s]))
    if first < curves.perf_t0_s - tol or last > curves.perf_end_s + tol:
        raise MocapError(f"keys outside the performance: the keys' {curves.key_t0_s:.2f}-{curves.key_end_s:.2f} s "
                         f"map to {first:.2f}-{last:.2f} s, the performance spans "
                         f"{curves.perf_t0_s:.2f}-{curves.perf_end_s:.2f} s")
    return tm
