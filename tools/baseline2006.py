"""The 2006 system, re-implemented plainly as the baseline every benchmark compares against.

Decoder (thesis section 3, SIGNAL.md's "method of the original 2006 system"): find the
falling edges of the sync channel (right, not inverted), cut each cycle between two
edges into 16 equal slots, average the middle of each slot and subtract the same
cycle's reference slot (input 15). No droop correction, no gap or clipping handling.

Orientation (thesis 4.1-4.3): windowed min/max range calibration (eq. 4), the
two-pose rotation with the measured vectors rotated apart to 90 degrees (eq. 5-9),
the smallest rotation S from the rest reading to the current one (eq. 11-13) and the
limb direction as S^-1 x (eq. 14 read the only way under which it works; see
docs/ORIENTATION.md). Re-derived for SIGNAL.md's specific-force convention: at rest an
axis pointing up reads +1 g, so the rest reading in pose A is +z and in pose B -x.

    python tools/baseline2006.py RANGE.wav TAKE.wav TRUTH.json -o directions.csv
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from processing.core.frames import Frames  # noqa: E402
from processing.core.layout import N_SENSORS, N_SLOTS, REF_SLOT  # noqa: E402

SLOT_MIDDLE = (0.25, 0.75)  # the part of each slot averaged: past the switching transient
WINDOW_S = 0.5  # thesis 4.1: an extreme counts only if held over the whole t_max window


def decode_2006(audio: np.ndarray, fs: float) -> Frames:
    """One frame per pair of consecutive falling sync edges (right channel)."""
    x = np.asarray(audio, np.float64)
    sig, sync = x[:, 0], x[:, 1]
    thr = 0.5 * (np.percentile(sync, 5) + np.percentile(sync, 95))
    hi = sync > thr
    fall = np.flatnonzero(hi[:-1] & ~hi[1:]) + 1
    # Linear interpolation of the crossing for a sub-sample cycle start.
    y0, y1 = sync[fall - 1] - thr, sync[fall] - thr
    edge = (fall - 1) + y0 / np.where(y0 != y1, y0 - y1, 1.0)
    if len(edge) < 2:
        return Frames.empty()
    start, length = edge[:-1], np.diff(edge)
    k = np.arange(N_SLOTS)
    a = start[:, None] + length[:, None] * (k + SLOT_MIDDLE[0]) / N_SLOTS
    b = start[:, None] + length[:, None] * (k + SLOT_MIDDLE[1]) / N_SLOTS
    cs = np.concatenate([[0.0], np.cumsum(sig)])
    ia, ib = np.ceil(a).astype(int), np.floor(b).astype(int) + 1
    ib = np.minimum(ib, len(sig))
    slots = (cs[ib] - cs[ia]) / np.maximum(ib - ia, 1)
    values = slots[:, :REF_SLOT] - slots[:, REF_SLOT:REF_SLOT + 1]
    period = np.median(length)
    seq = np.concatenate([[0], np.cumsum(np.maximum(np.round(length[:-1] / period), 1))]).astype(np.int64)
    seq += int(round(start[0] / period))
    n = len(start)
    return Frames(seq=seq, time_s=start / fs, values=values, locked=np.ones(n, bool),
                  clipped=np.zeros(n, bool), suspect=np.zeros(n, bool))


def range_2006(time_s: np.ndarray, values: np.ndarray, window_s: float = WINDOW_S):
    """Thesis 4.1: per axis, the extremes that held over a whole window.

    For every window of `window_s` (sliding, one frame at a time: the thesis's loop
    "evaluated repetitively") the window's smallest value is a maximum candidate and its
    largest a minimum candidate (B_max = max(B_minTemp, B_max)); a jerk shorter than
    the window cannot move them. Returns (vmin, vmax), each (15,).
    """
    from scipy.ndimage import maximum_filter1d, minimum_filter1d

    n = max(int(round(window_s / np.median(np.diff(time_s)))), 1)
    lo = minimum_filter1d(values, n, axis=0, mode="nearest")[n // 2: len(values) - n // 2]
    hi = maximum_filter1d(values, n, axis=0, mode="nearest")[n // 2: len(values) - n // 2]
    return hi.min(0), lo.max(0)


def apply_range_2006(values, vmin, vmax):
    """Thesis eq. 4: each axis scaled to [-1, 1]."""
    return 2 * (values - vmin) / (vmax - vmin) - 1


def pose_rotation_2006(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Thesis eq. 5-9 for specific force: M with M e_z = a', M (-e_x) = b'.

    a, b: mean calibrated readings (sensor frame) in pose A and pose B. They are rotated
    apart symmetrically about a x b to 90 degrees first (thesis fig. 6). M maps
    limb-frame vectors to sensor-frame vectors.
    """
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    m, d = a + b, a - b
    m, d = m / np.linalg.norm(m), d / np.linalg.norm(d)
    an, bn = (m + d) / np.sqrt(2), (m - d) / np.sqrt(2)
    ex, ez = -bn, an
    return np.column_stack([ex, np.cross(ez, ex), ez])


def smallest_rotation_direction(f_limb: np.ndarray) -> np.ndarray:
    """Thesis eq. 11-14: S turns the rest reading e_z onto f; the limb is S^-1 e_x."""
    f = f_limb / np.linalg.norm(f_limb, axis=-1, keepdims=True)
    r = np.cross([0.0, 0.0, 1.0], f)
    s = np.linalg.norm(r, axis=-1)
    c = f[..., 2]
    k = np.where(s[..., None] > 1e-12, r / np.where(s > 1e-12, s, 1)[..., None], [1.0, 0, 0])
    ex = np.array([1.0, 0, 0])
    # Rodrigues for S^T = rotation by -angle about k, applied to e_x.
    kx = k @ ex
    cross = np.cross(k, ex)
    return ex * c[..., None] - cross * s[..., None] + k * (kx * (1 - c))[..., None]


def orient_2006(range_frames: Frames, take: Frames, pose_a_s, pose_b_s) -> np.ndarray:
    """Limb directions (n, 5, 3) in the world frame (z up) for every frame of `take`."""
    vmin, vmax = range_2006(range_frames.time_s, range_frames.values)
    cal = apply_range_2006(take.values, vmin, vmax).reshape(-1, N_SENSORS, 3)
    t = take.time_s
    ia = (t > pose_a_s[0]) & (t < pose_a_s[1])
    ib = (t > pose_b_s[0]) & (t < pose_b_s[1])
    out = np.empty_like(cal)
    for s in range(N_SENSORS):
        m = pose_rotation_2006(cal[ia, s].mean(0), cal[ib, s].mean(0))
        out[:, s] = smallest_rotation_direction(cal[:, s] @ m)  # rows: M^T f
    return out


def write_directions(path, time_s, seq, d):
    cols = [f"s{s + 1}_d{a}" for s in range(N_SENSORS) for a in "xyz"]
    with open(path, "w") as f:
        f.write("seq,time_s," + ",".join(cols) + "\n")
        np.savetxt(f, np.column_stack([seq, time_s, d.reshape(len(d), -1)]),
                   fmt=["%d", "%.7f"] + ["%.6f"] * len(cols), delimiter=",")


def main(argv=None):
    from processing.wav import read_wav

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("range_wav")
    p.add_argument("take_wav")
    p.add_argument("truth_json", help="for the pose intervals only")
    p.add_argument("-o", "--out", required=True)
    a = p.parse_args(argv)
    rf = decode_2006(*read_wav(a.range_wav)[::-1])
    tk = decode_2006(*read_wav(a.take_wav)[::-1])
    tr = json.loads(Path(a.truth_json).read_text())
    d = orient_2006(rf, tk, tr["pose_a_s"], tr["pose_b_s"])
    write_directions(a.out, tk.time_s, tk.seq, d)
    return 0


if __name__ == "__main__":
    sys.exit(main())
