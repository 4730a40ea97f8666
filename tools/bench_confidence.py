"""Does a directions file's confidence track its error? Per sensor, over the take's motion:
the Spearman rank correlation between 1 - sK_conf and the frame's |elevation error| against
the truth (matched as ../shared/tools/score_orient.py matches), the median confidence and
the elevation rms. Prints a Markdown table (docs/ORIENTATION.md, "Confidence").

    .venv/bin/python tools/bench_confidence.py TRUTH.json DIRECTIONS.csv [TRUTH2.json DIRS2.csv ...]
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tools"))
sys.path.insert(0, str(ROOT / "../shared/tools"))

from bench_dynamic import _frame_errors  # noqa: E402
from processing.directions import read_directions  # noqa: E402


def rows(truth_json, dirs_csv):
    d = read_directions(dirs_csv)
    t, e = _frame_errors(truth_json, d)
    conf = d.confidence()[np.isin(d.time_s, t)]
    for k in range(e.shape[1]):
        ok = np.isfinite(e[:, k]) & np.isfinite(conf[:, k])
        rho = spearmanr(1 - conf[ok, k], np.abs(e[ok, k]))[0]
        yield k + 1, rho, np.median(conf[ok, k]), np.sqrt(np.mean(e[ok, k] ** 2)), int(ok.sum())


def main(argv=None):
    args = sys.argv[1:] if argv is None else argv
    print("| directions | sensor | rank corr. (1 - conf, abs. error) | median conf | elev rms deg | frames |")
    print("|---|---|---|---|---|---|")
    for tj, dc in zip(args[::2], args[1::2]):
        for k, rho, med, rms, n in rows(tj, dc):
            print(f"| {dc} | s{k} | {rho:.2f} | {med:.3f} | {rms:.2f} | {n} |")


if __name__ == "__main__":
    main()
