"""What a perfect decoder would output for a rendered recording (SIGNAL.md, "What decoding must give").

One row per complete multiplexer cycle: `seq` (cycles since the recording's
first sample, lost ones counted), `time_s` (start of slot 0 on the recording's
own sample clock: after dropped samples that clock runs behind the board's; a
cycle starting inside a dropped run gets the time of the cut),
`lost` (the cycle overlaps samples the recorder lost), `sync_lost`, `clipped`,
and the 15 values, (V_i - V_ref) x recorder gain in WAV full-scale units, as if
DC-coupled and not inverted. Files have the layout of ../shared/data/recordings/*.truth.csv.
"""
from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from ..core.layout import N_SLOTS, N_VALUES, REF_SLOT

CSV_HEADER = "seq,time_s,lost,sync_lost,clipped," + ",".join(f"v{i + 1}" for i in range(N_VALUES))


@dataclass(frozen=True)
class Truth:
    seq: np.ndarray  # int64
    time_s: np.ndarray  # start of slot 0, recording clock
    lost: np.ndarray  # bool
    sync_lost: np.ndarray  # bool
    clipped: np.ndarray  # bool
    values: np.ndarray  # (n, 15) WAV full scale
    board_time_s: np.ndarray  # start of slot 0 on the board's clock (no dropped samples), for limb truth

    def __len__(self) -> int:
        return len(self.seq)

    @property
    def good(self) -> np.ndarray:
        return ~self.lost & ~self.sync_lost & ~self.clipped

    def write_csv(self, path: str | os.PathLike) -> None:
        cols = np.column_stack([self.seq, self.time_s, self.lost, self.sync_lost, self.clipped, self.values])
        fmt = ["%d", "%.9f", "%d", "%d", "%d"] + ["%.9f"] * N_VALUES
        np.savetxt(path, cols, fmt=fmt, delimiter=",", header=CSV_HEADER, comments="")


def _overlaps(start: np.ndarray, end: np.ndarray, intervals) -> np.ndarray:
    hit = np.zeros(len(start), bool)
    for a, b in intervals:
        hit |= (start < b) & (end > a)
    return hit


def cycle_truth(bounds: np.ndarray, k0: int, levels: np.ndarray, s, n_samples: int,
                clipped: np.ndarray, gaps: list[tuple[int, int, str]]) -> Truth:
    """Truth for every complete cycle in [0, n_samples / fs) of the undropped recording.

    bounds, k0: slot starts and the first slot of cycle 0 (timing.slot_boundaries);
    levels: volts per slot; clipped: per undropped sample; gaps: recorder.gap_samples.
    """
    fs = s.fs
    starts = np.arange(k0, len(bounds) - N_SLOTS, N_SLOTS)
    starts = starts[bounds[starts + N_SLOTS] <= n_samples / fs]
    t0, t1 = bounds[starts], bounds[starts + N_SLOTS]
    lvl = levels[starts[:, None] + np.arange(N_SLOTS)]
    values = (lvl[:, :N_VALUES] - lvl[:, [REF_SLOT]]) * s.gain_fs_per_v

    lost = _overlaps(t0, t1, [(i0 / fs, i1 / fs) for i0, i1, _ in gaps])
    sync_lost = _overlaps(t0, t1, [(a, a + d) for a, d in s.sync_loss])
    c = np.concatenate(([0], np.cumsum(clipped)))
    i0 = np.clip(np.ceil(t0 * fs).astype(np.int64), 0, n_samples)
    i1 = np.clip(np.ceil(t1 * fs).astype(np.int64), 0, n_samples)
    was_clipped = c[i1] > c[i0]
    # The recording's clock: every dropped sample before a cycle's start is missing from it;
    # a cycle that starts inside a dropped run is put where the run was cut out (so time_s
    # never decreases).
    shift = np.zeros(len(t0))
    for g0, g1, mode in gaps:
        if mode == "drop":
            shift += np.clip(t0 - g0 / fs, 0.0, (g1 - g0) / fs)
    return Truth(seq=np.arange(len(starts), dtype=np.int64), time_s=t0 - shift, lost=lost,
                 sync_lost=sync_lost, clipped=was_clipped, values=values, board_time_s=t0)
