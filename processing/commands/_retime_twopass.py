"""`mocap retime SLOW_TAKE --take NATURAL_TAKE -o retimed.bvh` and `mocap retime anim.bvh
--take NATURAL_TAKE -o out.bvh`: every sensor matched (docs/RETIMING.md, "Two passes")."""
from __future__ import annotations

from pathlib import Path

from ..errors import InputError


def write_map(path: Path, match) -> None:
    """The time map CSV; a doubtful match is marked on its first line (a comment)."""
    from ..retime import timemap

    timemap.write_csv(path, match.time_map)
    if match.low_confidence:
        text = path.read_text()
        path.write_text(f"# LOW CONFIDENCE: {match.doubt}; check the plot\n" + text)


def _report(out, map_path, match, first_s, extra="") -> None:
    conf = f"fit r2 {match.confidence:.2f}"
    print(f"retime (two passes, every sensor): -> {out}; time map {map_path}; first frame at "
          f"{first_s:.3f} s of the natural take; {conf}{extra}")
    if match.low_confidence:
        print(f"retime: LOW CONFIDENCE: {match.doubt}. The result is written and marked.")


def _plot_path(given: str) -> Path:
    """The PNG the plot goes to (a name without a suffix gets .png, as matplotlib would add)."""
    p = Path(given)
    return p if p.suffix else p.with_name(p.name + ".png")


def run_takes(args) -> int:
    from ..export import EXPORT_FPS, export_bvh
    from ..retime.takes import retime_takes

    out = Path(args.output)
    if out.suffix.lower() != ".bvh":
        raise InputError(f"{out}: two takes retime to a .bvh output")
    if args.fps is not None and args.fps not in EXPORT_FPS:
        raise InputError(f"--fps must be one of {', '.join(map(str, EXPORT_FPS))}, got {args.fps:g}")
    if Path(args.keys).resolve() == Path(args.take).resolve():
        raise InputError(f"{args.keys}: the slow take and --take {args.take} are the same take; give the slow "
                         "pass first and the natural pass as --take")
    res = retime_takes(args.keys, args.take, fps=args.fps)
    export_bvh(out, res.pose, res.fps)
    map_path = Path(args.map) if args.map else out.with_suffix(".timemap.csv")
    write_map(map_path, res.match)
    extra = ""
    if args.plot:
        from ..plot.twopass import plot_twopass
        png = _plot_path(args.plot)
        plot_twopass(png, res.match, title=f"{args.keys} -> {args.take}")
        extra = f"; plot {png}"
    extra += f"; sensors left out (no signal): {', '.join(res.left_out)}" if res.left_out else ""
    _report(out, map_path, res.match, float(res.pose.times_s[0]), extra)
    return 0


def run_bvh(args) -> int:
    from ..bvh import read_bvh, write_bvh
    from ..retime.apply import retime_bvh
    from ..retime.keyed import retime_keyed_bvh

    src, out = Path(args.keys), Path(args.output)
    if out.suffix.lower() != ".bvh":
        raise InputError(f"{out}: a BVH retimes to a .bvh output")
    motion = read_bvh(src)
    match, bones, span = retime_keyed_bvh(motion, args.take, bones_table=args.bones, unit_m=args.unit_m,
                                          where=str(src))
    used = sorted(bones)
    ends = match.time_map(motion.times[[0, -1]])
    new, start = retime_bvh(motion, match.time_map, span, crop=True)
    cut = max(span[0] - ends[0], 0.0) + max(ends[1] - span[1], 0.0)
    if cut > 0.01:
        print(f"{out}: {cut:.2f} s of the animation maps outside the natural take "
              f"({span[0]:.2f}-{span[1]:.2f} s) and is left out")
    write_bvh(out, new)
    map_path = Path(args.map) if args.map else out.with_suffix(".timemap.csv")
    write_map(map_path, match)
    extra = ""
    if args.plot:
        from ..plot.twopass import plot_twopass
        png = _plot_path(args.plot)
        plot_twopass(png, match, sensors=used, title=f"{args.keys} -> {args.take}")
        extra = f"; plot {png}"
    _report(out, map_path, match, start, f"; {new.n_frames} frames at {motion.fps:.4g} fps, "
            f"sensors {', '.join(f's{k + 1} on {bones[k]}' for k in used)}{extra}")
    return 0


def wants_twopass(args) -> bool:
    """A take folder as the animation, or a BVH, without --object: every sensor. With --object
    it is the one-sensor path, whatever the path turns out to be (its reader says what is wrong)."""
    src = Path(args.keys)
    return args.object is None and (src.is_dir() or src.suffix.lower() == ".bvh")


# Options of the one-sensor path (`--object`), which every sensor's matching does not use: given
# here they would be silently ignored (a --span the user trusts, a --method peaks never run)
ONE_SENSOR_OPTIONS = ("calibration", "sensor", "span", "method", "peaks", "anchor_peaks", "pairing", "threshold",
                      "epsilon", "band", "max_slope", "open")
ONE_SENSOR = "the one-sensor path: --object NAME --sensor S"


def refuse_unused(args, what: str, unused: tuple[str, ...], whose: str) -> None:
    for name in unused:
        value = getattr(args, name)
        if value is not None and value is not False:  # 0 is given (0 == False)
            raise InputError(f"--{name.replace('_', '-')} is not used when {what} is retimed on every sensor "
                             f"(it is for {whose})")


def run(args) -> int:
    if not args.take:
        raise InputError("retiming onto every sensor needs the natural take: --take NATURAL_TAKE "
                         "(or give --object and --sensor for the one-sensor path)")
    if Path(args.keys).is_dir():
        refuse_unused(args, "a slow take", ONE_SENSOR_OPTIONS, ONE_SENSOR)
        refuse_unused(args, "a slow take", ("bones", "unit_m", "up"), "a keyed BVH")
        return run_takes(args)
    refuse_unused(args, "a BVH", ONE_SENSOR_OPTIONS, ONE_SENSOR)
    if args.fps is not None:
        raise InputError(f"--fps: a keyed BVH retimed on every sensor keeps its own frame rate "
                         f"(--fps is for a slow take's retimed skeleton)")
    if args.up not in (None, "y"):
        raise InputError(f"--up {args.up}: a keyed BVH retimed on every sensor is read Y up (the BVH "
                         "convention); export it Y up, or retime one joint with --object NAME --sensor S")
    return run_bvh(args)

