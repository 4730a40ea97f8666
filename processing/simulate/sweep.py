"""Random settings spanning SIGNAL.md's whole range, for decoder sweep tests.

    for seed in range(20):
        rec = render_recording(signal_range_settings(seed, duration_s=6))
"""
from __future__ import annotations

import numpy as np

from .settings import LineInSettings

RATES_HZ = (44100, 48000, 88200, 96000)
FORMATS = ("int16", "int24", "float32")


def signal_range_settings(seed: int, duration_s: float = 8.0, faults: bool = True, **override) -> LineInSettings:
    """One draw: rate, format, corners (1-30 Hz each, sometimes DC), cycle rate 50-70 Hz with drift
    up to 0.5 %/s and wobble, polarity, channel order, hum, hiss, DC offset, gain; with `faults`,
    sometimes a silence gap, a dropped run and a sync loss (each in the middle half of the take)."""
    rng = np.random.default_rng([seed, 0x5EE9])
    corner = lambda: None if rng.random() < 0.1 else float(np.round(np.exp(rng.uniform(0, np.log(30))), 2))  # noqa: E731
    kw = dict(
        fs=int(rng.choice(RATES_HZ)), fmt=str(rng.choice(FORMATS)), duration_s=duration_s, seed=seed,
        cycle_hz=float(np.round(rng.uniform(50, 70), 2)), drift_per_s=float(rng.uniform(-0.005, 0.005)),
        wobble=float(rng.uniform(0, 0.02)), jitter=float(rng.uniform(0, 0.005)) / 4,
        start_phase=float(rng.uniform(0, 1)), hp_corner_hz=(corner(), corner()),
        gain_fs_per_v=float(rng.uniform(0.25, 0.5)), invert=bool(rng.random() < 0.5), swap=bool(rng.random() < 0.5),
        dc_offset_fs=tuple(float(v) for v in rng.uniform(-0.02, 0.02, 2)), hiss_fs=float(rng.uniform(0, 5e-4)),
        hum_fs=float(rng.uniform(0, 0.01)), hum_hz=float(rng.choice([50.0, 60.0])),
    )
    # A drift downwards from the low end, or upwards from the top, would leave 50-70 Hz.
    end = kw["cycle_hz"] * (1 + kw["drift_per_s"] * duration_s)
    if not 50 <= end <= 70:
        kw["drift_per_s"] = -kw["drift_per_s"]
    if faults:
        mid = lambda: float(rng.uniform(0.25, 0.75) * duration_s)  # noqa: E731
        gaps = []
        if rng.random() < 0.5:
            gaps.append((mid(), float(rng.uniform(0.01, 0.2)), "silence"))
        if rng.random() < 0.5:
            gaps.append((mid(), float(rng.uniform(0.005, 0.05)), "drop"))
        kw["gaps"] = tuple(gaps)
        kw["sync_loss"] = ((mid(), float(rng.uniform(0.1, 0.6))),) if rng.random() < 0.4 else ()
    kw.update(override)
    return LineInSettings(**kw)
