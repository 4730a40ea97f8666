#!/usr/bin/env python3
"""Where and how a two-pass time map is wrong, against the truth (docs/BENCHMARKS.md, "Where
the shared walk's map is wrong").

    tools/diag_walkmap.py [--work DIR] [--match TEXT] [--plot OUT.png] [--step S]

For the two-pass bench pair whose label contains TEXT (default: the shared walk; rendered or
processed in --work by tools/bench_twopass.py): the map's signed error in natural frames at
60 fps as a function of natural time, after the DTW passes, after each refinement stage and
for the final time map's rows; and per window of --step natural seconds, each sensor's
residual rms (after the acceleration common to all sensors along gravity, as the refinement
takes it out) on the found map and on the true map. A sensor whose residual is lower on the
found map than on the true one pulls the fit towards the found map there.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tools"))


def residuals(model, t, y, valid, u, scale=None):
    """(m, 5) residual norm per sample and sensor, after the common vertical acceleration."""
    udot = np.gradient(u, t)
    at = model.sample(u)
    pred = at.predict(udot, np.gradient(udot, t), scale)
    ok = valid.all(axis=2)
    e = (pred - y) * ok[..., None]
    g = at.rt[..., 2]
    common = np.einsum("msi,msi->m", g, e) / np.maximum(ok.sum(axis=1), 1)
    e = (e - common[:, None, None] * g) * ok[..., None]
    return np.sqrt((e ** 2).sum(axis=2)), ok


def nat_error(u_found, u_true, t):
    """Signed error in natural frames (60 fps) at each natural sample: how much later the found
    map shows the slow pose u_true(t) than t (positive: the map is late)."""
    ut = np.maximum.accumulate(u_found)
    return (np.interp(u_true, ut + 1e-12 * np.arange(len(ut)), t) - t) * 60.0


def main(argv=None):
    import bench_twopass as bt
    from processing.retime import take_signals, twopass
    from processing.retime.takes import retime_signals

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--work", default="/tmp/bench_twopass")
    ap.add_argument("--match", default="shared walk")
    ap.add_argument("--plot", default="")
    ap.add_argument("--step", type=float, default=0.5)
    ap.add_argument("--seed-offset", type=int, default=0, help="the sim pairs' seeds, as tools/bench_twopass.py's")
    args = ap.parse_args(argv)
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    gens = [bt.shared_cases(work)]
    if not args.match.startswith("shared"):
        # rendered on the way (generators), so the sim pairs come last
        gens += [bt.kind_cases(work, False), bt.kind_cases(work, False, "cycle"), bt.walk_seed_cases(work, args.seed_offset),
                 bt.sim_cases(work, False, args.seed_offset)]
    case = next((c for g in gens for c in g if args.match in c[0]), None)
    if case is None:
        sys.exit(f"no bench pair matches {args.match!r}")
    label, slow_dir, nat_dir, st_path, nt_path = case
    st, nt = (json.loads(Path(p).read_text()) for p in (st_path, nt_path))
    slow, nat = take_signals.load(slow_dir), take_signals.load(nat_dir)

    stages = []  # per alignment tried: (its refinement stages, its result)
    real_refine, real_once = twopass.refine, twopass._align_once

    def recording(*a, **k):
        fit = real_refine(*a, **k)
        stages[-1][0].append(fit.u_s.copy())
        return fit

    def once(*a, **k):
        stages.append(([], None))
        r = real_once(*a, **k)
        stages[-1] = (stages[-1][0], r)
        return r

    twopass.refine, twopass._align_once = recording, once
    try:
        res = retime_signals(slow, nat)
    finally:
        twopass.refine, twopass._align_once = real_refine, real_once
    m = res.match
    t = m.t_nat
    model = take_signals.slow_side(slow, take_signals.overall_pace(slow, nat))
    u_true = bt.true_u(st, nt, t)
    end = nt.get("motion_end_s", t[-1])
    lo, hi = model.span
    inside = (t >= nt["motion_start_s"]) & (t <= end) & (u_true > lo) & (u_true < hi)
    # the kept alignment's stages (a doubtful match is aligned again several ways; one of them is kept)
    kept = next(st_ for st_, r in stages if r is not None and r.fit is m.fit)
    curves = {"dtw": m.dtw_u, **{f"stage{i + 1}": s for i, s in enumerate(kept)}}
    err = {k: nat_error(v, u_true, t) for k, v in curves.items()}
    # the time map's rows (what score_timemap scores), against the true natural time of each row
    keys, dst = m.time_map.src_s, m.time_map.dst_s
    true_dst = nt["motion_start_s"] + np.interp(keys - st["motion_start_s"], st["tmap_out_s"], st["tmap_src_s"]) \
        if "tmap_out_s" in st else nt["motion_start_s"] + (keys - st["motion_start_s"]) * st["speed"]
    rows = keys >= st["motion_start_s"]
    row_err = (dst - true_dst)[rows] * 60.0
    out = {"case": label, "r2": m.confidence, "rows_median": float(np.median(np.abs(row_err))),
           "rows_p95": float(np.percentile(np.abs(row_err), 95)), "rows_max": float(np.abs(row_err).max())}
    k = m.fit.scale  # the fit's own dynamics factors, on both maps
    r_found, ok = residuals(model, t, m.measured, m.valid, m.fit.u_s, k)
    r_true, _ = residuals(model, t, m.measured, m.valid, np.clip(u_true, lo, hi), k)
    out["scale"] = None if k is None else np.round(k, 2).tolist()
    print(json.dumps(out))
    edges = np.arange(nt["motion_start_s"], end + 1e-9, args.step)
    print("window_s        " + " ".join(f"{k:>7}" for k in curves) + "   rows | resid found-true per sensor (g)")
    for a, b in zip(edges[:-1], edges[1:]):
        w = inside & (t >= a) & (t < b)
        if not w.any():
            continue
        wr = rows.copy()
        wr[rows] = (true_dst[rows] >= a) & (true_dst[rows] < b)
        rr = (dst - true_dst)[wr] * 60.0
        d = [np.sqrt(np.mean(r_found[w & ok[:, s], s] ** 2)) - np.sqrt(np.mean(r_true[w & ok[:, s], s] ** 2))
             if (w & ok[:, s]).any() else np.nan for s in range(5)]
        print(f"{a:5.2f}-{b:5.2f}     " + " ".join(f"{np.mean(e[w]):+7.2f}" for e in err.values())
              + f" {np.mean(rr) if len(rr) else np.nan:+7.2f} | " + " ".join(f"{x:+.3f}" for x in d))
    tot = [float(np.sqrt(np.mean(r[inside & ok[:, s], s] ** 2))) for r in (r_found, r_true) for s in range(5)]
    print("residual rms over the motion, found:", np.round(tot[:5], 3), "true:", np.round(tot[5:], 3))
    if args.plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
        for k, e in err.items():
            ax[0].plot(t[inside], e[inside], label=k, lw=1)
        ax[0].plot(true_dst[rows], row_err, "k.", ms=1.5, label="time map rows")
        ax[0].axhline(0, color="0.5", lw=0.5)
        ax[0].set_ylabel("map error, natural frames (+ late)")
        ax[0].legend(fontsize=8, ncol=5)
        ax[0].set_title(label)
        kern = np.ones(15) / 15
        for s in range(5):
            dd = np.convolve(np.where(ok[:, s], r_found[:, s] ** 2 - r_true[:, s] ** 2, 0.0), kern, "same")
            ax[1].plot(t[inside], dd[inside], lw=1, label=f"s{s + 1}")
        ax[1].axhline(0, color="0.5", lw=0.5)
        ax[1].set_ylabel("residual² found − true (g², 0.25 s mean)")
        ax[1].set_xlabel("natural time (s)")
        ax[1].legend(fontsize=8, ncol=5)
        fig.tight_layout()
        fig.savefig(args.plot, dpi=72)
    return 0


if __name__ == "__main__":
    sys.exit(main())
