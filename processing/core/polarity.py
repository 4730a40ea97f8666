"""Polarity evidence: is the recording inverted? (docs/DECODER.md, "Polarity")

An inverting recorder negates both channels. Slot 0 then starts at a rising
edge of the recorded sync, and cycles taken from the other edge run half a
cycle off: their "reference" is input 7 (s3 y), their inputs are the true ones
eight slots on and negated, and their triplets mix two sensors. The decoder
measures the cycles under both hypotheses (sign +1: as recorded, -1: inverted)
until this module tells them apart, block by block, from three kinds of
evidence, each a cost per hypothesis (lower: more plausible):

- reference: the reference never moves, so under the wrong hypothesis every
  value carries input 7's motion (the values' total variance);
- triplets: a still sensor reads 1 g in every pose, so the magnitude of its
  three raw values changes little from one still pose to the next (only
  through its offsets); a mixed triplet's magnitude changes freely
  (variance of log |v| over the frames where the whole board is still);
- calibration, when the board's range calibration is at hand: at rest the
  calibrated |f| is 1 g (mean (|f| - 1)^2 over the same frames).

The score is the sum of the log cost ratios; its exponential is the margin.
An evidence that cannot tell (input 7 never moves, a single still pose, no
calibration) gives a ratio near 1 and so adds nothing.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .calibration import RangeCalibration
from .layout import N_SENSORS, N_VALUES
from .still import moving_mean

SIGNS = (1.0, -1.0)  # the hypotheses: as recorded, inverted
# The decision is called certain when the wrong hypothesis costs this many
# times the right one (the product over the kinds of evidence).
MARGIN = 1.5
BLOCK_S = 1.0  # evidence is taken in blocks of this much frame time, fixed on the stream's clock
QUIET_S = 0.3  # window over which a still board holds each value
# A value holds still when its std over QUIET_S stays under this fraction of
# the raw 1 g level (hiss is ~1e-3 of it; a hand held still moves ~1e-2).
QUIET_FRACTION = 0.02
# Cost floors: the spread the right hypothesis shows anyway, so that two
# tiny costs (nothing to tell) make a ratio near 1, not a verdict.
REFERENCE_FLOOR = 0.01  # motion under 1 % of 1 g rms, summed over the inputs, is no motion (hiss, hum residue)
TRIPLET_FLOOR = 0.002  # var(log|v|): offsets of ~0.1 g change a right triplet's |v| by a few %
CALIBRATION_FLOOR = 1e-4  # (|f| - 1)^2: a 1 % calibration
MIN_STILL_FRAMES = 30  # board-still frames (0.5 s) before the triplets or calibration count


@dataclass(frozen=True)
class Verdict:
    """What the evidence so far says."""

    inverted: bool  # the more plausible hypothesis (the prior when nothing tells)
    margin: float  # cost of the other hypothesis over this one's, >= 1
    certain: bool  # margin >= MARGIN
    ratios: dict  # per kind of evidence, cost(inverted) / cost(as recorded)
    leans_inverted: bool = False  # the way the evidence leans, certain or not

    def describe(self) -> str:
        parts = ", ".join(f"{k} {v:.3g}" for k, v in self.ratios.items()) or "no evidence"
        return f"margin {self.margin:.3g}; cost inverted/as recorded: {parts}"


class _Tally:
    """Sufficient statistics of one hypothesis' frames."""

    def __init__(self):
        self.n = 0
        self.norm_sum = 0.0  # of the triplets' |v|: the raw 1 g level
        self.sum = np.zeros(N_VALUES)
        self.sum2 = np.zeros(N_VALUES)
        self.still = 0  # board-still frames
        self.log_sum = np.zeros(N_SENSORS)
        self.log_sum2 = np.zeros(N_SENSORS)
        self.cal_err2 = 0.0

    def add(self, time_s: np.ndarray, values: np.ndarray, calibration: RangeCalibration | None) -> None:
        n = len(values)
        if n < 3:
            return
        self.n += n
        self.norm_sum += float(np.linalg.norm(values.reshape(n, N_SENSORS, 3), axis=2).mean(axis=1).sum())
        self.sum += values.sum(axis=0)
        self.sum2 += (values * values).sum(axis=0)
        still = board_still(time_s, values)
        if not still.any():
            return
        v = values[still].reshape(-1, N_SENSORS, 3)
        logm = np.log(np.maximum(np.linalg.norm(v, axis=2), 1e-12))
        self.still += len(v)
        self.log_sum += logm.sum(axis=0)
        self.log_sum2 += (logm * logm).sum(axis=0)
        if calibration is not None:
            f = np.linalg.norm(calibration.apply(values[still]), axis=2)
            self.cal_err2 += float(((f - 1.0) ** 2).sum()) / N_SENSORS

    def raw_g(self) -> float:
        return self.norm_sum / self.n if self.n else np.nan

    def reference_cost(self, g: float) -> float:
        """The values' total variance, with the floor at `g`, the raw 1 g level
        (one for both hypotheses: their triplets' magnitudes differ)."""
        if self.n < 2:
            return np.nan
        mean = self.sum / self.n
        return float(np.sum(self.sum2 / self.n - mean * mean)) + N_VALUES * (REFERENCE_FLOOR * g) ** 2

    def triplet_cost(self) -> float:
        m = self.log_sum / max(self.still, 1)
        return float(np.mean(np.maximum(self.log_sum2 / max(self.still, 1) - m * m, 0.0))) + TRIPLET_FLOOR

    def calibration_cost(self) -> float:
        return self.cal_err2 / max(self.still, 1) + CALIBRATION_FLOOR


def board_still(time_s: np.ndarray, values: np.ndarray) -> np.ndarray:
    """(n,) bool: frames around which every value holds still (QUIET_S, QUIET_FRACTION)."""
    n = len(values)
    dt = float(np.median(np.diff(time_s))) if n > 1 else 0.0
    if n < 3 or not dt > 0:
        return np.zeros(n, bool)
    g = float(np.median(np.linalg.norm(values.reshape(n, N_SENSORS, 3), axis=2)))
    if not g > 0:
        return np.zeros(n, bool)
    w = min(max(int(round(QUIET_S / dt)), 3), n)
    m = moving_mean(values, w)
    var = moving_mean(values * values, w) - m * m
    return np.all(var < (QUIET_FRACTION * g) ** 2, axis=1)


class Evidence:
    """The evidence for both hypotheses, added block by block (`add`), judged by `verdict`."""

    def __init__(self, calibration: RangeCalibration | None = None, prior_inverted: bool = False):
        self.calibration = calibration
        self.prior_inverted = bool(prior_inverted)
        self.tally = {s: _Tally() for s in SIGNS}

    def add(self, sign: float, time_s: np.ndarray, values: np.ndarray) -> None:
        """One block's good frames decoded under hypothesis `sign`."""
        self.tally[sign].add(np.asarray(time_s, float), np.asarray(values, float), self.calibration)

    def verdict(self) -> Verdict:
        up, down = self.tally[1.0], self.tally[-1.0]
        ratios = {}
        g = max(up.raw_g(), down.raw_g())  # the right triplets' |v|: a mixed one with the reference in it is smaller
        r_up, r_down = up.reference_cost(g), down.reference_cost(g)
        if np.isfinite(r_up) and np.isfinite(r_down) and r_up > 0 and r_down > 0:
            ratios["reference"] = r_down / r_up
        if min(up.still, down.still) >= MIN_STILL_FRAMES:
            ratios["triplets"] = down.triplet_cost() / up.triplet_cost()
            if self.calibration is not None:
                ratios["calibration"] = down.calibration_cost() / up.calibration_cost()
        score = float(sum(np.log(r) for r in ratios.values()))
        margin = float(np.exp(abs(score)))
        certain = margin >= MARGIN
        inverted = (score < 0) if certain else self.prior_inverted
        return Verdict(inverted=inverted, margin=margin, certain=certain, ratios=ratios,
                       leans_inverted=score < 0)
