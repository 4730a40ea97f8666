"""Acceleration peaks (thesis §5.3, eq. 20).

A peak is a sample n where the curve's slope changes sign from rising to
falling, whose value exceeds `threshold_g`, and whose slope change exceeds
`epsilon_g_per_s`. As printed, eq. 20 takes |g(t_n - Δt) - g(t_n + Δt)|, the
difference of the two neighbours' values, which is near zero at a symmetric
peak and so cannot be what "slope change" means. We use the change of slope
itself, Δm = m_left - m_right = (2 g(t_n) - g(t_n - Δt) - g(t_n + Δt)) / Δt,
positive at a maximum, with Δt = `lag_s` (a few samples, so that noise on
neighbouring samples does not decide).

Defaults come from the curve when a setting is None:
- threshold: median + 3 robust standard deviations (1.4826 MAD) of the curve,
  but never above half its maximum, so the strongest peaks always pass;
- epsilon: a tenth of the largest slope change among the local maxima above
  the threshold, which rejects flat shoulders but keeps every sharp peak.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import MocapError

MAD_TO_SIGMA = 1.4826  # MAD of a normal distribution x this = its standard deviation
THRESHOLD_SIGMAS = 3.0  # a peak stands this many robust sigmas above the median level
THRESHOLD_MAX_FRACTION = 0.5  # ...but a threshold never hides the strongest peak
EPSILON_FRACTION = 0.1  # slope-change floor as a fraction of the sharpest candidate's


@dataclass(frozen=True)
class PeakSettings:
    threshold_g: float | None = None  # None: from the curve (see module docstring)
    epsilon_g_per_s: float | None = None  # None: from the curve
    lag_s: float = 0.05  # Δt of eq. 20


@dataclass(frozen=True)
class Peaks:
    index: np.ndarray  # int, sample numbers of the peaks
    time_s: np.ndarray  # their times
    threshold_g: float  # the values actually used
    epsilon_g_per_s: float


def default_threshold(g: np.ndarray) -> float:
    med = float(np.median(g))
    sigma = MAD_TO_SIGMA * float(np.median(np.abs(g - med)))
    return min(med + THRESHOLD_SIGMAS * sigma, THRESHOLD_MAX_FRACTION * float(np.max(g)))


def slope_change(g: np.ndarray, lag: int) -> np.ndarray:
    """Δm·Δt at every sample (2 g_n - g_{n-lag} - g_{n+lag}); edges use the clamped neighbour."""
    n = np.arange(g.size)
    left = g[np.clip(n - lag, 0, g.size - 1)]
    right = g[np.clip(n + lag, 0, g.size - 1)]
    return 2.0 * g - left - right


def find_peaks(g: np.ndarray, rate_hz: float, settings: PeakSettings = PeakSettings(),
               t0_s: float = 0.0, name: str = "curve") -> Peaks:
    """Peaks of the curve `g` sampled at `rate_hz` from time `t0_s` (eq. 20).
    Raises MocapError naming `name` if none passes the threshold."""
    g = np.asarray(g, float)
    if g.size < 3:
        raise MocapError(f"{name}: too short to look for peaks ({g.size} samples)")
    lag = max(1, int(round(settings.lag_s * rate_hz)))
    threshold = default_threshold(g) if settings.threshold_g is None else settings.threshold_g
    rising = np.r_[False, g[1:-1] > g[:-2], False]
    falling = np.r_[False, g[1:-1] >= g[2:], False]
    candidates = np.flatnonzero(rising & falling & (g > threshold))
    if candidates.size == 0:
        raise MocapError(f"{name}: no acceleration peak above the threshold {threshold:.3g} g "
                         f"(the curve's maximum is {g.max():.3g} g); lower --threshold")
    dm = slope_change(g, lag)[candidates] * rate_hz / lag  # g/s
    if settings.epsilon_g_per_s is None:
        epsilon = EPSILON_FRACTION * float(dm.max())
    else:
        epsilon = settings.epsilon_g_per_s
    keep = candidates[dm > epsilon]
    if keep.size == 0:
        raise MocapError(f"{name}: no peak above {threshold:.3g} g has a slope change above "
                         f"{epsilon:.3g} g/s (eq. 20); lower --epsilon")
    return Peaks(keep, t0_s + keep / rate_hz, float(threshold), float(epsilon))
