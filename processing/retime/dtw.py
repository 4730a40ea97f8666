"""Dynamic time warping with a band and a slope limit (the thesis's §7 future work).

`align(x, y, settings)` returns the warping path between feature sequences
x (n, d) and y (m, d): pairs (i, j), both non-decreasing.

Step pattern: Sakoe and Chiba's symmetric one generalised to a slope limit K.
A cell (i, j) is reached from (i-1, j-1), from (i-1, j-k) through the cells
(i, j-k+1 .. j), or from (i-k, j-1) through (i-k+1 .. i, j), for k = 2..K.
The first cell entered by a step weighs 2 and the others 1, so every complete
path weighs (n-1) + (m-1) + 2 and none is favoured for being short; the local
slope stays within [1/K, K] (a local speed ratio the actor cannot exceed).

Every step starts in an EARLIER row, so a row's cumulative cost depends only on
earlier rows and is one vectorised numpy expression per step kind; only the
band's cells are stored (compactly, row i holding columns lo[i]..hi[i]), so time
and memory are O(n * band). Long inputs are aligned coarse to fine: the full
band on a copy decimated by `coarse_factor`, then a narrow corridor around the
up-sampled coarse path at full rate.

Ends: the first sequence (the keys) is matched whole; with `open_ends` = psi
the path may start anywhere in the first psi samples of the second (the
performance may begin a little before the action) and end in its last psi
(dtaidistance's psi relaxation, on one side); paths are then compared by mean
cost per unit weight.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from ..errors import MocapError

_START = np.int8(0)
_DIAG = np.int8(1)
ENGINES = ("numpy", "dtaidistance")
SINGLE_ABOVE = 4_000_000  # band cells above which costs are stored in float32 (memory)  # codes: 1 diagonal, +k from (i-1, j-k), -k from (i-k, j-1)
_BLOCK_CELLS = 1 << 17  # band cells whose step costs are built at once: vectorised, memory bounded


@dataclass(frozen=True)
class DtwSettings:
    band: float = 0.3  # Sakoe-Chiba half-width as a fraction of the longer sequence
    band_min: int = 30  # ... but at least this many samples
    max_slope: int = 2  # K: the local speed ratio stays within [1/K, K]
    open_ends: int = 0  # psi: free start/end within this many samples of either start/end
    coarse_above: int = 3_000_000  # band cells above which coarse-to-fine is used
    coarse_factor: int = 8  # decimation of the coarse pass
    corridor: int = 16  # half-width (full-rate samples) of the coarse-to-fine corridor
    penalty: float = 0.2  # added to every non-diagonal step: where the features say nothing
    # (both still), the path keeps slope 1, i.e. the keys' own spacing
    engine: str = "numpy"  # "numpy" (this module) or "dtaidistance" (its C code: band, no slope limit)
    neutral_cost: float = 1.0  # local cost of a sample of weight 0 (align's y_weight): about what a
    # matched pair of samples costs, so an untrusted stretch neither attracts nor repels the path


def sakoe_band(n: int, m: int, half_width: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-row column bounds [lo, hi] of a band around the line (0, 0)-(n-1, m-1)."""
    centre = np.arange(n) * ((m - 1) / max(n - 1, 1))
    lo = np.clip(np.floor(centre - half_width), 0, m - 1).astype(np.int64)
    hi = np.clip(np.ceil(centre + half_width), 0, m - 1).astype(np.int64)
    return lo, hi


def dtw_in_band(x: np.ndarray, y: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                max_slope: int = 2, open_start: int = 0, open_end: int = 0,
                normalise: bool = True, penalty: float = 0.0,
                y_weight: np.ndarray | None = None, neutral: float = 1.0) -> tuple[np.ndarray, float]:
    """DTW restricted to columns lo[i]..hi[i] of each row i (both non-decreasing).
    Returns (path (L, 2) int64, mean local cost per unit weight). `normalise`: compare
    free starts by mean cost (tracks each cell's start; off in corridor passes, where
    the start is already known to within the corridor and the weights barely differ).
    `y_weight` (m,) in [0, 1]: how far each sample of y is trusted; the local cost is
    w * |x_i - y_j|^2 + (1 - w) * neutral (a saturated sensor sample says little)."""
    x = np.asarray(x, float).reshape(len(x), -1)
    y = np.asarray(y, float).reshape(len(y), -1)
    y_weight = None if y_weight is None else np.clip(np.asarray(y_weight, float), 0.0, 1.0)
    n, K = len(x), int(max_slope)
    if K < 2:
        raise MocapError("DTW max_slope must be at least 2")
    lo = np.asarray(lo, np.int64)
    hi = np.asarray(hi, np.int64)
    # Row i is stored at [P, P + wd) of a padded row: stored column P + p is j = lo[i] + p,
    # inf outside the row's band. A cell (i - r, j - s) is then the slice starting at
    # P + (lo[i] - lo[i-r]) - s, which lies inside the padded row for r, s <= K.
    wd = int(np.max(hi - lo)) + 1
    P = K
    jump = int(np.max(lo[K:] - lo[:-K])) if n > K else int(lo[-1] - lo[0])
    full = P + wd + max(jump, 0) + K
    dtype = np.float32 if n * full > SINGLE_ABOVE else np.float64
    block = max(1, _BLOCK_CELLS // wd)
    costs = _local_costs(x, y, lo, hi, P, full, dtype, y_weight, neutral, block + K - 1)
    D = _padded(n, full, P, wd, dtype)
    track = normalise and open_start > 0
    steps = np.zeros((n, wd), np.int8)
    S = _Starts(steps, lo, P) if track else None  # i0 + j0 of each cell's start
    origins = [(1, 1)] + [(1, k) for k in range(2, K + 1)] + [(k, 1) for k in range(2, K + 1)]
    codes = np.array([_DIAG] + list(range(2, K + 1)) + [-k for k in range(2, K + 1)], np.int8)
    j0 = lo[0] + np.arange(wd)
    D[0, P:P + wd] = np.where(j0 <= open_start, 2 * costs(0, 1)[0, P:P + wd], np.inf)  # starts: (0, j <= psi)
    # Every step's added local costs and where its origin lies are known before the
    # recursion (_step_costs, a block of rows at once, from the block's local costs and
    # those of the K - 1 rows before it); a row is then one add and one minimum per step
    # kind, and the steps taken are found afterwards for the whole block.
    Df = D.reshape(-1)
    Dwin = sliding_window_view(Df, wd)  # Dwin[o] is Df[o:o + wd]
    tmp = np.empty(wd, dtype)
    A_buf = np.empty((len(origins), block, wd), dtype)
    for b0 in range(1, n, block):
        b1 = min(n, b0 + block)
        c0 = max(0, b0 - (K - 1))
        A, src = _step_costs(costs(c0, b1), c0, lo, b0, b1, origins, P, wd, penalty, A_buf)
        src_l = src.T.tolist()
        for i, a_i, o_i in zip(range(b0, b1), A.transpose(1, 0, 2), src_l):
            best = Df[i * full + P:i * full + P + wd]
            np.add(Dwin[o_i[0]], a_i[0], out=best)
            for q in range(1, len(origins)):
                np.add(Dwin[o_i[q]], a_i[q], out=tmp)
                np.minimum(best, tmp, out=best)
        # the step into each cell, for the block at once: the first kind whose sum (the same
        # as above) is the minimum (what an argmin over the kinds would pick)
        cand = Dwin[src] + A
        best = D[b0:b1, P:P + wd]
        code = np.full(best.shape, codes[-1])
        for q in range(len(origins) - 2, -1, -1):
            code = np.where(cand[q] == best, codes[q], code)
        steps[b0:b1] = code
    return _finish(D, S, steps, lo, hi, n, len(y), int(open_end), P)


def _padded(n: int, full: int, P: int, wd: int, dtype) -> np.ndarray:
    """(n, full) storage for band rows at [P, P + wd); the padding either side inf."""
    out = np.empty((n, full), dtype)
    out[:, :P] = np.inf
    out[:, P + wd:] = np.inf
    return out


class _Starts:
    """S[i, k]: i0 + j0 of the start of the best path into row i's stored column k (every
    path starts in row 0, so j0), read back along the steps taken when asked: the same
    number a start carried along each choice would hold, without a start per band cell
    (the coarse pass's 12 million) to write as the rows are filled. Paths merge, so the
    cells already read back are remembered."""

    def __init__(self, steps: np.ndarray, lo: np.ndarray, P: int):
        self.steps, self.lo, self.P = steps, lo, P
        self.known: dict[tuple[int, int], int] = {}

    def __getitem__(self, cell: tuple[int, int]) -> np.int32:
        i, j = int(cell[0]), int(self.lo[cell[0]]) + int(cell[1]) - self.P
        seen = []
        while i > 0 and (i, j) not in self.known:
            if not 0 <= j - self.lo[i] < self.steps.shape[1]:
                j = 0  # walked out of the band: a cell no path reaches (its cost is inf)
                break
            seen.append((i, j))
            c = int(self.steps[i, j - self.lo[i]])
            i, j = (i - 1, j - c) if c > 0 else (i + c, j - 1)
        start = self.known.get((i, j), j)
        for ij in seen:
            self.known[ij] = start
        return np.int32(start)  # the stored start's type: the callers' arithmetic unchanged


def _local_costs(x, y, lo, hi, P, full, dtype, y_weight, neutral, rows_max):
    """costs(r0, r1): rows r0..r1-1 (at most rows_max) of the padded local cost array,
    (r1 - r0, full): the cost of (i, j) at stored column P + j - lo[i], inf outside the band.
    One buffer serves every call (fresh memory per block costs page faults): each result is
    valid until the next call."""
    wd = int(np.max(hi - lo)) + 1
    buf = _padded(rows_max, full, P, wd, dtype)

    def windows(v):  # windows(v)[j] is v[j:j + wd]; a band row may run past the end (masked)
        return sliding_window_view(np.concatenate([v, np.repeat(v[-1:], wd)]), wd)

    ywin = [windows(col) for col in y.astype(dtype).T]  # in the storage's precision: half the
    xs = x.astype(dtype)  # memory traffic for a large band
    wwin = None if y_weight is None else windows(y_weight.astype(dtype))
    p = np.arange(wd)

    def costs(r0: int, r1: int) -> np.ndarray:
        r = slice(r0, r1)
        out = buf[:r1 - r0]
        c = out[:, P:P + wd]
        for k, yk in enumerate(ywin):
            d = yk[lo[r]]
            d -= xs[r, k, None]
            d *= d
            if k:
                c += d
            else:
                c[...] = d
        if wwin is not None:
            wj = wwin[lo[r]]
            c *= wj
            c += (1.0 - wj) * neutral
        narrow = p > (hi[r] - lo[r])[:, None]
        if narrow.any():
            c[narrow] = np.inf
        return out

    return costs


def _step_costs(C, c0, lo, b0, b1, origins, P, wd, penalty, A_buf) -> tuple[np.ndarray, np.ndarray]:
    """From C, the padded local costs of rows c0..b1-1 (c0 <= b0 - (K - 1) or 0):
    for rows b0..b1-1 (b0 >= 1) and each step kind (r, s) of `origins`: (ncand, rows, wd) the
    local costs the step adds into each stored cell (the first cell it enters counts twice; inf
    outside the row's band and where the origin would lie before row 0), and (ncand, rows) the
    flat index, in the padded cumulative array, of the origin of the row's stored column 0.
    The costs are written into A_buf (a view of it is returned)."""
    full = C.shape[1]
    rows = np.arange(b0, b1)
    Cwin = sliding_window_view(C.reshape(-1), wd)

    def on_row(t):  # C[i - t, j] at row i's stored columns
        it = np.maximum(rows - t, 0)
        return Cwin[(it - c0) * full + P + lo[rows] - lo[it]]

    A = A_buf[:, :rows.size]
    src = np.zeros((len(origins), rows.size), np.int64)
    for q, (r, s) in enumerate(origins):
        ok = rows >= r
        prev = np.maximum(rows - r, 0)
        src[q] = np.where(ok, prev * full + P + lo[rows] - lo[prev] - s, 0)
        a = A[q]
        if r == 1:  # (i-1, j-s) -> (i, j-s+1) [x2] -> (i, j-s+2 .. j)
            np.multiply(C[b0 - c0:, P - s + 1:P - s + 1 + wd], 2, out=a)
            for t in range(s - 2, -1, -1):
                a += C[b0 - c0:, P - t:P - t + wd]
        else:  # (i-r, j-1) -> (i-r+1, j) [x2] -> (i-r+2 .. i, j)
            np.multiply(on_row(r - 1), 2, out=a)
            a += C[b0 - c0:, P:P + wd]
            for t in range(1, r - 1):
                a += on_row(t)
        if q and penalty:
            a += penalty
        # every kind's sum includes the cell's own cost, inf outside the band: only origins
        # before row 0 are masked
        a[~ok] = np.inf
    return A, src


def _finish(D, S, steps, lo, hi, n, m, psi, P):
    ends = [(n - 1, jj) for jj in range(max(lo[n - 1], m - 1 - psi), hi[n - 1] + 1)]
    scored = []
    for i, jj in ends:
        k = P + jj - lo[i]
        weight = i + jj + 2 - (S[i, k] if S is not None else 0)
        if np.isfinite(D[i, k]):
            scored.append((D[i, k] / weight, i, jj))
    if not scored:
        raise MocapError("DTW found no path inside the band: widen --band or raise --max-slope")
    mean_cost, i, jj = min(scored)
    path = [(i, jj)]
    while True:
        code = int(steps[i, jj - lo[i]])
        if code == 0:
            break
        if code == 1:
            i, jj = i - 1, jj - 1
            path.append((i, jj))
        elif code > 0:
            for _ in range(code - 1):
                jj -= 1
                path.append((i, jj))
            i, jj = i - 1, jj - 1
            path.append((i, jj))
        else:
            for _ in range(-code - 1):
                i -= 1
                path.append((i, jj))
            i, jj = i - 1, jj - 1
            path.append((i, jj))
    return np.array(path[::-1], np.int64), float(mean_cost)


def decimate_features(x: np.ndarray, factor: int) -> np.ndarray:
    """Block means of `factor` samples (the last partial block kept)."""
    n = len(x)
    blocks = -(-n // factor)
    padded = np.concatenate([x, np.repeat(x[-1:], blocks * factor - n, axis=0)])
    return padded.reshape(blocks, factor, -1).mean(axis=1)


def corridor_from_path(path: np.ndarray, factor: int, n: int, m: int, radius: int) -> tuple[np.ndarray, np.ndarray]:
    """Full-rate band bounds covering a coarse path (in decimated cells) widened by `radius`."""
    ci = path[:, 0]
    jlo = np.full(ci.max() + 1, np.iinfo(np.int64).max)
    jhi = np.full(ci.max() + 1, -1)
    np.minimum.at(jlo, ci, path[:, 1])
    np.maximum.at(jhi, ci, path[:, 1])
    rows = np.arange(n) // factor
    rows = np.minimum(rows, ci.max())
    lo = jlo[rows] * factor - radius
    hi = jhi[rows] * factor + factor - 1 + radius
    lo = np.minimum.accumulate(np.clip(lo, 0, m - 1)[::-1])[::-1]  # keep non-decreasing
    hi = np.maximum.accumulate(np.clip(hi, 0, m - 1))
    return lo.astype(np.int64), hi.astype(np.int64)


def align(x: np.ndarray, y: np.ndarray, settings: DtwSettings = DtwSettings(),
          anchors: list[tuple[int, int]] | None = None,
          y_weight: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """Warping path between x (n, d) and y (m, d). `anchors`: (i, j) pairs the path must
    pass through (e.g. user-confirmed peak pairs); segments between them are aligned
    separately with closed ends there. `y_weight` (m,): trust in each sample of y
    (dtw_in_band; the dtaidistance engine ignores it). Returns (path, mean cost per unit weight)."""
    x = np.asarray(x, float).reshape(len(x), -1)
    y = np.asarray(y, float).reshape(len(y), -1)
    if len(x) < 2 or len(y) < 2:
        raise MocapError("DTW needs at least two samples on each side")
    if settings.engine not in ENGINES:
        raise MocapError(f"DTW engine {settings.engine!r}: expected one of {', '.join(ENGINES)}")
    if y_weight is not None and len(y_weight) != len(y):
        raise MocapError(f"DTW y_weight has {len(y_weight)} samples for {len(y)}")
    if anchors:
        return _align_anchored(x, y, settings, sorted(anchors), y_weight)
    return _align(x, y, settings, y_weight=y_weight)


def align_dtaidistance(x: np.ndarray, y: np.ndarray, half_width: int, open_start: int, open_end: int):
    """dtaidistance's C warping path with a Sakoe-Chiba window and psi relaxation on y's
    ends. It has no slope limit (its steps are the plain (1,0), (0,1), (1,1))."""
    from dtaidistance import dtw, dtw_ndim
    x = np.ascontiguousarray(x, float)
    y = np.ascontiguousarray(y, float)
    # psi as (x start, x end, y start, y end). dtaidistance 2.3's C path tracer returns a
    # one-cell path when psi meets a window, so the end is chosen here from its C-built
    # cumulative matrix and traced back with its best_path.
    _, mat = dtw_ndim.warping_paths_fast(x, y, window=int(half_width), psi=(0, 0, int(open_start), int(open_end)))
    n, m = len(x), len(y)
    last = mat[n, max(1, m - int(open_end)):m + 1]
    ok = np.isfinite(last) & (last >= 0)
    if not ok.any():
        raise MocapError("DTW found no path inside the band: widen --band")
    col = max(1, m - int(open_end)) + int(np.flatnonzero(ok)[np.argmin(last[ok])])
    path = dtw.best_path(mat, row=n, col=col)
    p = np.asarray(path, np.int64)
    return p, float(np.mean(np.sum((x[p[:, 0]] - y[p[:, 1]]) ** 2, axis=1)))


def half_width(settings: DtwSettings, n: int, m: int) -> int:
    """The Sakoe-Chiba band's half width for n x m samples."""
    return max(settings.band_min, int(np.ceil(settings.band * max(n, m))), abs(n - m) + 2)


def goes_coarse(settings: DtwSettings, n: int, m: int) -> bool:
    """Whether align() works coarse to fine on n x m samples (the full band is too large)."""
    return n * (2 * half_width(settings, n, m) + 1) > settings.coarse_above and min(n, m) >= 8 * settings.coarse_factor


def with_free_ends(lo: np.ndarray, hi: np.ndarray, m: int, open_start: int, open_end: int):
    """A corridor (lo, hi per row) widened so that the free starts and ends stay reachable,
    and kept monotone."""
    lo, hi = lo.copy(), hi.copy()
    lo[0], hi[0] = 0, max(hi[0], open_start)
    lo[-1] = min(lo[-1], m - 1 - open_end)
    return np.minimum.accumulate(lo[::-1])[::-1], np.maximum.accumulate(hi)


def _align(x, y, settings: DtwSettings, open_start: int | None = None, open_end: int | None = None,
           y_weight: np.ndarray | None = None):
    open_start = settings.open_ends if open_start is None else open_start
    open_end = settings.open_ends if open_end is None else open_end
    n, m = len(x), len(y)
    half = half_width(settings, n, m)
    if settings.engine == "dtaidistance":
        return align_dtaidistance(x, y, half, open_start, open_end)
    if not goes_coarse(settings, n, m):
        lo, hi = sakoe_band(n, m, half)
        return dtw_in_band(x, y, lo, hi, settings.max_slope, open_start, open_end, penalty=settings.penalty,
                           y_weight=y_weight, neutral=settings.neutral_cost)
    f = settings.coarse_factor
    xc, yc = decimate_features(x, f), decimate_features(y, f)
    # One coarse level only: decimating further would average away the rhythm of steps
    # (about 1 Hz), so a large coarse band is stored in single precision instead.
    coarse = DtwSettings(band=settings.band, band_min=max(2, settings.band_min // f),
                         max_slope=settings.max_slope, coarse_above=np.iinfo(np.int64).max,
                         penalty=settings.penalty, neutral_cost=settings.neutral_cost)
    wc = None if y_weight is None else decimate_features(np.asarray(y_weight, float)[:, None], f)[:, 0]
    cpath, _ = _align(xc, yc, coarse, -(-open_start // f), -(-open_end // f), wc)
    lo, hi = with_free_ends(*corridor_from_path(cpath, f, n, m, settings.corridor), m, open_start, open_end)
    return dtw_in_band(x, y, lo, hi, settings.max_slope, open_start, open_end, normalise=False,
                       penalty=settings.penalty, y_weight=y_weight, neutral=settings.neutral_cost)


def _align_anchored(x, y, settings, anchors, y_weight=None):
    n, m = len(x), len(y)
    cuts = [(0, 0)] + [(int(i), int(j)) for i, j in anchors] + [(n - 1, m - 1)]
    for (i0, j0), (i1, j1) in zip(cuts, cuts[1:]):
        if i1 < i0 or j1 < j0:
            raise MocapError(f"DTW anchors must increase on both curves: ({i0}, {j0}) then ({i1}, {j1})")
    parts, total, weight = [], 0.0, 0
    for k, ((i0, j0), (i1, j1)) in enumerate(zip(cuts, cuts[1:])):
        first, last = k == 0, k == len(cuts) - 2
        if i1 - i0 < 1 or j1 - j0 < 1:
            p = np.array([(i, j) for i, j in zip(np.linspace(i0, i1, max(i1 - i0, j1 - j0) + 1).round(),
                                                  np.linspace(j0, j1, max(i1 - i0, j1 - j0) + 1).round())],
                         np.int64)
            cost = 0.0
        else:
            p, cost = _align(x[i0:i1 + 1], y[j0:j1 + 1], settings,
                             settings.open_ends if first else 0, settings.open_ends if last else 0,
                             None if y_weight is None else y_weight[j0:j1 + 1])
            p = p + (i0, j0)
        parts.append(p if not parts else p[1:])
        w = (i1 - i0) + (j1 - j0) + 2
        total, weight = total + cost * w, weight + w
    return np.concatenate(parts), total / weight
