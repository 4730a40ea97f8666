"""Features of an acceleration-magnitude curve that survive a wrong timing.

Keys with the wrong timing have wrong acceleration AMPLITUDES too: played at a
local speed ratio r the same path has its acceleration scaled by about r^2.
So the raw magnitudes of the keyed curve and of the sensor's curve cannot be
compared sample by sample; their shapes can. Each feature below is unchanged,
or nearly so, when the curve is multiplied by a slowly varying positive factor:

- "logz": log(h + floor) z-normalised in a moving window. A factor k(t) becomes
  an additive log k(t), removed by the moving mean; the floor is a fixed
  fraction of the curve's own median, so it scales with the curve.
- "dlog": the time derivative of log(h + floor), divided by its standard
  deviation: an additive offset disappears without any window.
- "logz+dlog": both, as a 2-D feature.
- "rank": each sample's rank among its neighbours in the window, in [0, 1]:
  unchanged by ANY increasing transform of the curve.
- with `sign_weight` > 0 and the signed curve |f| - 1 g given (eq. 21 before
  its absolute value), one more column: that curve over its moving rms. The
  absolute value folds a push up and a drop together, which lets the two
  swings of a periodic motion be confused; the sign tells them apart.

Before any of them, the curve is smoothed by a Savitzky-Golay filter (§5.1 of the
thesis uses the same filter for its captured data) so the sensor's noise and a
keyed curve's corners at keys are treated alike.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy.ndimage import uniform_filter1d
from scipy.signal import savgol_filter

from ..errors import MocapError

KINDS = ("logz", "dlog", "logz+dlog", "rank")


@dataclass(frozen=True)
class FeatureSettings:
    kind: str = "logz+dlog"
    smooth_s: float = 0.15  # Savitzky-Golay window before the feature (0: none)
    smooth_order: int = 2
    floor: float = 0.25  # log floor, as a fraction of the curve's median
    window_s: float = 1.5  # moving window of "logz" and "rank"
    sigma_floor: float = 0.5  # "logz": local std never below this fraction of the global std
    dlog_weight: float = 0.7  # "logz+dlog": weight of the derivative column
    sign_weight: float = 2.0  # > 0: add the SIGNED curve |f| - 1 g over its moving rms (see features)


def smooth(h: np.ndarray, rate_hz: float, settings: FeatureSettings) -> np.ndarray:
    n = int(round(settings.smooth_s * rate_hz)) | 1
    if settings.smooth_s <= 0 or n <= settings.smooth_order or n > len(h):
        return np.asarray(h, float)
    return savgol_filter(np.asarray(h, float), n, settings.smooth_order, mode="interp")


def _log(h: np.ndarray, floor: float) -> np.ndarray:
    h = np.maximum(h, 0.0)
    level = float(np.median(h))
    if level <= 0:
        level = float(np.mean(h)) or 1.0
    return np.log(h + floor * level)


def _moving(v: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    mean = uniform_filter1d(v, n, mode="nearest")
    var = uniform_filter1d(v * v, n, mode="nearest") - mean**2
    return mean, np.sqrt(np.maximum(var, 0.0))


def features(h: np.ndarray, rate_hz: float, settings: FeatureSettings = FeatureSettings(),
             signed: np.ndarray | None = None) -> np.ndarray:
    """(n, d) features of the magnitude curve h sampled at rate_hz. `signed`: the same curve
    before eq. 21's absolute value (|f| - 1 g); with sign_weight > 0 it adds a column that
    tells a push up from a drop (which |.| folds together), divided by its moving rms so a
    slowly varying amplitude factor still cancels."""
    if settings.kind not in KINDS:
        raise MocapError(f"unknown DTW feature {settings.kind!r}; expected one of {', '.join(KINDS)}")
    hs = smooth(h, rate_hz, settings)
    win = max(3, int(round(settings.window_s * rate_hz)))
    cols = []
    if settings.kind in ("logz", "logz+dlog"):
        v = _log(hs, settings.floor)
        mean, sd = _moving(v, win)
        sd = np.maximum(sd, settings.sigma_floor * (np.std(v) or 1.0))
        cols.append((v - mean) / sd)
    if settings.kind in ("dlog", "logz+dlog"):
        dv = np.gradient(_log(hs, settings.floor)) * rate_hz
        dv = dv / (np.std(dv) or 1.0)
        cols.append(dv * (settings.dlog_weight if settings.kind == "logz+dlog" else 1.0))
    if settings.kind == "rank":
        half = win // 2
        padded = np.pad(hs, half, mode="edge")
        view = sliding_window_view(padded, 2 * half + 1)
        cols.append((view < hs[:, None]).mean(axis=1) * 2.0 - 1.0)
    if settings.sign_weight > 0 and signed is not None:
        v = smooth(signed, rate_hz, settings)
        rms = np.sqrt(np.maximum(uniform_filter1d(v * v, win, mode="nearest"), 0))
        rms = np.maximum(rms, settings.sigma_floor * (np.sqrt(np.mean(v * v)) or 1.0))
        cols.append(settings.sign_weight * v / rms)
    return np.stack(cols, axis=1)

