"""Limb directions on disk: the CSV `mocap orient` writes.

Header: `seq,time_s,s1_dx,s1_dy,s1_dz,...,s5_dz,s1_dyn,...,s5_dyn,s1_qw,s1_qx,s1_qy,s1_qz,...`
- `sK_d*`: unit direction of limb K's bone (its x axis) in the world frame, z up;
- `sK_dyn`: dynamic acceleration at the sensor in g (how far the reading is from gravity);
- `sK_q*`: the limb's tilt as a quaternion, scalar first (w, x, y, z), limb -> world;
- `sK_conf`: confidence in [0, 1] from the part of the reading the estimate could not
  explain (`# conf` says how; 0 where the reading was saturated and bridged). Older
  files without it read as NaN.
A sensor not worn (`only_worn`) is NaN in every column, written `NaN`, and named in `# unused_sensors`.
`# key: value` lines after the header carry metadata (JSON values), as in captures.
"""
from __future__ import annotations

import io
import os
from dataclasses import dataclass, field

import numpy as np

from .core.layout import N_SENSORS
from .csvmeta import head_lines, split_meta_csv
from .errors import InputError, open_input

DIR_COLS = tuple(f"s{s + 1}_d{a}" for s in range(N_SENSORS) for a in "xyz")
DYN_COLS = tuple(f"s{s + 1}_dyn" for s in range(N_SENSORS))
QUAT_COLS = tuple(f"s{s + 1}_q{a}" for s in range(N_SENSORS) for a in "wxyz")
CONF_COLS = tuple(f"s{s + 1}_conf" for s in range(N_SENSORS))
HEADER = ("seq", "time_s", *DIR_COLS, *DYN_COLS, *QUAT_COLS)  # what every directions CSV has
WRITTEN = (*HEADER, *CONF_COLS)  # what write_directions writes (the confidence came later)


@dataclass
class Directions:
    seq: np.ndarray  # (n,) int64
    time_s: np.ndarray  # (n,)
    direction: np.ndarray  # (n, 5, 3) unit vectors, world frame, z up
    dyn: np.ndarray  # (n, 5) dynamic acceleration, g
    quat: np.ndarray  # (n, 5, 4) scalar first, limb -> world
    meta: dict = field(default_factory=dict)
    conf: np.ndarray | None = None  # (n, 5) confidence in [0, 1]; None: not known (NaN on disk)

    def confidence(self) -> np.ndarray:
        return np.full(self.dyn.shape, np.nan) if self.conf is None else self.conf


def write_directions(path, d: Directions) -> None:
    n = len(d.seq)
    cols = np.column_stack([d.seq, d.time_s, d.direction.reshape(n, -1), d.dyn, d.quat.reshape(n, -1),
                            d.confidence()])
    buf = io.StringIO()
    if n:
        np.savetxt(buf, cols, delimiter=",",
                   fmt=["%d", "%.7f"] + ["%.6f"] * len(DIR_COLS) + ["%.4f"] * len(DYN_COLS)
                   + ["%.6f"] * len(QUAT_COLS) + ["%.6f"] * len(CONF_COLS))
    with open(path, "w") as f:
        f.write(head_lines(WRITTEN, d.meta))
        f.write(buf.getvalue().replace("nan", "NaN"))  # the spelling numpy, pandas, R and MATLAB all read


def only_worn(d: Directions, worn) -> Directions:
    """The directions with every sensor not in `worn` (indices) NaN, and named in the metadata
    (`unused_sensors`): a sensor that was not worn or not calibrated gives no measurement, and
    its numbers (a confidence of 1 for a sensor lying still on the table) would read as one."""
    off = [k for k in range(N_SENSORS) if k not in set(worn)]
    if not off:
        return d
    direction, dyn, quat, conf = d.direction.copy(), d.dyn.copy(), d.quat.copy(), d.confidence().copy()
    for a in (direction, dyn, quat, conf):
        a[:, off] = np.nan
    return Directions(d.seq, d.time_s, direction, dyn, quat,
                      {**d.meta, "unused_sensors": [f"s{k + 1}" for k in off]}, conf)


def read_directions(path) -> Directions:
    path = os.fspath(path)
    with open_input(path, "a directions CSV", "r") as f:
        meta, header, rows = split_meta_csv(f)
    missing = [c for c in HEADER if c not in (header or [])]
    if missing:
        raise InputError(f"{path}: not a directions CSV (lacks {', '.join(missing[:3])}...); "
                         f"expected the header `mocap orient` writes")
    try:
        a = np.loadtxt(rows, delimiter=",", ndmin=2) if rows else np.zeros((0, len(header)))
    except ValueError as e:
        raise InputError(f"{path}: malformed directions row ({e})") from None
    col = {c: i for i, c in enumerate(header)}
    n = len(a)

    def take(names):
        return a[:, [col[c] for c in names]]

    return Directions(seq=a[:, col["seq"]].astype(np.int64), time_s=a[:, col["time_s"]],
                      direction=take(DIR_COLS).reshape(n, N_SENSORS, 3), dyn=take(DYN_COLS),
                      quat=take(QUAT_COLS).reshape(n, N_SENSORS, 4), meta=meta,
                      conf=take(CONF_COLS) if all(c in col for c in CONF_COLS) else None)
