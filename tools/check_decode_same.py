"""Do two trees decode the shared recordings and takes the same? (issue 14, point 12)

    # reference outputs from another tree (run with that tree's interpreter)
    /work/main/.venv/bin/python tools/check_decode_same.py dump /work/main /tmp/ref
    .venv/bin/python tools/check_decode_same.py dump . /tmp/new
    .venv/bin/python tools/check_decode_same.py compare /tmp/ref /tmp/new

Extra WAV paths after the output directory are decoded as well (e.g. the
benchmark's loop, tools/bench_decode.py).

`dump` decodes every WAV under ../shared/data/{recordings,takes} with the tree's
`decode_files` (what `mocap decode` runs) and writes each capture as .npz and
as CSV. `compare` reports, per file, whether every frame field is identical,
the largest value difference (full scale, and in g: divided by the file's raw
1 g level, the median triplet magnitude), and the scores of
../shared/tools/score_decode.py for both where a truth CSV exists.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
SCORE = DATA.parent / "tools" / "score_decode.py"
FIELDS = ("seq", "time_s", "values", "locked", "clipped", "suspect", "polarity_uncertain")


def wavs():
    return sorted((DATA / "recordings").glob("*.wav")) + sorted((DATA / "takes").glob("*.wav"))


def dump(tree: str, out: str, extra=()) -> None:
    sys.path.insert(0, str(Path(tree).resolve()))
    from processing.capture import write_capture
    from processing.decode import decode_files
    Path(out).mkdir(parents=True, exist_ok=True)
    for w in wavs() + [Path(e) for e in extra]:
        frames, _, meta = decode_files([w])
        np.savez(Path(out) / (w.stem + ".npz"), **{f: getattr(frames, f) for f in FIELDS})
        write_capture(Path(out) / (w.stem + ".csv"), frames, meta)
        print(w.stem, len(frames), file=sys.stderr)


def score(csv: Path, truth: Path) -> dict:
    r = subprocess.run([sys.executable, str(SCORE), str(csv), str(truth)], capture_output=True, text=True)
    return json.loads(r.stdout) if r.returncode == 0 else {"error": r.stderr.strip()[-200:]}


def compare(ref: str, new: str) -> int:
    worst_g, bad = 0.0, []
    for w in sorted(Path(ref).glob("*.npz")):
        a, b = np.load(Path(ref) / (w.stem + ".npz")), np.load(Path(new) / (w.stem + ".npz"))
        same = {f: a[f].shape == b[f].shape and np.array_equal(a[f], b[f], equal_nan=a[f].dtype.kind == "f")
                for f in FIELDS}
        line = f"{w.stem}: {len(a['seq'])} frames"
        if not all(same[f] for f in FIELDS if f != "values"):
            bad.append(w.stem)
            line += "; DIFFERENT " + ",".join(f for f in FIELDS if not same[f])
        elif a["values"].shape == b["values"].shape:
            d = np.abs(a["values"] - b["values"])
            g = float(np.median(np.linalg.norm(a["values"].reshape(len(a["values"]), 5, 3), axis=2)))
            dmax = float(np.nanmax(d)) if d.size else 0.0
            worst_g = max(worst_g, dmax / g)
            line += ("; identical" if same["values"] else
                     f"; values differ by at most {dmax:.3g} FS = {dmax / g:.3g} g (1 g = {g:.3g} FS)")
        truth = DATA / "recordings" / (w.stem + ".truth.csv")
        if truth.exists():
            sa, sb = score(Path(ref) / (w.stem + ".csv"), truth), score(Path(new) / (w.stem + ".csv"), truth)
            line += "; scores " + ("unchanged" if sa == sb else f"CHANGED {sa} -> {sb}")
            if sa != sb:
                bad.append(w.stem)
        print(line)
    print(f"largest value difference {worst_g:.3g} g; {'all same' if not bad else 'differ: ' + ', '.join(bad)}")
    return 1 if bad or worst_g >= 1e-9 else 0


if __name__ == "__main__":
    cmd = sys.argv[1] if len(sys.argv) > 1 else ""
    if cmd == "dump" and len(sys.argv) >= 4:
        dump(sys.argv[2], sys.argv[3], sys.argv[4:])
    elif cmd == "compare" and len(sys.argv) == 4:
        sys.exit(compare(sys.argv[2], sys.argv[3]))
    else:
        sys.exit(__doc__)
