"""Where a retime's peaks are kept, and the choice between stored and detected peaks.

- `--peaks FILE`: that file, read when it exists (the user's edits), else written;
- a take without `--peaks`, when the method uses the peaks (method "peaks", DTW anchors):
  the take's edits.toml `[retime]` table, beside the take's other edits: read when it
  holds peaks, else written (delete the table to detect again);
- otherwise OUT.peaks.json beside the output, written for the user to edit, never read.

Detected peaks are stored BEFORE pairing, so that when the counts do not pair the user
has them to edit (docs/RETIMING.md, method `peaks`, step 4).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import MocapError
from . import pairing
from .pipeline import detect_peaks, object_curve_for


@dataclass(frozen=True)
class PeakStore:
    path: Path
    in_edits: bool  # the take's edits.toml [retime] (else a peaks file)
    readable: bool  # stored peaks there are used instead of detecting them

    def load(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(object, sensor) peak times kept here, or None if there are none to use."""
        if not self.readable:
            return None
        if self.in_edits:
            from ..edits import load_edits

            table = load_edits(self.path).retime
            if not table or "object_peaks_s" not in table:
                return None
            return pairing.peaks_from_table(table, f"{self.path} [retime]")
        return pairing.read_peaks(self.path) if self.path.exists() else None

    def save(self, object_name: str, sensor: str, object_s, sensor_s, detection: dict) -> None:
        if self.in_edits:
            from ..edits import load_edits, save_edits

            edits = load_edits(self.path)
            edits.retime = pairing.peaks_table(object_name, sensor, object_s, sensor_s, detection)
            save_edits(self.path, edits)
        else:
            pairing.write_peaks(self.path, object_name, sensor, object_s, sensor_s, detection)


def peak_store(output: str | os.PathLike, take: str | os.PathLike | None = None,
               peaks_file: str | os.PathLike | None = None, peaks_used: bool = False) -> PeakStore:
    """Where the peaks of a retime writing `output` live (module docstring). `peaks_used`:
    the method uses them (method "peaks" or DTW anchors), not only offers them for editing."""
    if take is not None and peaks_file is None and peaks_used:
        return PeakStore(Path(take) / "edits.toml", True, True)
    if peaks_file is not None:
        return PeakStore(Path(peaks_file), False, True)
    return PeakStore(Path(output).with_suffix(".peaks.json"), False, False)


@dataclass(frozen=True)
class PeakChoice:
    given: tuple[np.ndarray, np.ndarray] | None  # the peaks the method is to use (None: its own)
    detected: tuple | None  # (object, sensor) detections (peaks.Peaks) when detected this run
    wrote: bool  # detected peaks were stored


def choose_peaks(store: PeakStore, curves, settings, object_name: str, sensor: str) -> PeakChoice:
    """Stored peaks when there are some, else detect and store them. With DTW and no
    anchors the peaks are only offered for editing: a failed detection is no error then."""
    used = settings.method == "peaks" or settings.anchor_peaks
    given = store.load()
    if given is not None:
        return PeakChoice(given, None, False)
    try:
        k, q = detect_peaks(curves, settings, object_curve_for(settings))
    except MocapError:
        if used:
            raise
        return PeakChoice(None, None, False)
    detection = {"threshold_g": k.threshold_g, "epsilon_g_per_s": k.epsilon_g_per_s,
                 "sensor_threshold_g": q.threshold_g, "sensor_epsilon_g_per_s": q.epsilon_g_per_s,
                 "lag_s": settings.peaks.lag_s}
    store.save(object_name, sensor, k.time_s, q.time_s, detection)
    return PeakChoice((k.time_s, q.time_s) if used else None, (k, q), True)
