"""A take folder and its processing: decode -> calibrate -> orient (with smoothing) -> export
(heading, warp, chain, files), each stage cached under a hash of its inputs (docs/TAKE.md).

    TAKE/
      take.toml       what the take is made of (processing/take_folder.py)
      *.wav [*.json]  the recording's segments (recorderd's, with sidecars) or any WAVs
      edits.toml      every user edit (heading keys, warp constraints, retiming peaks)
      .cache/         one file per stage result, named by its key
      out/            take.bvh, positions.csv, bones.csv, directions.csv, session.toml
"""
from __future__ import annotations

import hashlib
import json
import os
import sys
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .core.dynamic import CompensationSettings
from .core.layout import N_SENSORS
from .core.poses import GIVE_POSES, RangeRecordingError, check_not_range
from .directions import Directions, only_worn, write_directions
from .edits import Edits, load_edits
from .errors import InputError, warn
from .gaps import gap_notes
from .rig import Rig, load_rig
from .skeleton import Pose, solve_pose
from .take_folder import EDITS_FILE, TAKE_FILE, TakeConfig, check_segments, load_take  # noqa: F401

CACHE_DIR = ".cache"
OUT_DIR = "out"
CACHE_VERSION = 1  # bump when a stage's output format or meaning changes
# The export stage's own version (in its key only, so that no take has to be decoded again):
# 2 = warp constraints solved at the BVH's frames; 3 = a hinge's child leans behind its parent; 4 = by its twist;
# 5 = where it may change side: minima by their prominence; 6 = CSVs with the header first, the
# confidence to 6 decimals, bones.csv flagging bridged readings (out/ rewritten in that form).
EXPORT_VERSION = 6
# The orient stage's own version (in its key only, so that no take has to be decoded again):
# 2 = the per-sensor tilt bound leaves an estimate the reading points away from (antipodal_deg);
# the joint fit is seeded as before it (its walks measured worse seeded with the new bound).
# 3 = the per-sensor estimate leans back on the reading through a flick (flick_r2); the joint
# fit's seed as before (JOINT_SEED: its settings are tuned on that seed).
ORIENT_VERSION = 3
# The joint fit's own version (in the orient key of `dynamic = "joint"` takes only):
# 2 = a clipped cycle's sensors not at the rail are readings for the fit.
JOINT_VERSION = 2
# the joint fit's seed: the per-sensor path without the antipodal exception (walk natural
# 10.59 deg seeded so, 11.73 seeded with it; docs/BENCHMARKS.md, "Dynamic compensation per sensor")
JOINT_SEED = CompensationSettings(antipodal_deg=180.0, flick_r2=(1.0, 1.0))
SMALL_FILE_BYTES = 1 << 20  # files up to this size are fingerprinted by content, larger by size+mtime
STAGES = ("decode", "calibrate", "orient", "export")


@dataclass
class TakeResult:
    config: TakeConfig
    ran: list[str] = field(default_factory=list)  # stages computed this time
    cached: list[str] = field(default_factory=list)  # stages loaded from the cache
    frames: object = None
    directions: Directions | None = None
    pose: Pose | None = None
    outputs: dict[str, Path] = field(default_factory=dict)
    calibration: object = None  # the board's range calibration (RangeCalibration)
    mountings: np.ndarray | None = None  # (5, 3, 3) the pose calibration: each sensor in its limb frame
    pose_table: dict = field(default_factory=dict)  # the pose calibration's record (pose_a_s, pose_b_s, ...)
    retimed_pose: Pose | None = None  # [retime] slow: the slow take's limbs at this take's timing
    retimed_directions: Directions | None = None
    notes: list[str] = field(default_factory=list)  # what the user must hear even with -q (LOW CONFIDENCE...)


# ------------------------------------------------------------------ cache
def _fingerprint(path: Path) -> list:
    st = path.stat()
    if st.st_size <= SMALL_FILE_BYTES:
        return [path.name, hashlib.sha256(path.read_bytes()).hexdigest()]
    return [path.name, st.st_size, st.st_mtime_ns]


def _key(stage: str, *inputs) -> str:
    blob = json.dumps([stage, CACHE_VERSION, *inputs], sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


class _Cache:
    def __init__(self, root: Path):
        self.dir = root / CACHE_DIR

    def path(self, stage: str, key: str) -> Path:
        return self.dir / f"{stage}-{key}.npz"

    def load(self, stage: str, key: str):
        p = self.path(stage, key)
        if not p.exists():
            return None
        try:
            with np.load(p, allow_pickle=False) as z:
                return {k: z[k] for k in z.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile):
            return None  # a damaged cache file is recomputed

    def save(self, stage: str, key: str, arrays: dict) -> None:
        self.dir.mkdir(exist_ok=True)
        for old in self.dir.glob(f"{stage}-*.npz"):  # one result per stage: the current one
            old.unlink()
        tmp = self.dir / f".{stage}-{key}.tmp.npz"
        np.savez(tmp, **arrays)
        os.replace(tmp, self.path(stage, key))


# ------------------------------------------------------------------ the stages
Progress = Callable[[str], None]


def _stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def decode_segments(segments, progress: Progress | None = None, settings: dict | None = None):
    """Consecutive segments decoded as one stream (a cycle may span a boundary, the
    sidecars place the gaps between them): processing.decode.decode_files' frames."""
    from .decode import decode_files

    frames, _, _ = decode_files([str(s) for s in segments], settings,
                                progress=progress is not None and sys.stderr.isatty(),
                                warn=lambda msg: None)  # said by say_truncated, cached or not
    return frames


def say_truncated(cfg: TakeConfig, warn: Callable[[str], None]) -> None:
    """One line per segment cut short (it is decoded as far as it goes): on every run, the decode
    cached or not, since the take is short of what was recorded."""
    from .wav import read_salvaged
    for seg in cfg.segments:
        read_salvaged(seg, warn)


def decode_settings(cfg: TakeConfig) -> dict:
    """The decoder's settings for the take: take.toml's [decode], then the session's
    and the board's, and the board's range calibration as polarity evidence."""
    from .calibfile import read_decode, read_range
    from .decode import resolve_settings

    tables = [cfg.decode] + ([read_decode(cfg.session)] if cfg.session else []) + [read_decode(cfg.range)]
    return resolve_settings(tables, read_range(cfg.range)[0])


def _blame_forced_polarity(cfg: TakeConfig, error: InputError) -> InputError:
    """A pose calibration that fails under a polarity the user set ([decode] inverted): that
    setting, told wrong, reads every sensor wrong ("reads 2.21 g held still"), so it leads."""
    from .calibfile import read_decode

    files = [(cfg.root / TAKE_FILE, cfg.decode)] + ([(cfg.session, read_decode(cfg.session))] if cfg.session else [])
    for path, table in files + [(cfg.range, read_decode(cfg.range))]:
        if table.inverted is not None:
            said = "yes" if table.inverted else "no"
            return InputError(f'{path}: [decode] inverted = "{said}" is set; told the wrong polarity, every '
                              f'sensor reads wrong: try "auto" (then: {error})')
    return error


def _frames_arrays(fr) -> dict:
    return {"seq": fr.seq, "time_s": fr.time_s, "values": fr.values, "locked": fr.locked,
            "clipped": fr.clipped, "suspect": fr.suspect, "polarity_uncertain": fr.polarity_uncertain}


def _frames_from(a: dict):
    from .core.frames import Frames
    return Frames(seq=a["seq"], time_s=a["time_s"], values=a["values"], locked=a["locked"],
                  clipped=a["clipped"], suspect=a["suspect"], polarity_uncertain=a["polarity_uncertain"])


def _directions_arrays(d: Directions) -> dict:
    return {"seq": d.seq, "time_s": d.time_s, "direction": d.direction, "dyn": d.dyn, "quat": d.quat,
            "conf": d.confidence(), "meta": np.array(json.dumps(d.meta))}


def _directions_from(a: dict) -> Directions:
    return Directions(seq=a["seq"], time_s=a["time_s"], direction=a["direction"], dyn=a["dyn"],
                      quat=a["quat"], meta=json.loads(str(a["meta"])), conf=a["conf"])


def _decode_key(cfg: TakeConfig, settings: dict) -> str:
    sidecars = [s.with_suffix(".json") for s in cfg.segments]
    told = {k: v for k, v in settings.items() if k != "calibration"}
    return _key("decode", [_fingerprint(s) for s in cfg.segments], [_fingerprint(p) for p in sidecars if p.exists()],
                told, _fingerprint(cfg.range), _fingerprint(cfg.session) if cfg.session else None)


def take_frames(path: str | os.PathLike, progress: Progress | None = None):
    """The take's decoded frames, from the cache `mocap process` keeps (decoded and cached if
    absent): for commands that need only the frames, e.g. retiming."""
    cfg = load_take(path)
    say_truncated(cfg, warn)
    cache = _Cache(cfg.root)
    settings = decode_settings(cfg)
    key = _decode_key(cfg, settings)
    hit = cache.load("decode", key)
    if hit is not None:
        try:
            return _frames_from(hit)
        except (KeyError, ValueError):
            pass
    fr = decode_segments(cfg.segments, progress, settings)
    if len(fr):
        cache.save("decode", key, _frames_arrays(fr))
    return fr


def orient_settings(cfg: TakeConfig, compensation: CompensationSettings | None = None):
    """The orient stage's settings for a take's [orient] table (dynamic = "joint": its seed, the
    per-sensor compensation), with `compensation` instead of the default."""
    from .orient import OrientSettings
    from .smoothing import Smoothing

    return OrientSettings(method=cfg.method, dynamic="compensate" if cfg.dynamic == "joint" else cfg.dynamic,
                          smoothing=Smoothing(*cfg.smooth) if cfg.smooth else None,
                          compensation=compensation or CompensationSettings())


def pose_from_directions(d: Directions, rig: Rig, edits: Edits | None = None,
                         progress: Progress | None = None, hinges: bool = True) -> tuple[Pose, np.ndarray]:
    """Heading (eq. 17), then warp (eq. 24), then the chain (eq. 16) for the directions; also
    each bone's flag per frame (its sensor's dynamic acceleration above the orient threshold).
    The warp's constraints hold at the capture frames nearest their times; `export_poses` makes
    them hold at the BVH's frames instead. `hinges`: as solve_pose."""
    edits = edits or Edits()
    d = _usable(d, rig, edits, progress)
    constraints = edits.warp_constraints()
    warp = None
    if constraints:
        from .warp import apply_warp

        def warp(t, directions):
            out, notes = apply_warp(t, directions, rig.names, constraints, rig)
            _say_warp(notes, progress)
            return out
    pose = solve_pose(rig, d.time_s, *_sensors(d), edits.headings, warp, hinges)
    return pose, _flags(d, rig)


def export_poses(d: Directions, rig: Rig, edits: Edits | None, fps: float,
                 progress: Progress | None = None) -> tuple[Pose, Pose, np.ndarray]:
    """(pose at the capture's frames, pose at the BVH's frames, flags): heading, warp and chain as
    pose_from_directions, but the warp is solved at the BVH's frames (frame k at t0 + k/fps, t0
    the first posed frame's time), so each constraint holds exactly at the BVH frame nearest its
    time; the capture-frame pose (the CSVs) gets the same displacement curves at its own times."""
    from dataclasses import replace

    from .export import resample
    from .skeleton import warp_pose

    edits = edits or Edits()
    d = _usable(d, rig, edits, progress)
    pose = solve_pose(rig, d.time_s, *_sensors(d), edits.headings)
    uniform = resample(pose, fps)
    constraints = edits.warp_constraints()
    if constraints:
        from .warp import warp_function

        frames = uniform.times_s
        span = (d.time_s[0], d.time_s[-1])
        # Each constraint moves to its BVH frame (one outside the take stays, to be refused as such).
        at_frames = [replace(c, at_s=float(frames[bvh_frame(c.at_s, frames[0], fps, len(frames))]))
                     if span[0] <= c.at_s <= span[1] else c for c in constraints]
        warp, notes = warp_function(frames, uniform.directions, rig.names, at_frames, rig)
        _say_warp(notes, progress)
        uniform = warp_pose(uniform, warp)
        pose = warp_pose(pose, warp)
    return pose, uniform, _flags(d, rig)


def bvh_frame(at_s: float, t0: float, fps: float, n_frames: int) -> int:
    """The BVH frame nearest a time on the take's clock (frame k sits at t0 + k/fps)."""
    return int(np.clip(np.rint((at_s - t0) * fps), 0, n_frames - 1))


def posed_directions(d: Directions, rig: Rig) -> Directions:
    """The frames the take poses and exports: those with a direction for every sensor of the rig
    (the BVH's frame 0 is the first of them)."""
    names = [f"s{k + 1}" for k in range(d.direction.shape[1])]
    used = [names.index(b.sensor) for b in rig.bones if b.sensor and b.sensor in names]
    ok = np.isfinite(d.direction[:, used]).all(axis=(1, 2)) & np.isfinite(d.quat[:, used]).all(axis=(1, 2))
    if ok.all():
        return d
    return Directions(d.seq[ok], d.time_s[ok], d.direction[ok], d.dyn[ok], d.quat[ok], d.meta, d.confidence()[ok])


def _usable(d: Directions, rig: Rig, edits: Edits, progress: Progress | None) -> Directions:
    edits.check(rig)
    names = [f"s{k + 1}" for k in range(d.direction.shape[1])]
    present = [n for k, n in enumerate(names) if np.isfinite(d.direction[:, k]).all(axis=1).any()]
    rig.check_sensors(present, "the directions")
    kept = posed_directions(d, rig)
    if kept is not d and progress:
        progress(f"  {len(d.time_s) - len(kept.time_s)} frames without a direction for every rig sensor left out")
    if len(kept.time_s) < 2:
        raise InputError(f"the directions hold {len(kept.time_s)} frames; need at least two")
    if np.any(np.diff(kept.time_s) <= 0):
        raise InputError("the directions' frame times must increase")
    return kept


def _sensors(d: Directions) -> tuple[dict, dict]:
    """Directions and tilts (scalar-last) per sensor name, as solve_pose takes them."""
    names = [f"s{k + 1}" for k in range(d.direction.shape[1])]
    dirs = {n: d.direction[:, k] for k, n in enumerate(names)}
    tilts = {n: d.quat[:, k][:, [1, 2, 3, 0]] for k, n in enumerate(names)}  # scalar first -> last
    return dirs, tilts


def _say_warp(notes, progress) -> None:
    for n in notes:
        if progress:
            progress(f"  warp: {n}")


def _flags(d: Directions, rig: Rig) -> np.ndarray:
    names = [f"s{k + 1}" for k in range(d.direction.shape[1])]
    limit = float(d.meta.get("dyn_flag_g", np.inf)) if isinstance(d.meta, dict) else np.inf
    # confidence 0: a saturated reading, bridged from its neighbours (not a measurement,
    # whatever its dyn says); NaN (a file without confidences) says nothing
    bridged = d.confidence() == 0
    flags = np.zeros((len(d.time_s), len(rig.bones)), bool)
    for b, bone in enumerate(rig.bones):
        if bone.sensor:
            k = names.index(bone.sensor)
            flags[:, b] = (d.dyn[:, k] > limit) | bridged[:, k]
    return flags


def process_take(path: str | os.PathLike, progress: Progress | None = _stderr,
                 warn: Callable[[str], None] = warn) -> TakeResult:
    """Run the take's stages, reusing every cached result whose inputs did not change. `warn`:
    what must be said even without progress (a segment cut short)."""
    from .calibfile import read_range, read_session, write_session
    from .decode import blame_polarity
    from .orient import calibrate_poses, find_poses, orient_take

    cfg = load_take(path)
    say_truncated(cfg, warn)
    rig = load_rig(cfg.rig)  # a bad rig or edits file fails before any stage runs
    load_edits(cfg.edits_path).check(rig)
    cal, source = read_range(cfg.range)  # and the calibration files, before an hour's decoding
    if cfg.session is not None:
        read_session(cfg.session)
    res = TakeResult(cfg)
    cache = _Cache(cfg.root)
    say = progress or (lambda msg: None)
    t_all = time.perf_counter()
    n_stages = len(STAGES) + (cfg.retime_slow is not None)  # the retime is stage 5 when named

    def stage(i, name, key, compute, load):
        t0 = time.perf_counter()
        hit = cache.load(name, key)
        if hit is not None:
            try:
                value = load(hit)
                res.cached.append(name)
                say(f"[{i}/{n_stages}] {name}: cached")
                return value
            except (KeyError, ValueError):
                pass  # an incompatible cache file: recompute
        say(f"[{i}/{n_stages}] {name} ...")
        value, arrays = compute()
        cache.save(name, key, arrays)
        res.ran.append(name)
        say(f"[{i}/{n_stages}] {name}: done in {time.perf_counter() - t0:.2f} s")
        return value

    # 1. decode
    settings = decode_settings(cfg)
    k_decode = _decode_key(cfg, settings)

    def do_decode():
        fr = decode_segments(cfg.segments, say, settings)
        if len(fr) == 0:
            raise InputError(f"{cfg.root}: no frames decoded from the segments (is the sync channel there?)")
        return fr, _frames_arrays(fr)

    frames = stage(1, "decode", k_decode, do_decode, _frames_from)
    res.frames = frames
    for note in gap_notes(frames, str(cfg.root)):  # every run, cached or not: the BVH bridges them unseen
        warn(note)

    # 2. calibrate: the board's range calibration and the session's pose calibration (mountings)
    # only the rig's sensors need be worn (the arm rig's three: the others may lie on the table)
    worn = [int(n[1:]) - 1 for n in rig.sensors] or list(range(N_SENSORS))
    k_cal = _key("calibrate", k_decode, _fingerprint(cfg.range),
                 _fingerprint(cfg.session) if cfg.session else None, cfg.pose_a, cfg.pose_b, cfg.pose_method,
                 *([worn] if len(worn) < N_SENSORS else []))  # five worn: the key as before

    def do_calibrate():
        fr = frames[frames.good]
        f = cal.apply(fr.values)
        try:  # before any pose: a range recording's holds would pass for poses A and B
            check_not_range(fr.time_s, fr.seq, f, worn)
        except RangeRecordingError as e:
            raise InputError(f"{cfg.root.name}: {', '.join(p.name for p in cfg.segments)} {e.reason}") from None
        if cfg.session is not None:
            _, mountings, pose = read_session(cfg.session)
            unused = [k + 1 for k in worn if pose["sensor"][k].get("unused")]
            if unused:
                raise InputError(f"{cfg.session}: sensor {unused[0]} was not calibrated in that session "
                                 f"(its rig did not use it), but this take's rig {rig.name!r} does")
        else:
            pa, pb = cfg.pose_a, cfg.pose_b
            try:
                if pa is None:
                    pa, pb = find_poses(fr.time_s, fr.seq, f, sensors=worn)
                mountings, rows = calibrate_poses(fr.time_s, f, pa, pb, cfg.pose_method, worn)
            except InputError as e:
                # the take's own way to give the poses, not mocap orient's options
                e = InputError(str(e).replace(GIVE_POSES, f"give pose_a = [t0, t1] and pose_b = [t0, t1] "
                                                          f"(seconds) in {cfg.root / 'take.toml'}"))
                raise blame_polarity(frames, _blame_forced_polarity(cfg, e)) from None
            pose = {"method": cfg.pose_method, "pose_a_s": list(pa), "pose_b_s": list(pb), "sensor": rows}
        return (mountings, pose), {"mountings": mountings, "pose": np.array(json.dumps(pose))}

    mountings, pose_table = stage(2, "calibrate", k_cal, do_calibrate,
                                  lambda a: (a["mountings"], json.loads(str(a["pose"]))))
    res.calibration, res.mountings, res.pose_table = cal, mountings, pose_table

    # 3. orient (with smoothing)
    # dynamic = "joint": the per-sensor compensation, then all bones fitted jointly with the rig
    joint = cfg.dynamic == "joint"
    rig_fp = _fingerprint(Path(cfg.rig)) if Path(cfg.rig).is_file() else cfg.rig
    k_orient = _key("orient", k_cal, cfg.method, cfg.dynamic, cfg.smooth, ORIENT_VERSION,
                    [rig_fp, JOINT_VERSION] if joint else None)

    def do_orient():
        d, _ = orient_take(frames, cal, orient_settings(cfg, JOINT_SEED if joint else None), mountings=mountings)
        if joint:
            from .jointfit import fit_take
            t0 = time.perf_counter()
            d = fit_take(frames, cal, mountings, d, rig)
            d.meta["dynamic"] = "joint"
            say(f"  joint fit with rig {rig.name!r}: {time.perf_counter() - t0:.1f} s")
        return d, _directions_arrays(d)

    directions = stage(3, "orient", k_orient, do_orient, _directions_from)
    res.directions = directions

    # 4. export: heading -> warp -> chain -> BVH and CSVs
    edits_fp = _fingerprint(cfg.edits_path) if cfg.edits_path.exists() else None
    k_export = _key("export", k_orient, rig_fp, edits_fp, cfg.fps, EXPORT_VERSION)
    out = cfg.root / OUT_DIR
    outputs = {"bvh": out / "take.bvh", "positions": out / "positions.csv", "bones": out / "bones.csv",
               "directions": out / "directions.csv", "session": out / "session.toml"}
    if not all(p.exists() for p in outputs.values()):
        for old in cache.dir.glob("export-*.npz"):
            old.unlink()  # an output was deleted: redo the stage that writes it

    def do_export():
        from .export import write_bones_csv, write_pose_bvh, write_positions_csv
        edits = load_edits(cfg.edits_path)
        pose, uniform, flags = export_poses(directions, rig, edits, cfg.fps, say)
        out.mkdir(exist_ok=True)
        write_pose_bvh(outputs["bvh"], uniform, cfg.fps)
        write_positions_csv(outputs["positions"], pose)
        write_bones_csv(outputs["bones"], pose, flags)
        write_directions(outputs["directions"], only_worn(directions, worn))
        write_session(outputs["session"], cal, source or cfg.range.name, pose_table, keep_same=True)
        return pose, {"times_s": pose.times_s, "rotations": pose.rotations, "root_m": pose.root_m}

    res.pose = stage(4, "export", k_export, do_export,
                     lambda a: Pose(rig, a["times_s"], a["rotations"], a["root_m"]))
    res.outputs = outputs
    # [retime] slow taken out: the retimed animation would go stale unseen (not following the
    # edits); the match (its cache, its map) stays for when the slow pass is named again
    stale = out / "retimed.bvh"
    if cfg.retime_slow is None and stale.exists() and any(cache.dir.glob("retime-*.npz")):
        stale.unlink()
        res.notes.append(f"{stale}: removed, with the take's [retime] slow (it would no longer follow its edits)")
    if cfg.retime_slow is not None:  # 5. the slow pass on this take's timing (retime/take_stage.py)
        from .retime.take_stage import retime_stage
        # the match reads the readings, orientations and rig, never edits.toml: a heading key or a
        # warp constraint re-poses out/retimed.bvh without matching again (seconds on a long take)
        retime_stage(cfg, res, cache, _key, say, _key("retime-inputs", k_orient, rig_fp, cfg.fps))
    say(f"{cfg.root}: {len(directions.time_s)} frames, {directions.time_s[-1] - directions.time_s[0]:.1f} s; "
        f"ran {', '.join(res.ran) or 'nothing (all cached)'} in {time.perf_counter() - t_all:.2f} s; "
        f"BVH: {outputs['bvh']}")
    return res


def plot_take(path: str | os.PathLike, out_dir: str | os.PathLike) -> list[Path]:
    """Process the take (from the cache where possible) and write its PNGs: raw signal around
    a few cycles with slot boundaries, per-sensor elevation with dynamic shading, stick figures."""
    from dataclasses import replace

    from .plot.take import plot_all

    res = process_take(path, progress=None)
    if res.retimed_pose is not None:  # a natural take with its slow pass: plot the retimed animation
        res = replace(res, pose=res.retimed_pose, directions=res.retimed_directions)
    # the sensors the rig does not use give no curve, as out/directions.csv gives them no numbers
    worn = [int(n[1:]) - 1 for n in res.pose.rig.sensors] or list(range(N_SENSORS))
    return plot_all(replace(res, directions=only_worn(res.directions, worn)), out_dir)
