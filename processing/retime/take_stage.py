"""The take workflow's retime stage: a natural take naming its slow pass in take.toml
(`[retime] slow = "../walk_slow"`) gets `out/retimed.bvh`, the slow take's limbs at this
take's timing, with this take's heading and warp edits applied (docs/TAKE.md).

Cached like the other stages: its key covers what the match reads, this take's orient key,
rig and fps, the slow take's decode, calibrate and orient results (their cache names are their
keys) and rig, and RETIME_VERSION; not edits.toml, which only poses the cached match again
(out/retimed.bvh is posed from the cached match and written on every run).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import InputError

OUT_BVH = "retimed.bvh"
OUT_MAP = "retimed.timemap.csv"
# The stage's own version (in its key): a change of the matching gives another map from the same
# takes. 2 = a doubtful match aligned four ways; rows out of idles and through holds. 3 = a
# match that put slow motion into the natural take's idle aligned again pinned there. 4 = a
# slow take's still end at the map's pace up to the natural take's settling. 5 = frozen
# stretches of a slow still stretch one instant of its rows. 6 = the slow take's tilts for the
# prediction oriented without the flick test. 7 = a long natural take that repeats itself marked.
# 8 = a doubtful match tried pinned whenever the natural take idles; a marked best giving way to
# an unmarked one as good; the map's corner where the natural take leaves an idle.
# 9 = a loosely explained match's last stage on coarser knots (twopass.LOOSE_FIT_KNOT_S).
RETIME_VERSION = 9


def _slow_keys(slow_res) -> list:
    """What of the slow take the match reads: its decode, calibrate and orient results (their
    cache names are their keys) and its rig; not its export (edits.toml), which it never reads."""
    from ..take import _fingerprint

    root = slow_res.config.root
    names = sorted(p.name for p in (root / ".cache").glob("*.npz") if not p.name.startswith("export-"))
    rig = Path(slow_res.config.rig)
    return [names, _fingerprint(rig) if rig.is_file() else str(slow_res.config.rig)]


def _within(edits, span, where, notes: list[str]):
    """The edits with only the warp constraints inside `span` (s); a note for each left out."""
    from dataclasses import replace

    inside = []
    for i, (raw, c) in enumerate(zip(edits.warp, edits.warp_constraints()), 1):
        if span[0] <= c.at_s <= span[1]:
            inside.append(raw)
        else:
            notes.append(f"{where}: warp constraint {i} ({c.describe()}) is outside the retimed animation "
                         f"({span[0]:.3f}-{span[1]:.3f} s) and acts on out/take.bvh only")
    return replace(edits, warp=inside)


def retime_stage(cfg, res, cache, key_of, say, inputs_key: str) -> None:
    """Run (or load) the retime stage for take result `res`; sets res.retimed_pose,
    res.retimed_directions and res.outputs['retimed']."""
    import time

    from ..directions import Directions
    from ..edits import load_edits
    from ..export import write_pose_bvh
    from ..rig import load_rig
    from ..take import export_poses, process_take
    from . import take_signals
    from .takes import directions_on_map, retime_signals

    t0 = time.perf_counter()
    slow_cfg_root = cfg.retime_slow
    from ..take_folder import load_take
    if load_take(slow_cfg_root).retime_slow is not None:
        raise InputError(f"{slow_cfg_root}: the slow take names a slow pass of its own ([retime]); "
                         "retime onto one natural take at a time")
    slow_res = process_take(slow_cfg_root, progress=None)
    slow_edits = load_edits(slow_res.config.edits_path)
    if slow_edits.headings or slow_edits.warp:  # on the slow take's clock; the retimed animation
        # takes this take's edits (natural-take seconds), so those would be lost without a word
        res.notes.append(f"{slow_res.config.edits_path}: its heading keys and warp constraints act on the "
                         f"slow take's own out/take.bvh, not on {cfg.root / 'out' / OUT_BVH}; give them in "
                         f"{cfg.edits_path} (natural-take seconds)")
    key = key_of("retime", inputs_key, _slow_keys(slow_res), RETIME_VERSION)
    out = cfg.root / "out"
    paths = {"retimed": out / OUT_BVH, "retimed_map": out / OUT_MAP}
    hit = cache.load("retime", key)
    # the map is written by the match only; out/retimed.bvh is posed from the cache on every run
    if hit is not None and paths["retimed_map"].exists():
        try:
            d = Directions(hit["seq"], hit["time_s"], hit["direction"], hit["dyn"], hit["quat"],
                           json.loads(str(hit["meta"])))
            doubt = str(hit["doubt"])
            res.cached.append("retime")
            say("[5/5] retime: cached")
        except KeyError:
            hit = None
    if "retime" not in res.cached:
        say(f"[5/5] retime onto this take's timing from {slow_cfg_root} ...")
        match = retime_signals(take_signals.from_result(slow_res, str(slow_cfg_root)),
                               take_signals.from_result(res, str(cfg.root)), cfg.fps)
        fit = match.match.fit
        t = np.arange(fit.t_s[0], fit.t_s[-1] + 1e-9, 1.0 / cfg.fps)
        d = directions_on_map(slow_res.directions, t, np.interp(t, fit.t_s, fit.u_s))
        out.mkdir(exist_ok=True)
        from ..commands._retime_twopass import write_map
        write_map(paths["retimed_map"], match.match)
        tm = match.match.time_map
        doubt = match.match.doubt if match.match.low_confidence else ""
        cache.save("retime", key, {"seq": d.seq, "time_s": d.time_s, "direction": d.direction, "dyn": d.dyn,
                                   "quat": d.quat, "meta": np.array(json.dumps(d.meta)),
                                   "map_src": tm.src_s, "map_dst": tm.dst_s, "map_conf": tm.confidence,
                                   "doubt": np.array(doubt)})
        res.ran.append("retime")
    if doubt:  # on every run, cached or not, and with -q: the result is written but in doubt
        res.notes.append(f"{paths['retimed']}: LOW CONFIDENCE ({slow_cfg_root}): {doubt}; check the plot of "
                         f"`mocap retime {slow_cfg_root} --take {cfg.root} -o check.bvh --plot retime.png`")
    rig = load_rig(cfg.rig)
    # warp constraints are met at the BVH's own frames, as in the export stage; the retimed
    # animation spans the natural take's acted part only, so a constraint elsewhere in the take
    # (valid for out/take.bvh) is left out of it, and said so
    edits = _within(load_edits(cfg.edits_path), (d.time_s[0], d.time_s[-1]), paths["retimed"], res.notes)
    pose, uniform, _ = export_poses(d, rig, edits, cfg.fps, say)
    # written on every run: posed from the cached match with today's edits, it is never stale (an
    # export that ran in an earlier run, one that stopped before this stage, leaves no other trace)
    write_pose_bvh(paths["retimed"], uniform, cfg.fps)
    res.retimed_pose, res.retimed_directions = pose, d
    res.outputs.update(paths)
    if "retime" in res.ran:
        say(f"[5/5] retime: done in {time.perf_counter() - t0:.2f} s ({paths['retimed']})")
