#!/usr/bin/env python3
"""How well the slow take's prediction (processing/retime/predict.py) explains the natural
take's readings on the TRUE time map, per sensor (docs/BENCHMARKS.md, "The shin's
prediction on a walk").

    tools/diag_prediction.py [--work DIR] [--match TEXT,TEXT]

For each two-pass bench pair (tools/bench_twopass.py's shared, kinds and walk-seeds pairs,
rendered there once, in the same --work folder) whose label contains one TEXT (default: the walks): the correlation
of the predicted dynamics (prediction minus the slow readings at u) with the measured ones
(natural readings minus the same), and the residual rms per sensor after the acceleration
common to all sensors along gravity is taken out (as the refinement does, refine.py
`common="vertical"`), in g. The map is the truth's (bench_twopass.true_u), its pace by
finite differences; the first and last 0.2 s of the slow span are left out.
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

EDGE_S = 0.2  # slow-span ends left out (the end trust and the held pose act there)


def on_true_map(slow_dir, nat_dir, slow_truth, nat_truth) -> dict:
    from bench_twopass import true_u
    from processing.retime import take_signals

    slow, nat = take_signals.load(slow_dir), take_signals.load(nat_dir)
    st, nt = (json.loads(Path(p).read_text()) for p in (slow_truth, nat_truth))
    model = take_signals.slow_side(slow, take_signals.overall_pace(slow, nat))
    t, y, valid = take_signals.natural_side(nat)
    u = true_u(st, nt, t)
    lo, hi = model.span
    keep = (u > lo + EDGE_S) & (u < hi - EDGE_S) & (t >= nt["motion_start_s"]) & (t <= nt.get("motion_end_s", t[-1]))
    udot = np.gradient(u, t)
    at = model.sample(u)
    pred = at.predict(udot, np.gradient(udot, t))
    ok = keep[:, None] & valid.all(axis=2)  # (m, 5)
    e = (pred - y) * ok[..., None]
    g = at.rt[..., 2]  # gravity's direction in each limb frame
    common = np.einsum("msi,msi->m", g, e) / np.maximum(ok.sum(axis=1), 1)
    e = (e - common[:, None, None] * g) * ok[..., None]
    corr, resid = [], []
    for s in range(y.shape[1]):
        k = ok[:, s]
        corr.append(round(float(np.corrcoef((pred - at.f)[k, s].ravel(), (y - at.f)[k, s].ravel())[0, 1]), 2))
        resid.append(round(float(np.sqrt(np.mean(e[k, s] ** 2))), 2))
    return {"corr": corr, "residual_g": resid}


def main(argv=None):
    from bench_twopass import kind_cases, shared_cases, walk_seed_cases

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--work", default="/tmp/bench_twopass")
    ap.add_argument("--match", default="walk,kind cmu", help="only the pairs whose label contains one of these")
    args = ap.parse_args(argv)
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    for gen in (shared_cases(work), kind_cases(work, False), walk_seed_cases(work)):
        for label, *paths in gen:
            if any(m in label for m in args.match.split(",")):
                print(json.dumps({"case": label, **on_true_map(*paths)}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
