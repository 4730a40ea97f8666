"""The board's two line-level outputs, in continuous time (SIGNAL.md, "The board").

Left: the multiplexer staircase. Each slot holds its input's voltage; at the
slot's start the output settles exponentially from the previous level (so the
waveform is continuous and its sub-sample timing survives sampling) and,
now and then, carries a short glitch, both within the first quarter of the slot.
Right: the counter's most significant bit, low in slots 0-7 and high in 8-15,
with a few-microsecond edge.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.layout import N_SLOTS, SYNC_HIGH_FIRST_SLOT

SETTLED_TO = 1e-6  # the transient has decayed to this fraction of the step at settle_fraction
SYNC_EDGE_S = 2e-6  # rise/fall time constant of the MSB line
GLITCH_START = (0.02, 0.14)  # glitch onset, fraction of the slot (uniform)
GLITCH_WIDTH = (0.01, 0.06)  # glitch length, fraction of the slot: ends before 20 % of it


def slot_levels(bounds: np.ndarray, volts_at, ref_v: float, sample_at: str = "slot") -> np.ndarray:
    """Voltage each slot holds: input k % 16 sampled at the slot's centre ("slot": a plain
    multiplexer) or at its cycle's start ("cycle": a board that samples and holds all inputs
    together); input 15 is the reference."""
    centres = 0.5 * (bounds[1:] + bounds[:-1])
    inputs = np.arange(len(centres)) % N_SLOTS
    if sample_at == "cycle":
        centres = bounds[:-1][np.arange(len(centres)) - inputs]
    volts = volts_at(centres)  # (n_slots, 15)
    levels = np.full(len(centres), float(ref_v))
    axis = inputs < N_SLOTS - 1
    levels[axis] = volts[np.flatnonzero(axis), inputs[axis]]
    return levels


@dataclass(frozen=True)
class Glitches:
    """Per slot: whether it glitches, where (fractions of the slot) and by how much (volts)."""
    has: np.ndarray
    start: np.ndarray
    end: np.ndarray
    volts: np.ndarray


def draw_glitches(n_slots: int, s, rng: np.random.Generator) -> Glitches:
    start = rng.uniform(*GLITCH_START, n_slots)
    return Glitches(rng.random(n_slots) < s.glitch_prob, start, start + rng.uniform(*GLITCH_WIDTH, n_slots),
                    rng.uniform(-s.glitch_v, s.glitch_v, n_slots))


def analog_outputs(t: np.ndarray, bounds: np.ndarray, levels: np.ndarray, glitches: Glitches, s,
                   rng: np.random.Generator, sync_present: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(mux volts, MSB in recorded full-scale units) at times t (any block); s is a LineInSettings.

    sync_present: bool per sample, False where the sync line is disconnected (reads 0).
    rng: draws the board noise of this block.
    """
    n_slots = len(levels)
    k = np.clip(np.searchsorted(bounds, t, "right") - 1, 0, n_slots - 1)
    start = bounds[k]
    u = (t - start) / (bounds[k + 1] - start)  # position within the slot, 0..1
    mux = levels[k]
    # The transient: exponential settling from the previous level, evaluated only where it is
    # not yet below SETTLED_TO of the step (past that it is exactly the held level).
    tau = s.settle_fraction / np.log(1 / SETTLED_TO)
    tr = np.flatnonzero(u < s.settle_fraction)
    kt = k[tr]
    mux[tr] += (levels[np.maximum(kt - 1, 0)] - levels[kt]) * np.exp(-u[tr] / tau)

    g = glitches
    early = np.flatnonzero(u < GLITCH_START[1] + GLITCH_WIDTH[1])  # every glitch lies in here
    cand = early[g.has[k[early]]]
    on = cand[(u[cand] >= g.start[k[cand]]) & (u[cand] < g.end[k[cand]])]
    mux[on] += g.volts[k[on]]
    if s.board_noise_v:
        mux += s.board_noise_v * rng.standard_normal(len(t), dtype=np.float32)

    half = SYNC_HIGH_FIRST_SLOT
    high = (k % N_SLOTS) >= half
    sync = np.where(high, s.sync_fs, -s.sync_fs)
    # The MSB edge: only the first few time constants after each edge differ from the level.
    dt = t - bounds[k - (k % half)]
    near = np.flatnonzero(dt < 30 * SYNC_EDGE_S)
    sync[near] *= 1 - 2 * np.exp(-dt[near] / SYNC_EDGE_S)
    sync[~sync_present] = 0.0
    return mux, sync
