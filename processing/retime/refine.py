"""Sub-frame refinement of a time map: a smooth monotone map u(t) (natural time t to slow
time u) fitted by robust least squares on predicted against measured readings.

u is a cubic B-spline in t whose coefficients never decrease (then neither does u): a
pause in the natural take is a run of equal coefficients. The readings predicted at
(u, u̇, ü) (predict.py) depend on the coefficients only through the spline's value and
its two derivatives, so a coefficient reaches only the few seconds its basis function
covers (widened by the residual's low-pass): the Jacobian is banded in time and so are
the normal equations. The fit is Gauss-Newton with Levenberg's damping on those banded
equations (`scipy.linalg.solveh_banded`), the robust loss by reweighting, the
monotonicity by clamping increments that would turn negative (an active set) and
projecting the coefficients onto the non-decreasing ones (isotonic regression). Time
and memory are linear in the take's length.

The banded normal matrix is built from a handful of products of the Jacobian with sums
of coefficients far enough apart that their rows never overlap (Curtis, Powell and
Reid's compression): each product is one vectorised pass over the take.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.interpolate import BSpline
from scipy.linalg import solve, solveh_banded
from scipy.ndimage import gaussian_filter1d
from scipy.optimize import isotonic_regression

from .predict import SlowModel

DEGREE = 3
SCALE_RANGE = (0.0, 2.0)  # per-sensor dynamics factor: the sensor sits somewhere between joint and twice as far
FILTER_TRUNCATE = 4.0  # gaussian_filter1d's default: the low-pass reaches 4 sigma
DAMPING0 = 1e-3  # Levenberg's first damping, relative to the normal matrix's diagonal
DAMPING_UP, DAMPING_DOWN = 4.0, 3.0  # on a rejected / accepted step
CLAMP_WEIGHT = 1e6  # an increment clamped at zero (relative to the mean diagonal): a hard tie
RIDGE = 1e-9  # relative: a coefficient no reading reaches still has a defined step
STOP_STEP_S = 1e-5  # the fit has converged when the map moved less than this (slow seconds) anywhere


@dataclass(frozen=True)
class RefineSettings:
    knot_s: float = 0.15  # knot spacing in natural time: local tempo changes faster than this are not followed
    smooth: float = 0.02  # weight of the increments' second difference (tempo changes where the readings say nothing)
    loss: str = "soft_l1"  # unmodelled dynamics (the pelvis, impacts) are outliers, not signal ("linear": none)
    f_scale_g: float = 0.15  # residual where the loss turns from quadratic to linear (0.08: p95 less stable, measured)
    max_iter: int = 40  # Gauss-Newton steps (accepted or not)
    tol: float = 1e-4  # ... or when a step lowers the cost by less than this share
    fit_dynamic_scale: bool = True  # a factor per sensor on its predicted dynamics, fitted too
    common: str = "vertical"  # take out the acceleration common to all sensors: none, vertical, full
    lowpass_s: float = 0.0  # Gaussian sigma on both readings: impacts and the unmodelled pelvis are fast


@dataclass(frozen=True)
class Fit:
    t_s: np.ndarray  # (m,) natural grid
    u_s: np.ndarray  # (m,) slow time at each
    udot: np.ndarray
    predicted: np.ndarray  # (m, 5, 3)
    rms_g: float  # rms residual over valid readings
    r2: float  # 1 - residual / measured variance (valid readings)
    scale: np.ndarray | None = None  # the per-sensor dynamics factors fitted (None: not fitted, all 1)


class _Spline:
    def __init__(self, t: np.ndarray, knot_s: float, corners_s=()):
        t0, t1 = float(t[0]), float(t[-1])
        k = max(2, int(np.ceil((t1 - t0) / knot_s)))
        inner = np.linspace(t0, t1, k + 1)
        # a corner (the pace jumps: a motion leaving or reaching rest) is a knot of multiplicity
        # DEGREE, where the map stays continuous but its slope may jump; knots nearer than half
        # a spacing give way to it, and none comes within a spacing of the ends
        b = np.unique([x for x in corners_s if t0 + knot_s < x < t1 - knot_s])
        if len(b):
            near = np.min(np.abs(inner[:, None] - b[None, :]), axis=1) < knot_s / 2
            near[[0, -1]] = False
            inner = np.sort(np.r_[inner[~near], np.repeat(b, DEGREE)])
        self.knots = np.r_[[t0] * DEGREE, inner, [t1] * DEGREE]
        self.n = len(self.knots) - DEGREE - 1
        # the coefficient that is the map's value at each corner (knots[j + 1..j + DEGREE] = corner)
        self.corner = [int(np.searchsorted(self.knots, x, "left")) - 1 for x in b]
        x = np.clip(t, t0, t1)
        # design matrices of the value and two derivatives (a few non-zeros per row)
        self.B = [BSpline.design_matrix(x, self.knots, DEGREE).tocsr()]
        self.B += [_derivative_design(x, self.knots, d, self.n) for d in (1, 2)]

    def coefs(self, theta):
        """Coefficients from a first one and increments (non-negative increments: non-decreasing)."""
        return theta[0] + np.r_[0.0, np.cumsum(theta[1:])]

    def support(self) -> tuple[np.ndarray, np.ndarray]:
        """Each coefficient's first and last sample (value or derivatives non-zero)."""
        s = (abs(self.B[0]) + abs(self.B[1]) + abs(self.B[2])).tocsc()
        s.eliminate_zeros()
        s.sort_indices()
        have = np.diff(s.indptr) > 0
        first = np.where(have, s.indices[np.minimum(s.indptr[:-1], s.nnz - 1)], 0)
        last = np.where(have, s.indices[np.maximum(s.indptr[1:] - 1, 0)], -1)
        return first, last


def _derivative_design(x, knots, d, n):
    """Sparse design matrix of the d-th derivative, from B-spline recursion on lower degree."""
    # derivative of sum c_i B_{i,p} = sum (c_i - c_{i-1}) p/(t_{i+p}-t_i) B_{i,p-1}; apply d times.
    p = DEGREE
    D = sparse.identity(n, format="csr")
    kn = knots
    for q in range(d):
        deg = p - q
        m = D.shape[0]
        span = kn[deg + 1:deg + m] - kn[1:m]  # t_{i+deg} - t_i for i = 1..m-1
        with np.errstate(divide="ignore", invalid="ignore"):
            fac = np.where(span > 0, deg / span, 0.0)
        diff = sparse.diags([-np.ones(m - 1), np.ones(m - 1)], [0, 1], shape=(m - 1, m))
        D = sparse.diags(fac) @ diff @ D
        kn = kn[1:-1]
    return (BSpline.design_matrix(x, kn, p - d).tocsr() @ D).tocsr()


class _Groups:
    """Coefficients j = q (mod L) touch disjoint samples, so one product of the Jacobian with
    their sum gives each one's column; `owner[k, q]` is the coefficient of group q sample k
    belongs to (-1: none)."""

    def __init__(self, sp: _Spline, m: int, reach: int):
        first, last = sp.support()
        first, last = first - reach, last + reach
        n = sp.n
        # smallest L with coefficient j's samples ending before coefficient j + L's begin
        L = 1
        while L < n and np.any(last[:-L] >= first[L:]):
            L += 1
        self.L, self.n = L, n
        k = np.arange(m)
        self.owner = np.full((m, L), -1, np.int64)
        self.indicator = np.zeros((L, n))
        for q in range(L):
            cols = np.arange(q, n, L)
            self.indicator[q, cols] = 1.0
            i = np.searchsorted(first[cols], k, side="right") - 1
            ok = (i >= 0) & (k <= last[cols[np.maximum(i, 0)]])
            self.owner[ok, q] = cols[i[ok]]
        self.bw = L - 1  # the normal matrix's upper bandwidth
        self.column = np.where(self.owner >= 0, self.owner, n)
        self._pairs = {}

    def pairs(self, bw: int) -> dict:
        """(q, q2) -> each sample's index into the flattened upper band (bw + 1, n) of the
        normal matrix for the product of groups q and q2 there; (bw + 1) * n: none."""
        if bw not in self._pairs:
            out = {}
            for q in range(self.L):
                for q2 in range(q, self.L):
                    i, j = self.owner[:, q], self.owner[:, q2]
                    both = (i >= 0) & (j >= 0)
                    lo, hi = np.minimum(i, j), np.maximum(i, j)
                    out[(q, q2)] = np.where(both, (bw + lo - hi) * self.n + hi, (bw + 1) * self.n)
            self._pairs[bw] = out
        return self._pairs[bw]


def _smooth_penalty(n: int, lam: float, rows: np.ndarray) -> np.ndarray:
    """lam² D3ᵀD3 over the increments' second differences `rows` (a mask, n - 3) keeps."""
    D3 = sparse.diags(rows.astype(float)) @ sparse.diags([-1.0, 3.0, -3.0, 1.0], [0, 1, 2, 3], shape=(max(n - 3, 0), n))
    return (lam ** 2) * (D3.T @ D3).toarray() if n < 8 else (lam ** 2) * (D3.T @ D3)


def _smoothed_rows(sp: _Spline) -> np.ndarray:
    """(n - 3,) the increments' second differences the penalty keeps: all but those across a
    corner (the increments on either side of its coefficient j: rows j - 2 and j - 1)."""
    rows = np.ones(max(sp.n - 3, 0), bool)
    for j in sp.corner:
        rows[max(j - 2, 0):max(j, 0)] = False
    return rows


def _to_banded(A, bw: int, n: int) -> np.ndarray:
    """A symmetric sparse (or dense) matrix's upper band in solveh_banded's layout."""
    A = sparse.csr_matrix(A)
    ab = np.zeros((bw + 1, n))
    for o in range(min(bw, n - 1) + 1):
        ab[bw - o, o:] = A.diagonal(o)
    return ab


def refine(model: SlowModel, t_s: np.ndarray, y_g: np.ndarray, valid: np.ndarray, u_init: np.ndarray,
           settings: RefineSettings = RefineSettings(), corners_s=()) -> Fit:
    """u(t) on the natural grid t_s (m,), from a first guess u_init (m,), fitted to the
    measured readings y_g (m, 5, 3) where `valid`; at `corners_s` (natural times) the map's
    pace may jump (the natural take leaving an idle)."""
    sp = _Spline(t_s, settings.knot_s, corners_s)
    smoothed = _smoothed_rows(sp)
    B0, B1, B2 = sp.B
    nk = sp.n
    m = len(t_s)
    ns = y_g.shape[1]
    w = valid.reshape(m, -1).astype(float)
    y = y_g.reshape(m, -1)
    ch = y.shape[1]
    sigma = settings.lowpass_s * model.rate_hz
    reach = int(FILTER_TRUNCATE * sigma + 0.5) if sigma > 0 else 0
    groups = _Groups(sp, m, reach)
    bw = max(groups.bw, 3)
    smooth_ab = _to_banded(_smooth_penalty(nk, settings.smooth, smoothed), bw, nk)
    scales = settings.fit_dynamic_scale
    ws = valid.all(axis=2).astype(float)  # (m, 5) sensors with all three axes
    nvalid = np.maximum(ws.sum(1), 1.0)[:, None, None]
    f2 = settings.f_scale_g ** 2

    def frame(rt):
        """What common_out needs of R(u)ᵀ (linear in it): gravity's direction in each limb
        frame for 'vertical', the whole rotation for 'full'."""
        return np.ascontiguousarray(rt[..., 2]) if settings.common == "vertical" else rt

    def common_out(e, fr):
        """e minus the acceleration common to all sensors (the body's, which a skeleton with
        a fixed root lacks): 'vertical' along gravity only (heading-free), 'full' in 3-D;
        `fr`: frame(R(u)ᵀ)."""
        if settings.common == "none":
            return e
        e3 = e.reshape(m, -1, 3) * ws[:, :, None]
        if settings.common == "vertical":
            g = fr
            a = np.einsum("msi,msi->m", g, e3)[:, None, None] / nvalid
            out = e3 - a * g
        else:
            a = np.einsum("msij,msi->mj", fr, e3)[:, None, :] / nvalid  # mean of R e (fr is Rᵀ): world frame
            out = e3 - np.einsum("msij,mj->msi", fr, a[:, 0])
        return (out * ws[:, :, None]).reshape(m, -1)

    def band(e, fr):  # (m, ch) -> low-passed, invalid readings left out (linear in e)
        e = e * w
        if sigma > 0:
            e = gaussian_filter1d(e, sigma, axis=0, mode="constant", truncate=FILTER_TRUNCATE)
        return common_out(e * w, fr)

    def curves(c):
        return B0 @ c, B1 @ c, B2 @ c

    def weights(r):
        if settings.loss == "linear":
            return np.ones_like(r)
        return 1.0 / np.sqrt(1.0 + r * r / f2)  # soft_l1: rho'(z), z = (r / f)²

    def data_cost(r):
        if settings.loss == "linear":
            return 0.5 * float(np.sum(r * r))
        return f2 * float(np.sum(np.sqrt(1.0 + r * r / f2) - 1.0))

    def smooth_cost(c):
        d3 = np.diff(c, 3) * smoothed
        return 0.5 * settings.smooth ** 2 * float(d3 @ d3)

    def state(c, k):
        """The map, the model sampled on it, the residual before and after the common
        acceleration is taken out, and the cost."""
        u, ud, udd = curves(c)
        at = model.sample(u)
        e = (at.predict(ud, udd, k).reshape(m, -1) - y) * w
        if sigma > 0:
            e = gaussian_filter1d(e, sigma, axis=0, mode="constant", truncate=FILTER_TRUNCATE)
        e *= w
        r = common_out(e, frame(at.rt))
        return u, ud, udd, at, e, r, data_cost(r) + smooth_cost(c)

    # initial coefficients: least squares fit of u_init, then made non-decreasing
    c = sparse.linalg.lsqr(B0, u_init, atol=1e-10, btol=1e-10)[0]
    c = isotonic_regression(c).x
    k = np.ones(ns) if scales else None
    u, ud, udd, at, e_in, r, cost = state(c, k)
    mu = None
    it = -1
    for it in range(settings.max_iter):
        du, dv, da, dyn = (a.reshape(m, ch) for a in at.jacobian_parts(ud, udd, k))
        fr, dfr = frame(at.rt), frame(at.drt)
        om = weights(r) * w
        # the common acceleration is taken out along gravity's direction at u, which moves
        # with u too (central difference: exact, the step is quadratic in the rotation)
        dco = (common_out(e_in, fr + dfr) - common_out(e_in, fr - dfr)) / 2
        # compressed Jacobian: one (m, ch) column block per group
        A = [band(du * (B0 @ v)[:, None] + dv * (B1 @ v)[:, None] + da * (B2 @ v)[:, None], fr)
             + dco * (B0 @ v)[:, None] for v in groups.indicator]
        OA = [om * a for a in A]
        ab = smooth_ab.copy()
        g = np.zeros(nk)
        sm = np.diff(c, 3) * smoothed * settings.smooth ** 2
        g[:-3] -= sm
        g[1:-2] += 3 * sm
        g[2:-1] -= 3 * sm
        g[3:] += sm
        own = groups.column  # (m, L), nk where a group reaches no column
        for q in range(groups.L):
            g += np.bincount(own[:, q], np.einsum("mc,mc->m", OA[q], r), nk + 1)[:nk]
        flat = np.zeros((bw + 1) * nk + 1)
        for (q, q2), idx in groups.pairs(bw).items():
            flat += np.bincount(idx, np.einsum("mc,mc->m", OA[q], A[q2]), len(flat))
        ab += flat[:-1].reshape(bw + 1, nk)
        if scales:
            # the sensors' dynamics factors: a few dense columns, eliminated (Schur complement)
            S = np.stack([band(dyn * np.repeat(np.arange(ns) == s, 3)[None, :], fr) for s in range(ns)])
            Ncs = np.zeros((nk, ns))
            for q in range(groups.L):
                for s in range(ns):
                    Ncs[:, s] += np.bincount(own[:, q], np.einsum("mc,mc->m", OA[q], S[s]), nk + 1)[:nk]
            Nss = np.einsum("amc,bmc->ab", S * om[None], S)
            gs = np.einsum("smc,mc->s", S, om * r)
        diag0 = ab[bw].copy()
        mean_diag = max(float(np.mean(diag0)), 1e-12)
        if mu is None:
            mu = DAMPING0
        # increments that are zero and would turn negative are tied (active set)
        accepted = False
        for _try in range(8):
            clamp = np.zeros(nk - 1, bool)
            for _pass in range(2):
                abd = ab.copy()
                abd[bw] += mu * diag0 + RIDGE * mean_diag
                wc = CLAMP_WEIGHT * mean_diag * clamp
                abd[bw, :-1] += wc
                abd[bw, 1:] += wc
                abd[bw - 1, 1:] -= wc
                if scales:
                    sol = solveh_banded(abd, np.c_[-g, Ncs], check_finite=False)
                    x_g, x_s = sol[:, 0], sol[:, 1:]
                    schur = Nss - Ncs.T @ x_s + mu * np.diag(np.diag(Nss)) + RIDGE * np.eye(ns)
                    dk = solve(schur, -gs - Ncs.T @ x_g, assume_a="sym")
                    dc = x_g - x_s @ dk
                else:
                    dc, dk = solveh_banded(abd, -g, check_finite=False), None
                inc = np.diff(c + dc)
                new_clamp = clamp | ((inc < 0) & (np.diff(c) <= 1e-9))
                if np.array_equal(new_clamp, clamp):
                    break
                clamp = new_clamp
            c_new = isotonic_regression(c + dc).x
            k_new = np.clip(k + dk, *SCALE_RANGE) if scales else None
            st = state(c_new, k_new)
            if st[-1] < cost:
                accepted = True
                step = float(np.max(np.abs(st[0] - u)))
                rel = (cost - st[-1]) / max(cost, 1e-300)
                c, k = c_new, k_new
                u, ud, udd, at, e_in, r, cost = st
                mu /= DAMPING_DOWN
                break
            mu *= DAMPING_UP
        if not accepted or rel < settings.tol or step < STOP_STEP_S:
            break
    pred = at.predict(ud, udd, k)
    # the prediction plus the common acceleration the fit attributed to the body
    pred = np.where(valid, y_g + common_out((pred.reshape(m, -1) - y) * w, frame(at.rt)).reshape(y_g.shape), pred)
    rows = w.ravel() > 0
    res = (pred.reshape(m, -1) - y).ravel()[rows]
    yv = y.ravel()[rows]
    r2 = 1.0 - float(np.sum(res ** 2)) / max(float(np.sum((yv - yv.mean()) ** 2)), 1e-12)
    return Fit(t_s, u, ud, pred, float(np.sqrt(np.mean(res ** 2))), r2, k)


def evaluate(model: SlowModel, t_s, y_g, valid, u, udot, uddot) -> Fit:
    """A given map's predicted readings and fit figures (no fitting)."""
    pred = model.predict(u, udot, uddot)
    res = (pred - y_g)[valid]
    yv = y_g[valid]
    r2 = 1.0 - float(np.sum(res ** 2)) / max(float(np.sum((yv - yv.mean()) ** 2)), 1e-12)
    return Fit(t_s, u, udot, pred, float(np.sqrt(np.mean(res ** 2))), r2)
