"""A few-line scorer for decoded frames against simulator truth (the contract's figures)."""
from __future__ import annotations

import numpy as np


def score(frames, truth) -> dict:
    tt = np.asarray(truth.time_s)
    good_truth = ~(truth.lost | truth.sync_lost | truth.clipped)
    swing = np.ptp(truth.values[~truth.lost])
    period = np.median(np.diff(tt))
    j = np.clip(np.searchsorted(tt, frames.time_s), 1, len(tt) - 1)
    j = np.where(np.abs(tt[j - 1] - frames.time_s) < np.abs(tt[j] - frames.time_s), j - 1, j)
    near = np.abs(tt[j] - frames.time_s) < period / 4
    used = near & frames.good
    ok = used & good_truth[j]
    err = frames.values[ok] - truth.values[j[ok]]
    covered = np.zeros(len(tt), bool)
    covered[j[ok]] = True
    return dict(
        coverage=float(covered[good_truth].mean()),
        rms_pct=float(100 * np.sqrt(np.mean(err ** 2)) / swing) if len(err) else np.inf,
        time_rms_us=float(1e6 * np.sqrt(np.mean((frames.time_s[ok] - tt[j[ok]]) ** 2))) if ok.any() else np.inf,
        silent_bad=int(np.sum(used & (truth.lost[j] | truth.clipped[j]))),
        unmatched=int(np.sum(~near)),
    )


class CsvTruth:
    """The truth CSV of ../shared/data/recordings, in the simulator Truth's shape."""

    def __init__(self, path):
        a = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        self.seq, self.time_s = a[:, 0].astype(np.int64), a[:, 1]
        self.lost, self.sync_lost, self.clipped = (a[:, k] != 0 for k in (2, 3, 4))
        self.values = a[:, 5:20]
