"""Render whole recordings: plain, a take from a motion, or a board's range calibration.

    rec = render_recording(LineInSettings(fs=44100, hp_corner_hz=(25, 20)))
    rec.audio, rec.fs, rec.truth.values; rec.write("out", "r03")
    take = render_take(builtin("reach"), speed=0.25, board_seed=7)
    rng = render_range(board_seed=7)
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..bvh import Motion
from ..wav import write_wav
from . import recorder
from .board import Board, make_board
from .kinematics import Trajectory
from .linein import analog_outputs, draw_glitches, slot_levels
from .scenes import RangeSchedule, TakeTimeline, range_trajectory, take_trajectory, tumbling_trajectory
from .settings import LineInSettings
from .timing import slot_boundaries
from .truth import Truth, cycle_truth

BLOCK = 1 << 20  # oversampled samples rendered at a time


@dataclass
class Recording:
    audio: np.ndarray  # (n, 2) float32, full scale +-1, exactly what the WAV holds
    fs: int
    truth: Truth
    settings: LineInSettings
    board: Board
    meta: dict = field(default_factory=dict)  # what else the truth files carry

    def settings_dict(self) -> dict:
        return {"settings": self.settings.to_dict(), "board": self.board.to_dict(),
                "gain_fs_per_v": self.settings.gain_fs_per_v,
                "note": "values = level(i) - level(reference) in WAV full-scale units (SIGNAL.md); "
                        "for debugging only, a decoder must not read this"}

    def write(self, directory: str | os.PathLike, name: str) -> dict[str, Path]:
        """NAME.wav, NAME.truth.csv, NAME.json (render settings); returns the paths."""
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        paths = {"wav": d / f"{name}.wav", "truth_csv": d / f"{name}.truth.csv", "json": d / f"{name}.json"}
        write_wav(paths["wav"], self.fs, self.audio, self.settings.fmt)
        self.truth.write_csv(paths["truth_csv"])
        paths["json"].write_text(json.dumps({"name": name, **self.settings_dict()}, indent=1) + "\n")
        return paths


@dataclass
class Take(Recording):
    directions: np.ndarray = None  # (n_cycles, 5, 3) each limb's unit bone vector per truth cycle

    def truth_dict(self) -> dict:
        """The layout of ../shared/data/takes/*.truth.json (score_orient.py reads it)."""
        return {**self.meta, "board_seed": self.board.seed,
                "recorder": {"fs": self.fs, "invert": self.settings.invert, "swap": self.settings.swap},
                "time_s": np.round(self.truth.time_s, 7).tolist(),
                "direction": np.round(self.directions, 6).tolist()}

    def write(self, directory, name):
        paths = super().write(directory, name)
        paths["truth_json"] = Path(directory) / f"{name}.truth.json"
        paths["truth_json"].write_text(json.dumps(self.truth_dict()) + "\n")
        return paths


@dataclass
class RangeRecording(Recording):
    def truth_dict(self) -> dict:
        """The layout of ../shared/data/takes/board7_range.truth.json, plus the hold intervals."""
        return {**self.board.to_dict(), "gain_fs_per_v": self.settings.gain_fs_per_v, **self.meta}

    def write(self, directory, name):
        paths = super().write(directory, name)
        paths["truth_json"] = Path(directory) / f"{name}.truth.json"
        paths["truth_json"].write_text(json.dumps(self.truth_dict(), indent=1) + "\n")
        return paths


def render_linein(settings: LineInSettings, trajectory: Trajectory, board: Board,
                  mount_override=None) -> tuple[np.ndarray, Truth]:
    """The sensors following `trajectory`, through the board and the recorder -> (audio, truth)."""
    s = settings
    rng = np.random.default_rng([s.seed, 0x5111])
    pre = recorder.preroll_s(s)
    n_pre = int(round(pre * s.fs))
    n_rec = int(round(s.duration_s * s.fs))
    t_start = -n_pre / s.fs
    bounds, k0 = slot_boundaries(t_start, (n_rec + 1) / s.fs, s, rng)
    mount = board.mount_rotations() if mount_override is None else mount_override
    levels = slot_levels(bounds, lambda t: board.volts(trajectory.specific_force_g(t, mount)), board.ref_v,
                         s.sample_at)

    os_rate = s.fs * s.adc_oversample
    n_os = (n_pre + n_rec) * s.adc_oversample
    glitches = draw_glitches(len(levels), s, rng)
    x_os = np.empty((n_os, 2))
    for a in range(0, n_os, BLOCK):  # in blocks: the analog signal's temporaries stay small
        t = t_start + np.arange(a, min(n_os, a + BLOCK)) / os_rate
        present = np.ones(len(t), bool)
        for t_loss, d in s.sync_loss:
            present &= ~((t >= t_loss) & (t < t_loss + d))
        mux, sync = analog_outputs(t, bounds, levels, glitches, s, rng, present)
        x_os[a:a + len(t)] = recorder.line_level(mux, sync, s)
    x, clipped = recorder.record(x_os, s, rng, t_start)
    del x_os
    x, clipped = x[n_pre:n_pre + n_rec], clipped[n_pre:n_pre + n_rec]
    truth = cycle_truth(bounds, k0, levels, s, n_rec, clipped, recorder.gap_samples(s, n_rec))
    return recorder.finish(x, s), truth


def render_recording(settings: LineInSettings = LineInSettings(), board_seed: int | None = None) -> Recording:
    """A plain recording: the five sensors tumble smoothly (values over most of the +-1 g range)."""
    board = make_board(settings.seed if board_seed is None else board_seed)
    traj = tumbling_trajectory(np.random.default_rng([settings.seed, 0x7]), settings.duration_s)
    audio, truth = render_linein(settings, traj, board)
    return Recording(audio, settings.fs, truth, settings, board)


def render_take(motion: Motion, bones=None, speed: float = 1.0, board_seed: int = 7,
                settings: LineInSettings = LineInSettings(), fraction=0.6, unit_m: float | None = None,
                facing_deg: float = 0.0, timeline: TakeTimeline = TakeTimeline(),
                source: str = "") -> Take:
    """A take: pose A, pose B, then `motion` at `speed`; settings.duration_s is set to fit.

    bones: five 'Joint->Child' names (sensor 1..5 in order); default: the built-in skeleton's.
    """
    from ..motions import DEFAULT_BONES
    bones = list(DEFAULT_BONES if bones is None else bones)
    traj = take_trajectory(motion, bones, speed, fraction, unit_m, facing_deg, timeline)
    s = replace(settings, duration_s=traj.duration_s)
    board = make_board(board_seed)
    audio, truth = render_linein(s, traj, board)
    meta = {"source": source, "speed": speed, "bones": bones,
            "sensors": "s1..s5 follow the bones in this order",
            "pose_a_s": list(timeline.pose_a_s), "pose_b_s": list(timeline.pose_b_s),
            "motion_start_s": timeline.motion_start,
            "poses": "pose A: every limb's x axis horizontal (facing direction), z up; pose B: x pointing down",
            "world": "z up, x = facing direction during calibration",
            "mount_quat_xyzw": board.mount.tolist()}
    return Take(audio, s.fs, truth, s, board, meta, directions=traj.directions(truth.board_time_s))


def render_range(board_seed: int = 7, settings: LineInSettings = LineInSettings(),
                 schedule: RangeSchedule = RangeSchedule()) -> RangeRecording:
    """The board's range calibration: each sensor held with each axis up and down in turn."""
    from scipy.spatial.transform import Rotation
    board = make_board(board_seed)
    traj, holds = range_trajectory(np.random.default_rng([board_seed, settings.seed, 0x4A]), schedule)
    s = replace(settings, duration_s=traj.duration_s)
    audio, truth = render_linein(s, traj, board, mount_override=Rotation.identity(5))
    meta = {"note": f"each sensor visits six axis-aligned orientations, held ~{schedule.hold_s} s, with short jerks",
            "holds": {f"s{i + 1}": [list(h) for h in hs] for i, hs in enumerate(holds)}}
    return RangeRecording(audio, s.fs, truth, s, board, meta)
