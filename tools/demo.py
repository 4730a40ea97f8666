#!/usr/bin/env python3
"""`make demo`: from the repository alone, render a simulated capture session and run the
pipeline on it, printing where every output is.

The demo is a list of steps run in order; each is a function taking the shared
`Demo` context and recording the files it made in `demo.files`. To add a step
(calibrate, orient, process, plot...), append a function decorated with `@step`
at the END of this file; it runs after the ones above it and may read
`demo.files[...]` they left. A step that cannot run yet calls `demo.skip(why)`.
"""
from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

STEPS = []


def step(fn):
    STEPS.append(fn)
    return fn


class Skip(Exception):
    pass


@dataclass
class Demo:
    out: Path
    files: dict[str, Path] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def skip(self, why: str):
        raise Skip(why)

    def mocap(self, *argv) -> None:
        """Run a `mocap` command in this process; a non-zero exit stops the demo."""
        from processing.cli import main
        argv = [str(a) for a in argv]
        rc = main(argv)
        if rc:
            raise SystemExit(f"demo: `mocap {' '.join(argv)}` failed (exit {rc})")

    def has_command(self, name: str) -> bool:
        return (REPO / "processing" / "commands" / f"{name.replace('-', '_')}.py").exists()


# --- the simulator (helper H1) ----------------------------------------------
DEMO_MOTION = "reach"  # built-in: both arms forward, overhead, down
DEMO_SPEED = 0.25  # acted at a quarter speed, as slow takes are
DEMO_BOARD = 7


@step
def simulate_range(demo: Demo):
    """The board's range-calibration recording."""
    demo.mocap("simulate", "range", "--board-seed", DEMO_BOARD, "--seed", 1, "-o", demo.out / "range", "-q")
    demo.files["range_wav"] = demo.out / "range.wav"
    demo.files["range_truth"] = demo.out / "range.truth.json"


@step
def simulate_take(demo: Demo):
    """A take on the same board: pose A, pose B, then the built-in motion."""
    demo.mocap("simulate", "take", "--motion", DEMO_MOTION, "--speed", DEMO_SPEED, "--board-seed", DEMO_BOARD,
               "--seed", 2, "--hp", "10,8", "-o", demo.out / "take", "-q")
    demo.files["take_wav"] = demo.out / "take.wav"
    demo.files["take_truth"] = demo.out / "take.truth.json"
    demo.files["take_truth_csv"] = demo.out / "take.truth.csv"


@step
def decode(demo: Demo):
    """Decode both recordings, and compare the take's frames with the simulator's truth."""
    if not demo.has_command("decode"):
        demo.skip("`mocap decode` is not there yet (processing/commands/decode.py)")
    for name in ("range", "take"):
        demo.mocap("decode", demo.out / f"{name}.wav", "-o", demo.out / f"{name}.capture.csv", "-q")
        demo.files[f"{name}_capture"] = demo.out / f"{name}.capture.csv"
    import numpy as np
    from processing.capture import read_capture
    frames, _ = read_capture(demo.files["take_capture"])
    truth = np.loadtxt(demo.files["take_truth_csv"], delimiter=",", skiprows=1)
    good = frames.good
    j = np.clip(np.searchsorted(truth[:, 1], frames.time_s[good] - 0.004), 0, len(truth) - 1)
    err = frames.values[good] - truth[j, 5:]
    swing = np.ptp(truth[:, 5:])
    demo.notes.append(f"take decoded: {good.sum()} good frames of {len(truth)} cycles, "
                      f"rms error {100 * np.sqrt(np.mean(err ** 2)) / swing:.3f} % of the swing")


# --- steps of later capabilities go below, in pipeline order ------------------


# --- calibration, orientation, plots (helper H3) -----------------------------
@step
def calibrate_range(demo: Demo):
    """The board's offsets and gains from its range recording; checked against the simulator's."""
    import json

    import numpy as np
    from processing.calibfile import read_range
    src = demo.files.get("range_capture", demo.files["range_wav"])
    demo.files["board"] = demo.out / "board.toml"
    demo.mocap("calibrate-range", src, "-o", demo.files["board"])
    cal, _ = read_range(demo.files["board"])
    tr = json.loads(demo.files["range_truth"].read_text())
    gain = np.array(tr["sens_v_per_g"]) * tr["gain_fs_per_v"]
    demo.notes.append(f"range calibration: gains within {100 * np.abs(cal.gain / gain - 1).max():.3f} % "
                      f"of the board's true ones")


@step
def orient(demo: Demo):
    """Limb directions of the take (poses found automatically), scored against its truth."""
    import json

    import numpy as np
    from processing.directions import read_directions
    src = demo.files.get("take_capture", demo.files["take_wav"])
    demo.files["directions"] = demo.out / "directions.csv"
    demo.mocap("orient", src, "--range", demo.files["board"], "-o", demo.files["directions"])
    demo.files["session"] = demo.out / "directions.session.toml"
    d = read_directions(demo.files["directions"])
    tr = json.loads(demo.files["take_truth"].read_text())
    tt, td = np.array(tr["time_s"]), np.array(tr["direction"], float)
    j = np.clip(np.searchsorted(tt, d.time_s - 0.004), 0, len(tt) - 1)
    el = lambda v: np.degrees(np.arcsin(np.clip(v[..., 2], -1, 1)))
    m = d.time_s > tr["motion_start_s"]
    err = (el(d.direction) - el(td[j]))[m]
    demo.notes.append(f"orientation: limb elevation rms error {np.sqrt(np.mean(err ** 2)):.2f} deg over the motion")


@step
def plot_orientation(demo: Demo):
    """Elevation per limb (dynamic acceleration shaded) and the range recording's coverage."""
    demo.mocap("plot", demo.files["directions"], "-o", demo.out / "plots")
    demo.mocap("plot", demo.files.get("range_capture", demo.files["range_wav"]), "-o", demo.out / "plots")
    demo.files["elevation_png"] = demo.out / "plots" / "elevation.png"
    demo.files["coverage_png"] = demo.out / "plots" / "coverage.png"


# --- skeleton, export and the take workflow (helper H4) ----------------------
@step
def process_take(demo: Demo):
    """The take as a take folder (recording + take.toml) run by `mocap process`: BVH and CSVs;
    then a heading edit re-run, which recomputes only the export stage."""
    import json
    import shutil

    import numpy as np
    from processing.edits import load_edits, save_edits
    from processing.take import process_take as run
    folder = demo.out / "take_folder"
    folder.mkdir(exist_ok=True)
    shutil.copy(demo.files["take_wav"], folder / "take.wav")
    (folder / "take.toml").write_text('range = "../board.toml"\nrig = "full_body"\n[export]\nfps = 30\n')
    (folder / "edits.toml").unlink(missing_ok=True)
    demo.mocap("process", folder)
    demo.files["take_folder"] = folder
    demo.files["take_bvh"] = folder / "out" / "take.bvh"
    demo.files["positions_csv"] = folder / "out" / "positions.csv"
    edits = load_edits(folder / "edits.toml")
    edits.set_heading("upper_arm_l", [[0.0, 0.0], [12.0, 30.0]], "cubic")
    save_edits(folder / "edits.toml", edits)
    res = run(folder, progress=None)
    demo.notes.append(f"take folder: after a heading edit `mocap process` recomputed only: {', '.join(res.ran)}")
    tr = json.loads(demo.files["take_truth"].read_text())
    from processing.skeleton import solve_pose
    tt, td = np.array(tr["time_s"]), np.array(tr["direction"], float)
    t = res.directions.time_s
    j = np.clip(np.searchsorted(tt, t - 0.004), 0, len(tt) - 1)
    edits.headings.clear()
    save_edits(folder / "edits.toml", edits)
    res = run(folder, progress=None)
    ref = solve_pose(res.pose.rig, t, {f"s{k + 1}": td[j, k] for k in range(5)}).joint_positions()
    sensed = [1 + b for b, bone in enumerate(res.pose.rig.bones) if bone.sensor]
    m = t > tr["motion_start_s"]
    err = np.linalg.norm(res.pose.joint_positions()[m][:, sensed] - ref[m][:, sensed], axis=2)
    demo.notes.append(f"skeleton: sensed joints within {100 * np.sqrt(np.mean(err ** 2)):.2f} cm rms of the "
                      f"true motion's (same rig), BVH {demo.files['take_bvh']}")


@step
def plot_take(demo: Demo):
    """`mocap plot TAKE/`: raw cycles with slot boundaries, elevation, stick-figure strip."""
    demo.mocap("plot", demo.files["take_folder"], "-o", demo.out / "plots" / "take")
    for name in ("raw", "elevation", "sticks"):
        demo.files[f"take_{name}_png"] = demo.out / "plots" / "take" / f"{name}.png"


@step
def retime(demo: Demo):
    """`mocap retime`: keys with the wrong timing moved to a real-speed performance."""
    sys.path.insert(0, str(REPO / "tools"))
    import retime_demo
    demo.notes += retime_demo.run(demo.out / "retime", demo.files["board"], demo.mocap)
    demo.files["retime_dir"] = demo.out / "retime"


@step
def warp(demo: Demo):
    """`mocap warp`: the worked example of docs/WARPING.md, with before/after plots."""
    sys.path.insert(0, str(REPO / "tools"))
    import warp_example
    if warp_example.main(["--out", str(demo.out / "warp-example")]):
        raise SystemExit("demo: the warp example failed")
    demo.files["warp_example"] = demo.out / "warp-example"


@step
def two_passes(demo: Demo):
    """The two-pass workflow: the built-in reach acted slowly (2x-4x, with a pause) and at
    natural speed (idle before and after, an inverting recorder), the slow pass retimed onto
    the natural one on every sensor (docs/RETIMING.md, "Two passes")."""
    import json

    import numpy as np
    from processing.motions import builtin
    from processing.retime.timemap import read_csv
    from processing.simulate.pairs import PairSpec, write_pair
    d = demo.out / "two-pass"
    pair = write_pair(d, builtin(DEMO_MOTION), spec=PairSpec(slow_min=2.0, slow_max=4.0, pause_s=1.0,
                                                              natural_invert=True),
                      seed=4, board_seed=DEMO_BOARD, range_toml=demo.files.get("board"), source=DEMO_MOTION)
    out = d / "retimed.bvh"
    demo.mocap("retime", pair["slow"], "--take", pair["natural"], "-o", out, "--plot", d / "two-pass.png")
    st, nt = (json.loads((pair[k] / f"{k}.truth.json").read_text()) for k in ("slow", "natural"))
    tm = read_csv(d / "retimed.timemap.csv")
    inside = (tm.src_s >= st["motion_start_s"]) & (tm.src_s <= st["motion_start_s"] + st["tmap_out_s"][-1])
    true = nt["motion_start_s"] + np.interp(tm.src_s[inside] - st["motion_start_s"], st["tmap_out_s"], st["tmap_src_s"])
    err = np.abs(tm.dst_s[inside] - true) * 60
    demo.files["two_pass_bvh"] = out
    demo.files["two_pass_plot"] = d / "two-pass.png"
    retimed, direct = _two_pass_elevations(pair, nt)
    demo.notes.append(f"two passes: slow take retimed onto the natural one, time map error median "
                      f"{np.median(err):.2f} frames, p95 {np.percentile(err, 95):.2f} (60 fps); the arm's "
                      f"elevations {retimed:.2f} deg rms from the truth, against {direct:.2f} captured at natural speed")


def _two_pass_elevations(pair, nt) -> tuple[float, float]:
    """Mean over the sensed arm bones of the elevation rms against the natural take's truth, over
    its motion: the slow take retimed (as `mocap retime` does it) and the natural take itself."""
    import numpy as np
    from scipy.spatial.transform import Rotation, Slerp

    from processing.core.orientation import elevation_deg
    from processing.retime import take_signals
    from processing.retime.takes import retime_signals

    slow, nat = take_signals.load(pair["slow"]), take_signals.load(pair["natural"])
    tt, td = np.array(nt["time_s"]), np.array(nt["direction"], float)
    times = tt[(tt >= nt["motion_start_s"]) & (tt <= nt.get("motion_end_s", tt[-1]))]

    def rms(pose):
        errs = []
        for b, bone in enumerate(pose.rig.bones):
            k = int(bone.sensor[1:]) - 1 if bone.sensor else -1
            if k < 0 or np.ptp(elevation_deg(td[:, k])) < 1.0:
                continue  # the bones that move (the reach moves one arm)
            t = np.clip(times, pose.times_s[0], pose.times_s[-1])
            got = elevation_deg(Slerp(pose.times_s, Rotation.from_quat(pose.rotations[:, b]))(t).apply(bone.rest))
            errs.append(np.sqrt(np.mean((got - np.interp(times, tt, elevation_deg(td[:, k]))) ** 2)))
        return float(np.mean(errs))

    return rms(retime_signals(slow, nat).pose), rms(nat.result.pose)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="out/demo", help="output directory (default out/demo)")
    args = p.parse_args(argv)
    demo = Demo(Path(args.out))
    demo.out.mkdir(parents=True, exist_ok=True)
    for fn in STEPS:
        t0 = time.perf_counter()
        try:
            fn(demo)
            print(f"demo: {fn.__name__}: done in {time.perf_counter() - t0:.1f} s")
        except Skip as why:
            print(f"demo: {fn.__name__}: skipped: {why}")
    print("demo: outputs")
    for key, path in demo.files.items():
        print(f"  {key:16s} {path}")
    for note in demo.notes:
        print(f"demo: {note}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
