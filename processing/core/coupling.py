"""Undoing the recorder's AC coupling, and measuring it from the recording.

A line input passes the multiplexer's staircase x through a first-order
high-pass y' = x' - wc*y (SIGNAL.md). Integrating gives back x up to a
constant:

    x(t) = y(t) + wc * integral(y) + const

With the bilinear (trapezoid) discretisation used here,
x[k] = g*y[k] + (wc/fs) * P[k], where P is the exclusive prefix sum of y and
g = 1 + wc/(2 fs). The constant never matters: every value is a difference
against the reference slot measured from the same local window.

The corner wc is not known. Within the hold part of every slot x is flat, so
the right wc is the one that makes the reconstruction flat: a linear
least-squares problem over the deviations of y, its integral, time (a DC
offset c on y integrates to a ramp wc*c*t) and mains-hum sinusoids from their
hold means (docs/DECODER.md). Hum is removed with the coefficients found.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

HUM_HZ = (50.0, 60.0, 100.0, 120.0, 150.0, 180.0)  # mains and its first harmonics


@dataclass(frozen=True)
class Coupling:
    """The mux channel's inverse model: corner and hum (all in recording units)."""

    corner_hz: float = 0.0  # 0: DC-coupled
    # A DC offset c on the recording integrates to the ramp wc*c*t in x;
    # this is that ramp's correction, full scale per second.
    ramp_per_s: float = 0.0
    hum_hz: tuple = ()
    hum_cos: tuple = ()  # hum in x as sum(c*cos(2 pi f t) + s*sin(2 pi f t)), t in seconds
    hum_sin: tuple = ()

    def wc(self) -> float:
        return 2 * np.pi * self.corner_hz


def window_means(y: np.ndarray, a: np.ndarray, b: np.ndarray, fs: float, coupling: Coupling):
    """Mean of the reconstructed x over sample windows [a, b).

    y: (n, W) rows of local samples; a, b: (n, m) integer positions in those
    rows, with gaps between consecutive windows. With P the prefix sum of y
    from the row's first window, the reconstruction is
    x[j] = g*y[j] + (wc/fs)*P[j], so over a window
    sum(x[a:b]) = g*S0 + (wc/fs)*((b - a)*P[a] + sum((b - 1 - j)*y[j])),
    where S0 = sum(y[a:b]). Only window and gap sums and first moments are
    needed: no per-sample prefix array. The constant of integration differs
    per row, so only differences within a row mean anything.
    """
    n, w = y.shape
    rows = np.arange(n)[:, None]
    bounds = np.empty(a.shape + (2,), np.int64)  # a, b interleaved per window
    bounds[..., 0], bounds[..., 1] = a, b
    bounds = (bounds + rows[:, :, None] * w).ravel()
    seg = np.add.reduceat(y.ravel(), bounds).reshape(n, -1)  # windows at even, gaps at odd
    s0 = seg[:, 0::2].astype(np.float64)
    k = coupling.wc() / fs
    if k == 0.0:
        return s0 / (b - a)
    run = np.cumsum(seg[:, :-1], axis=1, dtype=np.float64)
    before = np.concatenate([np.zeros((n, 1)), run[:, 1::2]], axis=1)  # P at each window start
    ramp = np.arange(w, dtype=np.float32)
    s1 = np.add.reduceat((y * ramp).ravel(), bounds).reshape(n, -1)[:, 0::2]
    moment = (b - 1) * s0 - s1  # sum((b - 1 - j) * y[j]) over the window
    return ((1.0 + 0.5 * k) * s0 + k * ((b - a) * before + moment)) / (b - a)


def hum_means(coupling: Coupling, a: np.ndarray, b: np.ndarray, fs: float) -> np.ndarray:
    """Mean of the hum correction over sample windows [a, b): integer
    absolute sample indices (n, m), one row per cycle, in time order.

    Sample j stands for [j - 1/2, j + 1/2) / fs, so the mean of cos(w t) over
    a window of L samples centred on tc is sinc(w L / 2 fs) cos(w tc). The
    centres are half-sample counts h = a + b - 1, so exp(i w tc) is the row's
    first window's times a table of exp(i w k / 2 fs) over the few hundred
    offsets k within a cycle, and the sinc a table over L: two sines per
    cycle and line rather than three per window."""
    out = np.zeros(np.shape(a))
    if not coupling.hum_hz:
        return out
    h = a + b - 1
    h0 = h[:, 0]
    k = h - h0[:, None]
    n_samples = b - a
    size = max(int(k.max()), int(n_samples.max())) + 1
    for f, c, s in zip(coupling.hum_hz, coupling.hum_cos, coupling.hum_sin):
        w = np.pi * f / fs  # phase per half sample
        first = (c - 1j * s) * np.exp(1j * (w * h0))  # c cos + s sin = Re((c - i s) exp(i phase))
        turn, sinc = _phase_tables(w, 1 << (size - 1).bit_length())
        out += sinc[n_samples] * (first[:, None] * turn[k]).real
    return out


@lru_cache(maxsize=16)
def _phase_tables(w: float, size: int):
    """exp(i w k) and sin(w k)/(w k) for k < size (read-only: shared between calls)."""
    x = w * np.arange(size)
    with np.errstate(invalid="ignore", divide="ignore"):
        tables = np.exp(1j * x), np.where(x > 0, np.sin(x) / x, 1.0)
    for t in tables:
        t.flags.writeable = False
    return tables


ESTIMATE_BLOCK = 8192  # samples per block of the normal equations: bounds memory


def estimate(y: np.ndarray, starts: np.ndarray, ends: np.ndarray, fs: float,
             t_offset: float = 0.0) -> Coupling:
    """Fit the corner and hum from hold windows [starts, ends) (sample indices of y).

    Only whole samples inside each window are used; y is one contiguous
    stretch of the mux channel starting at time t_offset (seconds). The
    normal equations are summed over blocks of windows, so memory stays a
    few MB however long the stretch.
    """
    lo = np.ceil(starts).astype(np.int64)
    hi = np.floor(ends).astype(np.int64)
    ok = (hi - lo >= 4) & (lo >= 1) & (hi <= len(y))
    lo, hi = lo[ok], hi[ok]
    if len(lo) < 32:
        return Coupling()
    p = np.concatenate([[0.0], np.cumsum(y, dtype=np.float64)])
    n_col = 2 + 2 * len(HUM_HZ)
    ata, atb, btb, rows = np.zeros((n_col, n_col)), np.zeros(n_col), 0.0, 0
    per = max(1, ESTIMATE_BLOCK // int((hi - lo).max()))
    for k in range(0, len(lo), per):
        a, b = _deviations(y, p, lo[k:k + per], hi[k:k + per], fs, t_offset)
        ata += a.T @ a
        atb += a.T @ b
        btb += float(b @ b)
        rows += len(b)
    scale = np.sqrt(np.diag(ata)) + 1e-300
    coef = np.linalg.solve(ata / np.outer(scale, scale), -atb / scale) / scale
    wc = max(float(coef[0]), 0.0)
    hum = coef[2:].reshape(-1, 2)
    # Keep only hum lines that stand out of the fit's noise: a spurious line
    # would add its own error. |b + A c|^2 from the sums alone:
    rss = max(btb + 2 * coef @ atb + coef @ ata @ coef, 0.0)
    sigma = np.sqrt(rss / max(rows - n_col, 1))
    se = max(sigma, 1e-12) / scale[2:].reshape(-1, 2)  # a noise-free render has sigma 0
    keep = np.hypot(*(hum / se).T) > 6.0
    return Coupling(
        corner_hz=wc / (2 * np.pi), ramp_per_s=float(coef[1]),
        hum_hz=tuple(f for f, k in zip(HUM_HZ, keep) if k),
        hum_cos=tuple(float(c) for (c, _), k in zip(hum, keep) if k),
        hum_sin=tuple(float(s) for (_, s), k in zip(hum, keep) if k),
    )


def _deviations(y, p, lo, hi, fs, t_offset):
    """Within-window deviations of the regressors (integral of y, time, hum
    lines) and of y itself, for windows [lo, hi)."""
    width = int((hi - lo).max())
    idx = lo[:, None] + np.arange(width)
    mask = idx < hi[:, None]
    idx = np.minimum(idx, len(y) - 1)
    yy = y[idx].astype(np.float64)
    pp = p[idx] / fs + 0.5 * yy / fs  # trapezoid integral up to each sample
    tt = idx / fs + t_offset
    cols = [pp, tt]
    for f in HUM_HZ:
        cols += [np.cos(2 * np.pi * f * tt), np.sin(2 * np.pi * f * tt)]
    count = mask.sum(axis=1, keepdims=True)

    def dev(z):
        m = (z * mask).sum(axis=1, keepdims=True) / count
        return (z - m)[mask]

    return np.column_stack([dev(c) for c in cols]), dev(yy)
