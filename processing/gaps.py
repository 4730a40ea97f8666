"""Holes in a take: stretches without a usable frame, which the take workflow bridges.

Orientation, skeleton and export interpolate across a missing stretch, so a jack pulled out
for two seconds mid-walk still gives a smooth BVH, moving through poses the actor never
held. `mocap decode` counts the lost cycles and `mocap level-check` names the silence, but a
user who only runs `mocap process` would not know. `gaps` finds the holes in the decoded
frames and says, from the frames inside each, why it is empty.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Shorter holes (a clipped heel strike, one lost cycle) are what the smoothing bridges anyway;
# the shared natural walk's longest run of clipped cycles (heel strikes) is 0.12 s
GAP_NOTE_S = 0.25
MAX_NOTES = 3  # more holes than this: the first ones and a count


@dataclass(frozen=True)
class Gap:
    start_s: float  # the last good frame before it
    end_s: float  # the first good frame after it
    lost: int  # cycles missing from the recording (no signal, or samples the recorder lost)
    unlocked: int  # cycles decoded without sync edges
    clipped: int
    suspect: int  # torn by a gap, or otherwise untrustworthy

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    def cause(self) -> str:
        counts = {"lost": self.lost, "unlocked": self.unlocked, "clipped": self.clipped, "suspect": self.suspect}
        worst = max(counts, key=counts.get)
        return {"lost": f"{self.lost} cycles lost: no signal, the jack or cable came loose, or the recorder lost samples",
                "unlocked": f"{self.unlocked} cycles without sync: a loose jack or cable, or the sync channel muted",
                "clipped": f"{self.clipped} cycles clipped: lower the capture gain",
                "suspect": f"{self.suspect} cycles torn or suspect"}[worst]


def gaps(frames, min_s: float = GAP_NOTE_S) -> list[Gap]:
    """The holes longer than `min_s` between good frames (Frames.good), in time order."""
    good = frames.good
    t, seq = frames.time_s[good], frames.seq[good]
    if len(t) < 2:
        return []
    out = []
    for i in np.flatnonzero(np.diff(t) > min_s):
        a, b = float(t[i]), float(t[i + 1])
        inside = (frames.seq > seq[i]) & (frames.seq < seq[i + 1])
        out.append(Gap(a, b, int(seq[i + 1] - seq[i] - 1 - inside.sum()), int((~frames.locked[inside]).sum()),
                       int((frames.locked & frames.clipped)[inside].sum()),
                       int((frames.locked & ~frames.clipped & frames.suspect)[inside].sum())))
    return out


def gap_notes(frames, where: str) -> list[str]:
    """One line per hole (at most MAX_NOTES, then a count), for the user to hear."""
    found = gaps(frames)
    notes = [f"{where}: no usable frames for {g.duration_s:.2f} s from {g.start_s:.2f} s ({g.cause()}); "
             f"the animation is bridged across it" for g in found[:MAX_NOTES]]
    if len(found) > MAX_NOTES:
        rest = found[MAX_NOTES:]
        notes.append(f"{where}: and {len(rest)} more holes of {sum(g.duration_s for g in rest):.2f} s in all "
                     f"(`mocap level-check` on the recording says where the signal went)")
    return notes
