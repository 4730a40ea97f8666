"""What a natural-speed take's sensors read, predicted from the slow take on a time map.

A sensor reads f = Rᵀ(e_z + a / g) in its limb frame (R: limb to world). The slow
take measured f_slow(u) = R(u)ᵀ(e_z + p''(u) / g) at slow time u, with p(u) the
sensor's position from the slow take's skeleton. Played on a map u(t), the limb
holds the same orientation R(u(t)) but its acceleration becomes
a(t) = u̇² p''(u) + ü p'(u), so

    f_nat(t) = f_slow(u) + R(u)ᵀ ((u̇² − 1) p''(u) + ü p'(u)) / g.

Gravity comes straight from the slow take's own readings (no orientation estimate
between them), and only the change of the sensor's acceleration is taken from the
skeleton, whose heading is unobserved: for a limb turning about its own joint at a
steady heading the limb-frame acceleration does not depend on that heading.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import savgol_filter

from .acted import STILL_WINDOW_S, still_mask, window_range

G_M_S2 = 9.80665
POSITION_SMOOTH_S = 0.35  # slow-time Savitzky-Golay window for p', p'' at least (orientation noise)
DYNAMIC_SMOOTH_NATURAL_S = 0.18  # ... and at least this in natural time: the noise grows with the slowdown squared
READING_SMOOTH_S = 0.12  # slow-time smoothing of the slow readings (noise; the slow take moves little in it)


@dataclass(frozen=True)
class SlowModel:
    rate_hz: float  # the slow grid's rate (slow-take seconds)
    u0_s: float  # slow time of the grid's first sample
    f_g: np.ndarray  # (n, 5, 3) slow limb-frame readings, smoothed
    df_g: np.ndarray  # (n, 5, 3) their derivative per slow second
    rt: np.ndarray  # (n, 5, 3, 3) R(u)ᵀ: world -> limb
    dp: np.ndarray  # (n, 5, 3) p'(u), m/s (slow time)
    ddp: np.ndarray  # (n, 5, 3) p''(u), m/s²
    # outside the span the end pose is held, still at any pace of the map (Sampled.moving);
    # False: the dynamics there are the end sample's at the mapped pace (the keyed path's,
    # measured better there)
    rests_beyond: bool = True
    # the readings' range over a short window (acted.FROZEN_WINDOW_S) while the slow take held
    # its pose B, smoothed as f_g: the take's own floor for a limb held still (0: not known)
    hold_range_g: float = 0.0

    @property
    def n(self) -> int:
        return len(self.f_g)

    @property
    def span(self) -> tuple[float, float]:
        return self.u0_s, self.u0_s + (self.n - 1) / self.rate_hz

    def _at(self, arr: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Linear interpolation along the slow grid, vectorised over trailing axes."""
        return _Lerp(self, u)(arr)[0]

    def rotation_t(self, u) -> np.ndarray:
        """(m, 5, 3, 3) R(u)ᵀ."""
        return self._at(self.rt, u)

    def sample(self, u) -> "Sampled":
        """Everything the prediction needs at slow times u, with its slopes in u."""
        at = _Lerp(self, u)
        (f, _), (df, _), (rt, drt), (ddp, dddp), (dp, ddp_du) = (at(a) for a in (
            self.f_g, self.df_g, self.rt, self.ddp, self.dp))
        return Sampled(f, df, rt, drt, ddp, dddp, dp, ddp_du, at.moving)

    def dynamic(self, u, udot, uddot) -> np.ndarray:
        """(m, 5, 3) Rᵀ((u̇² − 1) p'' + ü p') / g: the change of the reading at the mapped speed."""
        return self.sample(u).dynamic(udot, uddot)

    def predict(self, u, udot, uddot, scale=None) -> np.ndarray:
        """(m, 5, 3) the natural take's limb-frame readings at map values u, u̇, ü; `scale`:
        a factor per sensor on its dynamics (where on the limb it sits is not known exactly)."""
        return self.sample(u).predict(udot, uddot, scale)

    def jacobian_parts(self, u, udot, uddot, scale=None):
        return self.sample(u).jacobian_parts(udot, uddot, scale)


class _Lerp:
    """Linear interpolation at fixed slow times, shared by every array of the model: each
    array gives its value and its slope per slow second (zero outside the slow span)."""

    def __init__(self, model: SlowModel, u):
        x = (np.asarray(u, float) - model.u0_s) * model.rate_hz
        inside = (x >= 0) & (x <= model.n - 1)
        x = np.clip(x, 0, model.n - 1)
        self.i = np.minimum(x.astype(np.int64), model.n - 2)
        self.w = x - self.i
        self.k = np.where(inside, model.rate_hz, 0.0)
        self.moving = np.where(inside | (not model.rests_beyond), 1.0, 0.0)

    def __call__(self, arr: np.ndarray):
        shape = (-1, *([1] * (arr.ndim - 1)))
        a0 = np.take(arr, self.i, axis=0)
        d = np.take(arr, self.i + 1, axis=0)
        d -= a0
        a0 += d * self.w.reshape(shape)
        d *= self.k.reshape(shape)
        return a0, d


def _rotate(rt: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(m, 5, 3): Rᵀ v per sample and sensor (explicit sums: faster than einsum here)."""
    return rt[..., 0] * v[:, :, None, 0] + rt[..., 1] * v[:, :, None, 1] + rt[..., 2] * v[:, :, None, 2]


@dataclass(frozen=True)
class Sampled:
    """The slow model at given slow times u: values and slopes d/du (per slow second)."""
    f: np.ndarray
    df: np.ndarray  # the readings' own (smoothed) derivative
    rt: np.ndarray
    drt: np.ndarray
    ddp: np.ndarray
    dddp: np.ndarray
    dp: np.ndarray
    ddp_du: np.ndarray
    # 0 outside the slow span, 1 inside: outside it the animation holds the span's end pose
    # (takes.pose_on_map clips u), still whatever the map's pace, and so does the prediction
    # (the natural take may rest after the slow one ends: the shared raise's slow take ends
    # moving, 3 frames before the natural one rests). Held past the end only: the shared walk
    # 4.36 deg against 3.49, a simulator raise 1.13 against 0.96, another's p95 2.6 frames
    # against 1.7
    moving: np.ndarray

    def _pace(self, udot, uddot):
        return np.asarray(udot) * self.moving, np.asarray(uddot) * self.moving

    def dynamic(self, udot, uddot) -> np.ndarray:
        udot, uddot = self._pace(udot, uddot)
        a = (udot ** 2 - 1.0)[:, None, None] * self.ddp + uddot[:, None, None] * self.dp
        return _rotate(self.rt, a) / G_M_S2

    def predict(self, udot, uddot, scale=None) -> np.ndarray:
        dyn = self.dynamic(udot, uddot)
        if scale is not None:
            dyn = dyn * np.asarray(scale)[None, :, None]
        return self.f + dyn

    def jacobian_parts(self, udot, uddot, scale=None):
        """∂f/∂u, ∂f/∂u̇, ∂f/∂ü, each (m, 5, 3): the three ways a map parameter acts; and the
        unscaled dynamics (∂f/∂scale)."""
        k = (np.ones(self.f.shape[1]) if scale is None else np.asarray(scale))[None, :, None]
        udot, uddot = self._pace(udot, uddot)
        v2 = (udot ** 2 - 1.0)[:, None, None]
        a2 = uddot[:, None, None]
        r_ddp, r_dp = _rotate(self.rt, self.ddp) / G_M_S2, _rotate(self.rt, self.dp) / G_M_S2
        dyn = v2 * r_ddp + a2 * r_dp
        ddyn = (_rotate(self.drt, v2 * self.ddp + a2 * self.dp) + _rotate(self.rt, v2 * self.dddp + a2 * self.ddp_du)) / G_M_S2
        du = self.df + k * ddyn
        inside = self.moving[:, None, None]  # outside, the pace does not act
        dv = k * 2 * udot[:, None, None] * r_ddp * inside
        da = k * r_dp * inside
        return du, dv, da, dyn


def slow_model(rate_hz: float, u0_s: float, f_g: np.ndarray, rot: np.ndarray, pos_m: np.ndarray,
               pace: float = 1.0, reading_smooth_s: float = READING_SMOOTH_S,
               position_smooth_s: float = POSITION_SMOOTH_S,
               dynamic_smooth_s: float = DYNAMIC_SMOOTH_NATURAL_S, noisy_ends: bool = True,
               rests_beyond: bool = True, hold_g: np.ndarray | None = None) -> SlowModel:
    """From the slow take on its grid: readings (n, 5, 3), limb-to-world rotation matrices
    (n, 5, 3, 3) and the sensors' world positions (n, 5, 3); `pace`: its overall slowdown
    against the natural take (sets the smoothing of the dynamics); the smoothing windows
    default to a captured slow take's (noisy orientations), less for exact keys, whose
    dynamics are not shrunk where the take ends moving (`noisy_ends`, _end_trust), and
    outside whose span the end pose is not held (`rests_beyond`, SlowModel); `hold_g`: the
    take's readings while it held a pose (pose B), for its floor of stillness (hold_range_g)."""
    dt = 1.0 / rate_hz

    largest = len(f_g) if len(f_g) % 2 else len(f_g) - 1

    def window(seconds):
        return max(5, min(int(round(seconds * rate_hz)) | 1, largest))

    wf, wp = window(reading_smooth_s), window(max(position_smooth_s, dynamic_smooth_s * pace))
    f = savgol_filter(f_g, wf, 3, axis=0, mode="interp")
    df = savgol_filter(f_g, wf, 3, deriv=1, delta=dt, axis=0, mode="interp")
    # the last sample's stillness needs only the last few still windows
    ends_moving = noisy_ends and not still_mask(f_g[-int(4 * STILL_WINDOW_S * rate_hz):], rate_hz)[-1]
    dp, ddp = (savgol_filter(pos_m, wp, 3, deriv=d, delta=dt, axis=0, mode="interp")
               * (_end_trust(len(pos_m), wp, d) if ends_moving else 1.0) for d in (1, 2))
    hold = 0.0
    if hold_g is not None and len(hold_g) > wf:  # smoothed as f is
        hold = float(np.median(window_range(savgol_filter(hold_g, wf, 3, axis=0, mode="interp"), rate_hz)))
    return SlowModel(rate_hz, u0_s, f, df, np.ascontiguousarray(np.swapaxes(rot, -1, -2)), dp, ddp,
                     rests_beyond, hold)


def _end_trust(n: int, window: int, deriv: int) -> np.ndarray:
    """(n, 1, 1) per sample: the noise gain of the Savitzky-Golay derivative inside the data
    over its gain at that sample, for a take that ends moving (1 before its last half
    window). There the derivative is the end polynomial's, extrapolated: up to 6x noisier
    for the second derivative of a cubic, and the prediction multiplies it by the mapped
    pace squared. Shrunk by that ratio, the prediction leans on the readings' gravity: the
    shared raise's slow take ends moving, its last 0.25 s of dynamics read 0.6-0.9 g where
    the natural take has 0.1 g, and the map ended 5 frames late. Not at a still end, where
    the limb rests and the map through two still ends is the time map's rules' (shrunk, the
    fit ran through a simulator arm-wave's gentle end: p95 2.8 -> 8.3 frames), nor at the
    acted part's start, which is cut from the take (shrunk there, the shared walk's p95 went
    12.5 -> 14.1 frames; filtered with the take before it, two simulator raises' p95 went
    1.8 -> 2.6 and 2.3 -> 3.4)."""
    coef = savgol_filter(np.eye(window), window, 3, deriv=deriv, axis=0, mode="interp")
    gain = np.sqrt((coef ** 2).sum(axis=1))
    w = np.ones(n)
    h = min(window // 2, n // 2)
    w[n - h:] = gain[window // 2] / gain[window - h:]
    return w[:, None, None]
