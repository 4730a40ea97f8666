"""The sensor board: five LIS3L02AQ-like tri-axis accelerometers (SIGNAL.md, "The board").

Ratiometric outputs: zero-g level near Vdd/2, about Vdd/5 per g, saturating at
+-RANGE_G. Each axis has its own offset and gain, within +-10 % of nominal, and
each sensor sits in its box at its own rotation relative to the limb (the
mounting rotation). Everything is drawn from one seed so a board can be
rendered again for its range-calibration recording.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ..core.layout import N_SENSORS, N_VALUES

VDD_V = 3.3  # supply; the outputs are ratiometric to it
ZERO_G_V = VDD_V / 2  # LIS3L02AQ: zero-g level at Vdd/2
SENS_V_PER_G = VDD_V / 5  # LIS3L02AQ: sensitivity Vdd/5 per g
RANGE_G = 2.0  # full scale +-2 g; beyond it the output saturates
SPREAD = 0.10  # per-axis offset and gain spread, +-10 % (SIGNAL.md)
REF_SPREAD = 0.03  # the stabilised reference: within +-3 % of Vdd/2


@dataclass(frozen=True)
class Board:
    seed: int
    zero_v: np.ndarray  # (15,) output at 0 g per input (s1 x, y, z, ... s5 z), volts
    sens_v_per_g: np.ndarray  # (15,) volts per g per input
    ref_v: float  # input 15, the reference
    mount: np.ndarray  # (5, 4) sensor frame in the limb frame, scalar-last quaternions

    def volts(self, specific_force_g: np.ndarray) -> np.ndarray:
        """(..., 5, 3) specific force in each sensor's frame, g -> (..., 15) output volts."""
        f = np.clip(np.asarray(specific_force_g, float), -RANGE_G, RANGE_G)
        return self.zero_v + self.sens_v_per_g * f.reshape(*f.shape[:-2], N_VALUES)

    def mount_rotations(self) -> Rotation:
        return Rotation.from_quat(self.mount)

    def to_dict(self) -> dict:
        """The truth file's form (same keys as ../shared/data/takes/*_range.truth.json, plus the mounts)."""
        return {"board_seed": self.seed, "zero_v": self.zero_v.tolist(),
                "sens_v_per_g": self.sens_v_per_g.tolist(), "ref_v": self.ref_v,
                "mount_quat_xyzw": self.mount.tolist()}


def make_board(seed: int, mount: str = "random") -> Board:
    """A board drawn from `seed`. mount: "random" (any rotation per sensor) or "identity"."""
    rng = np.random.default_rng([seed, 0xB0A4D])
    zero = ZERO_G_V * (1 + rng.uniform(-SPREAD, SPREAD, N_VALUES))
    sens = SENS_V_PER_G * (1 + rng.uniform(-SPREAD, SPREAD, N_VALUES))
    ref = ZERO_G_V * (1 + rng.uniform(-REF_SPREAD, REF_SPREAD))
    if mount == "random":
        q = Rotation.random(N_SENSORS, random_state=rng).as_quat()
    elif mount == "identity":
        q = np.tile([0.0, 0.0, 0.0, 1.0], (N_SENSORS, 1))
    else:
        raise ValueError(f"mount must be 'random' or 'identity', not {mount!r}")
    return Board(seed, zero, sens, float(ref), q)
