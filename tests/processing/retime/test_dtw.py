import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from processing.errors import MocapError
from processing.retime.dtw import DtwSettings, align, dtw_in_band, sakoe_band


def reference(x, y, K=2, psi_s=0, psi_e=0):
    """Plain O(n m K) loops over the same step pattern: the mean cost of the best path."""
    n, m = len(x), len(y)
    c = (x[:, None] - y[None, :]) ** 2
    D = np.full((n, m), np.inf)
    for i in range(n):
        for j in range(m):
            if i == 0:
                D[i, j] = 2 * c[i, j] if j <= psi_s else np.inf
                continue
            best = D[i - 1, j - 1] + 2 * c[i, j] if j >= 1 else np.inf
            for k in range(2, K + 1):
                if j - k >= 0:
                    best = min(best, D[i - 1, j - k] + 2 * c[i, j - k + 1] + c[i, j - k + 2:j + 1].sum())
                if j >= 1 and i - k >= 0:
                    best = min(best, D[i - k, j - 1] + 2 * c[i - k + 1, j] + c[i - k + 2:i + 1, j].sum())
            D[i, j] = best
    # a path from (0, 0) to (n-1, j) weighs (n-1) + j + 2
    return min(D[n - 1, j] / (n - 1 + j + 2) for j in range(m - 1 - psi_e, m) if np.isfinite(D[n - 1, j]))


def _band_cost(n, m, K, seed, *args, **kw):
    """dtw_in_band's cost on random curves over the whole band, and the curves; None where no
    path fits the slope limit (or the function says so)."""
    if max(n, m) > K * min(n, m) - 2:
        return None
    rng = np.random.default_rng(seed)
    x, y = rng.normal(size=n), rng.normal(size=m)
    try:
        return dtw_in_band(x, y, np.zeros(n, int), np.full(n, m - 1), K, *args, **kw)[1], x, y
    except MocapError:
        return None


@given(n=st.integers(4, 18), m=st.integers(4, 18), K=st.integers(2, 3), pe=st.integers(0, 3),
       seed=st.integers(0, 10_000))
@settings(max_examples=40, deadline=None)
def test_matches_a_plain_loop_reference(n, m, K, pe, seed):
    got = _band_cost(n, m, K, seed, 0, pe)
    if got is not None:
        assert got[0] == pytest.approx(reference(got[1], got[2], K, 0, pe), rel=1e-9)


def check_path(p, n, m, K):
    d = np.diff(p, axis=0)
    assert np.all(d >= 0) and np.all(d.sum(axis=1) >= 1)
    assert p[0, 0] == 0 and p[-1, 0] == n - 1
    # every row is covered; the slope limit: at most K-1 cells in a row on one row
    assert set(p[:, 0]) == set(range(n))
    run, longest = 0, 0
    for a, b in d:
        run = run + 1 if a == 0 else 0
        longest = max(longest, run)
    assert longest <= K - 1


def test_recovers_a_known_warp():
    t = np.arange(0, 20, 1 / 60)
    rng = np.random.default_rng(3)
    y = np.convolve(rng.normal(size=t.size + 60), np.ones(15) / 15, "same")[30:30 + t.size]
    true = t + 0.8 * np.sin(2 * np.pi * t / 20)  # performance time of each keyed sample
    x = np.interp(true, t, y)
    p, _ = align(x, y, DtwSettings(band=0.1))
    check_path(p, len(x), len(y), 2)
    j = np.array([p[p[:, 0] == i, 1].mean() for i in range(len(x))])
    assert np.median(np.abs(j - true * 60)) < 1.0


def test_coarse_to_fine_agrees_with_one_pass():
    t = np.arange(0, 60, 1 / 60)
    rng = np.random.default_rng(4)
    y = np.convolve(rng.normal(size=t.size + 60), np.ones(15) / 15, "same")[30:30 + t.size]
    x = np.interp(t + 1.5 * np.sin(2 * np.pi * t / 60), t, y)
    one, _ = align(x, y, DtwSettings(band=0.05, coarse_above=10**12))
    two, _ = align(x, y, DtwSettings(band=0.05, coarse_above=1))
    j1 = np.array([one[one[:, 0] == i, 1].mean() for i in range(len(x))])
    j2 = np.array([two[two[:, 0] == i, 1].mean() for i in range(len(x))])
    assert np.percentile(np.abs(j1 - j2), 99) <= 1.0


def test_open_start_skips_a_lead_in():
    rng = np.random.default_rng(5)
    x = np.convolve(rng.normal(size=400), np.ones(9) / 9, "same")
    y = np.r_[np.zeros(25), x, np.zeros(10)]
    p, _ = align(x, y, DtwSettings(open_ends=40))
    assert p[0].tolist() == [0, 25] and p[-1].tolist() == [399, 424]


def test_anchors_are_on_the_path_and_must_increase():
    rng = np.random.default_rng(6)
    x = np.convolve(rng.normal(size=300), np.ones(9) / 9, "same")
    p, _ = align(x, x, anchors=[(100, 110), (200, 190)])
    assert [100, 110] in p.tolist() and [200, 190] in p.tolist()
    with pytest.raises(MocapError, match="anchors must increase on both curves"):
        align(x, x, anchors=[(100, 150), (200, 120)])


def test_engines_agree_on_an_easy_case_and_unknown_engine():
    rng = np.random.default_rng(7)
    y = np.convolve(rng.normal(size=500), np.ones(11) / 11, "same")
    x = np.interp(np.arange(0, 499, 1.5), np.arange(500), y)[:, None]
    a, _ = align(x, y[:, None])
    b, _ = align(x, y[:, None], DtwSettings(engine="dtaidistance"))
    ja = np.array([a[a[:, 0] == i, 1].mean() for i in range(len(x))])
    jb = np.array([b[b[:, 0] == i, 1].mean() for i in range(len(x))])
    assert np.median(np.abs(ja - jb)) <= 1.0
    with pytest.raises(MocapError, match="DTW engine 'fast'"):
        align(x, y, DtwSettings(engine="fast"))


def test_sakoe_band_covers_the_corners():
    lo, hi = sakoe_band(10, 20, 3)
    assert lo[0] == 0 and hi[-1] == 19 and np.all(np.diff(lo) >= 0)


def reference_free_start(x, y, K, psi_s, psi_e):
    """The plain loops again, each cell carrying the start of its best path (first best on
    ties, in the step order diagonal, (1, k), (k, 1)): free starts compared by mean cost."""
    n, m = len(x), len(y)
    c = (x[:, None] - y[None, :]) ** 2
    D = np.full((n, m), np.inf)
    S = np.zeros((n, m), int)
    for j in range(min(psi_s, m - 1) + 1):
        D[0, j], S[0, j] = 2 * c[0, j], j
    for i in range(1, n):
        for j in range(1, m):
            cands = [(D[i - 1, j - 1] + 2 * c[i, j], S[i - 1, j - 1])]
            cands += [(D[i - 1, j - k] + 2 * c[i, j - k + 1] + c[i, j - k + 2:j + 1].sum(), S[i - 1, j - k])
                      for k in range(2, K + 1) if j - k >= 0]
            cands += [(D[i - k, j - 1] + 2 * c[i - k + 1, j] + c[i - k + 2:i + 1, j].sum(), S[i - k, j - 1])
                      for k in range(2, K + 1) if i - k >= 0]
            D[i, j], S[i, j] = min(cands, key=lambda v: v[0])
    ends = [D[n - 1, j] / (n - 1 + j + 2 - S[n - 1, j]) for j in range(m - 1 - psi_e, m) if np.isfinite(D[n - 1, j])]
    return min(ends)


@given(n=st.integers(4, 16), m=st.integers(4, 16), K=st.integers(2, 3), ps=st.integers(1, 4),
       pe=st.integers(0, 3), seed=st.integers(0, 10_000))
@settings(max_examples=40, deadline=None)
def test_free_starts_by_mean_cost_match_a_plain_loop_reference(n, m, K, ps, pe, seed):
    got = _band_cost(n, m, K, seed, ps, pe, normalise=True)
    if got is not None:
        assert got[0] == pytest.approx(reference_free_start(got[1], got[2], K, ps, pe), rel=1e-9)
