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

    @property
    def n(self) -> int:
        return len(self.f_g)

    @property
    def span(self) -> tuple[float, float]:
        return self.u0_s, self.u0_s + (self.n - 1) / self.rate_hz

    def _at(self, arr: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Linear interpolation along the slow grid, vectorised over trailing axes."""
        x = np.clip((np.asarray(u, float) - self.u0_s) * self.rate_hz, 0, self.n - 1)
        i = np.minimum(x.astype(np.int64), self.n - 2)
        w = (x - i).reshape(-1, *([1] * (arr.ndim - 1)))
        return arr[i] * (1 - w) + arr[i + 1] * w

    def rotation_t(self, u) -> np.ndarray:
        """(m, 5, 3, 3) R(u)ᵀ."""
        return self._at(self.rt, u)

    def dynamic(self, u, udot, uddot) -> np.ndarray:
        """(m, 5, 3) Rᵀ((u̇² − 1) p'' + ü p') / g: the change of the reading at the mapped speed."""
        acc = ((np.asarray(udot) ** 2 - 1.0)[:, None, None] * self._at(self.ddp, u)
               + np.asarray(uddot)[:, None, None] * self._at(self.dp, u))
        return np.einsum("msij,msj->msi", self._at(self.rt, u), acc) / G_M_S2

    def predict(self, u, udot, uddot, scale=None) -> np.ndarray:
        """(m, 5, 3) the natural take's limb-frame readings at map values u, u̇, ü; `scale`:
        a factor per sensor on its dynamics (where on the limb it sits is not known exactly)."""
        dyn = self.dynamic(u, udot, uddot)
        if scale is not None:
            dyn = dyn * np.asarray(scale)[None, :, None]
        return self._at(self.f_g, u) + dyn

    def jacobian_parts(self, u, udot, uddot, scale=None):
        """∂f/∂u, ∂f/∂u̇, ∂f/∂ü, each (m, 5, 3): the three ways a map parameter acts; and the
        unscaled dynamics (∂f/∂scale)."""
        h = 1.0 / self.rate_hz
        k = np.ones(self.f_g.shape[1]) if scale is None else np.asarray(scale)
        k = k[None, :, None]
        dyn = self.dynamic(u, udot, uddot)
        du = self._at(self.df_g, u) + k * (self.dynamic(u + h, udot, uddot) - self.dynamic(u - h, udot, uddot)) / (2 * h)
        rt = self._at(self.rt, u)
        dv = k * np.einsum("msij,msj->msi", rt, 2 * np.asarray(udot)[:, None, None] * self._at(self.ddp, u)) / G_M_S2
        da = k * np.einsum("msij,msj->msi", rt, self._at(self.dp, u)) / G_M_S2
        return du, dv, da, dyn


def slow_model(rate_hz: float, u0_s: float, f_g: np.ndarray, rot: np.ndarray, pos_m: np.ndarray,
               pace: float = 1.0) -> SlowModel:
    """From the slow take on its grid: readings (n, 5, 3), limb-to-world rotation matrices
    (n, 5, 3, 3) and the sensors' world positions (n, 5, 3); `pace`: its overall slowdown
    against the natural take (sets the smoothing of the dynamics)."""
    dt = 1.0 / rate_hz

    largest = len(f_g) if len(f_g) % 2 else len(f_g) - 1

    def window(seconds):
        return max(5, min(int(round(seconds * rate_hz)) | 1, largest))

    wf, wp = window(READING_SMOOTH_S), window(max(POSITION_SMOOTH_S, DYNAMIC_SMOOTH_NATURAL_S * pace))
    f = savgol_filter(f_g, wf, 3, axis=0, mode="interp")
    df = savgol_filter(f_g, wf, 3, deriv=1, delta=dt, axis=0, mode="interp")
    dp = savgol_filter(pos_m, wp, 3, deriv=1, delta=dt, axis=0, mode="interp")
    ddp = savgol_filter(pos_m, wp, 3, deriv=2, delta=dt, axis=0, mode="interp")
    return SlowModel(rate_hz, u0_s, f, df, np.ascontiguousarray(np.swapaxes(rot, -1, -2)), dp, ddp)
