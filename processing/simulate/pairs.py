"""Two-pass pairs with known truth: the same motion acted slowly (a slowdown that wanders
along the take, with pauses) and at natural speed (with idle time before and after),
rendered as two take folders on one board (docs/SIMULATOR.md, "Two-pass pairs").

The truth files follow ../shared/data/takes: the slow one carries `tmap_out_s` /
`tmap_src_s` (slow motion time -> source time), the natural one `speed` 1 and its
`motion_start_s` after the idle time, so `score_timemap.py` scores either.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..bvh import Motion
from .render import render_range, render_take
from .settings import LineInSettings


@dataclass(frozen=True)
class PairSpec:
    slow_min: float = 2.0  # local slowdown range of the slow pass
    slow_max: float = 8.0
    wander_s: float = 3.0  # the slowdown changes on about this time scale (source seconds)
    pauses: int = 1  # pauses in the slow pass
    pause_s: float = 1.5
    idle_before_s: float = 2.0  # the natural take's idle time
    idle_after_s: float = 1.5
    natural_invert: bool = False  # the natural take from an inverting recorder
    natural_fs: int = 48000
    sample_at: str = "slot"  # the board's slot timing (LineInSettings.sample_at), range and takes


def slowdown_map(duration_src: float, spec: PairSpec, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(out_s, src_s): slow motion time -> source time, the local slowdown wandering
    between slow_min and slow_max, with pauses."""
    ds = 0.01
    s = np.arange(0.0, duration_src + ds, ds)
    knots = np.linspace(0, duration_src, max(3, int(duration_src / spec.wander_s) + 2))
    k = np.interp(s, knots, rng.uniform(spec.slow_min, spec.slow_max, len(knots)))
    from scipy.ndimage import gaussian_filter1d
    k = np.clip(gaussian_filter1d(k, spec.wander_s / ds / 4, mode="nearest"), spec.slow_min, spec.slow_max)
    dout = k * ds
    for p in rng.uniform(0.25, 0.75, spec.pauses) * duration_src:  # a pause: out time runs, source waits
        dout[np.argmin(np.abs(s - p))] += spec.pause_s
    return np.r_[0.0, np.cumsum(dout[1:])], s


def played(motion: Motion, out_s: np.ndarray, src_s: np.ndarray) -> Motion:
    """The motion played on a map (out time -> source time), at its own frame rate."""
    from ..retime.apply import retime_bvh
    from ..retime.timemap import TimeMap, strictly_increasing

    src = strictly_increasing(np.asarray(src_s, float), 1e-7)
    tm = TimeMap(src, np.asarray(out_s, float), np.full(len(src), np.nan))
    new, _ = retime_bvh(motion, tm, (float(out_s[0]), float(out_s[-1])))
    return new


def with_idle(motion: Motion, before_s: float, after_s: float) -> Motion:
    fps = motion.fps
    a, b = int(round(before_s * fps)), int(round(after_s * fps))
    frames = np.concatenate([np.repeat(motion.frames[:1], a, 0), motion.frames, np.repeat(motion.frames[-1:], b, 0)])
    return Motion(motion.joints, motion.frame_time, frames, motion.root_position)


def write_pair(directory, motion: Motion, bones=None, spec: PairSpec = PairSpec(), seed: int = 0,
               board_seed: int = 7, source: str = "", range_toml=None) -> dict[str, Path]:
    """Render and write DIR/slow/, DIR/natural/ (take folders with truth) and the board's
    calibration; returns their paths."""
    from ..cli import main as mocap

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng([seed, 0x2BA5])
    if range_toml is None:
        range_toml = d / "board.toml"
        if not range_toml.exists():
            render_range(board_seed, LineInSettings(seed=seed + 100, sample_at=spec.sample_at)).write(d, "range")
            if mocap(["calibrate-range", str(d / "range.wav"), "-o", str(range_toml)]):
                raise RuntimeError("range calibration of the rendered board failed")
    out_s, src_s = slowdown_map(motion.duration_s, spec, rng)
    slow_motion = played(motion, out_s, src_s)
    nat_motion = with_idle(motion, spec.idle_before_s, spec.idle_after_s)
    paths = {"range": Path(range_toml)}
    for name, mot, settings, extra in (
            ("slow", slow_motion, LineInSettings(seed=seed + 1, sample_at=spec.sample_at), {"tmap_out_s": out_s.tolist(),
                                                                "tmap_src_s": src_s.tolist(), "speed": 1.0}),
            ("natural", nat_motion, LineInSettings(seed=seed + 2, invert=spec.natural_invert, fs=spec.natural_fs,
                                                   sample_at=spec.sample_at),
             {"speed": 1.0})):
        take = render_take(mot, bones, 1.0, board_seed, settings, source=source)
        folder = d / name
        folder.mkdir(exist_ok=True)
        take.write(folder, name)
        truth = take.truth_dict()
        truth.update(extra)
        if name == "natural":
            truth["motion_start_s"] = truth["motion_start_s"] + spec.idle_before_s
            truth["motion_end_s"] = truth["motion_start_s"] + motion.duration_s
        (folder / f"{name}.truth.json").write_text(json.dumps(truth) + "\n")
        rel = Path("..") / Path(range_toml).name if Path(range_toml).parent == d else Path(range_toml).resolve()
        (folder / "take.toml").write_text(f'segments = ["{name}.wav"]\nrange = "{rel}"\nrig = "full_body"\n')
        paths[name] = folder
    return paths

