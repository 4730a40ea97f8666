"""The coupling's inverse model: hum means over windows, by tables, against the direct formula."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings, strategies as st

from processing.core import coupling as cpl
from processing.core.slots import hold_windows


def direct_hum_means(coupling, t0, t1):
    """The mean of sum(c cos(w t) + s sin(w t)) over [t0, t1), one sine per term and window."""
    tc, half = 0.5 * (t0 + t1), 0.5 * (t1 - t0)
    out = np.zeros(np.shape(t0))
    for f, c, s in zip(coupling.hum_hz, coupling.hum_cos, coupling.hum_sin):
        w = 2 * np.pi * f
        out += np.sin(w * half) / (w * half) * (c * np.cos(w * tc) + s * np.sin(w * tc))
    return out


@settings(max_examples=40, deadline=None)
@given(fs=st.sampled_from([44100.0, 48000.0, 88200.0, 96000.0]), cycle_hz=st.floats(50, 70),
       start_s=st.floats(0, 4 * 3600), n=st.integers(1, 40),
       lines=st.lists(st.tuples(st.sampled_from(cpl.HUM_HZ), st.floats(-0.01, 0.01), st.floats(-0.01, 0.01)),
                      min_size=1, max_size=6, unique_by=lambda x: x[0]),
       seed=st.integers(0, 1000))
def test_hum_means_are_the_window_means_of_the_hum(fs, cycle_hz, start_s, n, lines, seed):
    rng = np.random.default_rng(seed)
    period = fs / cycle_hz * (1 + 0.005 * rng.uniform(-1, 1, n))
    f0 = start_s * fs + np.concatenate([[0.0], np.cumsum(period[:-1])]) + rng.uniform(0, 1, n)
    f1 = f0 + period
    half = f0 + period * (0.5 + 0.003 * rng.uniform(-1, 1, n))
    a, b = hold_windows(f0, half, f1, (f1 - half) / 8)
    a, b = np.ceil(a).astype(np.int64), np.floor(b).astype(np.int64)
    coupling = cpl.Coupling(corner_hz=10.0, hum_hz=tuple(f for f, _, _ in lines),
                            hum_cos=tuple(c for _, c, _ in lines), hum_sin=tuple(s for _, _, s in lines))
    want = direct_hum_means(coupling, (a - 0.5) / fs, (b - 0.5) / fs)
    # Both round the phase w t (up to 1e7 rad after 4 h) to a few parts in 1e16 of itself.
    phase = 2 * np.pi * max(coupling.hum_hz) * f1[-1] / fs
    tol = 8 * np.finfo(float).eps * phase * sum(abs(c) + abs(s) for _, c, s in lines) + 1e-15
    assert np.allclose(cpl.hum_means(coupling, a, b, fs), want, rtol=0, atol=tol)


def test_no_hum_is_zero():
    a = np.array([[10, 40]])
    assert np.array_equal(cpl.hum_means(cpl.Coupling(corner_hz=5.0), a, a + 20, 48000.0), np.zeros((1, 2)))
