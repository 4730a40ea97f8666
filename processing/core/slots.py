"""Cycles and slots: from sync edges to the hold windows of the 16 slots.

A cycle runs from one slot-0 edge to the next; the opposite edge between them
starts slot 8. Slots 0-7 divide the first half evenly, slots 8-15 the second
(the RC timer is steady to about 0.5 % within one cycle, SIGNAL.md), so
fractional slot lengths need no special case.
"""
from __future__ import annotations

import numpy as np

from .layout import N_SLOTS, SYNC_HIGH_FIRST_SLOT

# Part of each slot averaged: after the switching transient (up to 25 % of
# the slot, SIGNAL.md) and the ADC's settling tail; before the next slot's
# band-limited step starts to ring in.
HOLD = (0.34, 0.93)
# A cycle whose halves differ by more than this, or whose period moved more
# than PERIOD_TOL from the recent ones, was torn by lost samples.
HALF_TOL = 0.004
PERIOD_TOL = 0.012


def slot_starts(f0: np.ndarray, half: np.ndarray, f1: np.ndarray) -> np.ndarray:
    """(n, 17) slot boundaries: starts of slots 0..15 and the next cycle's start."""
    k = np.arange(SYNC_HIGH_FIRST_SLOT + 1) / SYNC_HIGH_FIRST_SLOT
    first = f0[:, None] + (half - f0)[:, None] * k[None, :-1]
    second = half[:, None] + (f1 - half)[:, None] * k[None, :]
    return np.concatenate([first, second], axis=1)


def hold_windows(f0, half, f1, prev_len):
    """Hold windows (a, b) of shape (n, 17): column 0 is the previous cycle's
    reference slot [f0 - prev_len, f0), columns 1..16 are slots 0..15."""
    b = slot_starts(f0, half, f1)
    starts = np.concatenate([(f0 - prev_len)[:, None], b[:, :N_SLOTS]], axis=1)
    lens = np.concatenate([prev_len[:, None], b[:, 1:] - b[:, :-1]], axis=1)
    return starts + HOLD[0] * lens, starts + HOLD[1] * lens


def pair_cycles(zero_pos, half_pos, recent_period):
    """Match each pair of consecutive slot-0 edges with the half edge between.

    Returns (f0, half, f1, ok) for every consecutive pair of zero edges; ok is
    False where the pair is not one clean cycle (no or several half edges,
    unequal halves, a period unlike its predecessors').
    """
    f0, f1 = zero_pos[:-1], zero_pos[1:]
    lo = np.searchsorted(half_pos, f0, side="right")
    hi = np.searchsorted(half_pos, f1, side="left")
    one = hi - lo == 1
    h = half_pos[np.minimum(lo, len(half_pos) - 1)] if len(half_pos) else np.zeros(len(f0))
    period = f1 - f0
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = (h - f0) / period
    ok = one & (np.abs(ratio - 0.5) < HALF_TOL)
    ok &= np.abs(period / recent_period - 1) < PERIOD_TOL
    return f0, np.where(one, h, 0.5 * (f0 + f1)), f1, ok
