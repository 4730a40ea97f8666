"""Sub-frame refinement of a time map: a smooth monotone map u(t) (natural time t to slow
time u) fitted by least squares on predicted against measured readings.

u is a cubic B-spline in t whose coefficients never decrease (then neither does u),
parametrised as a first coefficient plus non-negative increments (bounds, not a
penalty): a pause in the natural take is an increment of zero. The readings
predicted at (u, u̇, ü) (predict.py) depend on the coefficients only through the
spline's value and its two derivatives, so the Jacobian is the three basis matrices
weighted by ∂f/∂u, ∂f/∂u̇ and ∂f/∂ü, then summed up the increments (a linear operator:
the increments' Jacobian itself is dense).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.interpolate import BSpline
from scipy.ndimage import gaussian_filter1d
from scipy.optimize import least_squares
from scipy.sparse.linalg import LinearOperator

from .predict import SlowModel

DEGREE = 3
SCALE_RANGE = (0.0, 2.0)  # per-sensor dynamics factor: the sensor sits somewhere between joint and twice as far


@dataclass(frozen=True)
class RefineSettings:
    knot_s: float = 0.15  # knot spacing in natural time: local tempo changes faster than this are not followed
    smooth: float = 0.02  # weight of the increments' second difference (tempo changes where the readings say nothing)
    loss: str = "soft_l1"  # unmodelled dynamics (the pelvis, impacts) are outliers, not signal
    f_scale_g: float = 0.08  # residual where the loss turns from quadratic to linear
    max_nfev: int = 40
    lsmr_maxiter: int | None = None  # cap on the inner solver's iterations per step (None: scipy's)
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


class _Spline:
    def __init__(self, t: np.ndarray, knot_s: float):
        t0, t1 = float(t[0]), float(t[-1])
        k = max(2, int(np.ceil((t1 - t0) / knot_s)))
        inner = np.linspace(t0, t1, k + 1)
        self.knots = np.r_[[t0] * DEGREE, inner, [t1] * DEGREE]
        self.n = len(self.knots) - DEGREE - 1
        x = np.clip(t, t0, t1)
        # design matrices of the value and two derivatives (a few non-zeros per row)
        self.B = [BSpline.design_matrix(x, self.knots, DEGREE).tocsr()]
        self.B += [_derivative_design(x, self.knots, d, self.n) for d in (1, 2)]

    def coefs(self, theta):
        return theta[0] + np.r_[0.0, np.cumsum(theta[1:])]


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


def refine(model: SlowModel, t_s: np.ndarray, y_g: np.ndarray, valid: np.ndarray, u_init: np.ndarray,
           settings: RefineSettings = RefineSettings()) -> Fit:
    """u(t) on the natural grid t_s (m,), from a first guess u_init (m,), fitted to the
    measured readings y_g (m, 5, 3) where `valid`."""
    sp = _Spline(t_s, settings.knot_s)
    B0, B1, B2 = sp.B
    # initial coefficients: least squares fit of u_init, then made non-decreasing
    c = sparse.linalg.lsqr(B0, u_init, atol=1e-10, btol=1e-10)[0]
    c = np.maximum.accumulate(c)
    ns = y_g.shape[1]
    scales = settings.fit_dynamic_scale
    theta0 = np.r_[c[0], np.maximum(np.diff(c), 0.0), np.ones(ns if scales else 0)]
    m = len(t_s)
    w = valid.reshape(m, -1).astype(float)
    y = y_g.reshape(m, -1)
    ch = y.shape[1]
    lam = settings.smooth
    nk = sp.n
    lo, hi = model.span
    sigma = settings.lowpass_s * model.rate_hz

    ws = valid.all(axis=2).astype(float)  # (m, 5) sensors with all three axes
    nvalid = np.maximum(ws.sum(1), 1.0)[:, None, None]
    frame = {}  # R(u)ᵀ at the current parameters, for the common acceleration

    def common_out(e):
        """e minus the acceleration common to all sensors (the body's, which a skeleton with
        a fixed root lacks): 'vertical' along gravity only (heading-free), 'full' in 3-D."""
        if settings.common == "none":
            return e
        e3 = e.reshape(m, -1, 3) * ws[:, :, None]
        rt = frame["rt"]
        if settings.common == "vertical":
            g = rt[..., 2]  # Rᵀ e_z: gravity's direction in each limb frame
            a = np.einsum("msi,msi->m", g, e3)[:, None, None] / nvalid
            out = e3 - a * g
        else:
            a = np.einsum("msji,msi->mj", rt, e3)[:, None, :] / nvalid  # mean of R e: world frame
            out = e3 - np.einsum("msij,mj->msi", rt, a[:, 0])
        return (out * ws[:, :, None]).reshape(m, -1)

    def band(e):  # (m, ch) -> low-passed, invalid readings left out (a linear, self-adjoint step)
        e = e * w
        if sigma > 0:
            e = gaussian_filter1d(e, sigma, axis=0, mode="constant")
        return common_out(e * w)

    def scale(theta):
        return theta[nk:] if scales else None

    def curves(theta):
        cc = sp.coefs(theta[:nk])
        return B0 @ cc, B1 @ cc, B2 @ cc

    def fun(theta):
        u, ud, udd = curves(theta)
        frame["rt"] = model.rotation_t(u)
        r = band(model.predict(u, ud, udd, scale(theta)).reshape(m, -1) - y).ravel()
        return np.r_[r, lam * np.diff(theta[1:nk], 2)]

    smooth_rows = max(nk - 3, 0)
    rep = np.repeat(np.arange(m), ch)
    D2 = sparse.diags([np.ones(nk), -2 * np.ones(nk), np.ones(nk)], [0, 1, 2], shape=(smooth_rows, nk - 1)) * lam

    def jac(theta):
        u, ud, udd = curves(theta)
        frame["rt"] = model.rotation_t(u)
        du, dv, da, dyn = (a.reshape(m, -1) for a in model.jacobian_parts(u, ud, udd, scale(theta)))
        # ∂f/∂scale_s: sensor s's own dynamics, on its three channels
        cols = np.repeat(np.arange(ns), 3)[None, :].repeat(m, 0).ravel()
        Ja = sparse.csr_matrix((dyn.ravel(), (np.arange(m * ch), cols)), shape=(m * ch, ns)) if scales else None
        nt = nk + (ns if scales else 0)
        # rows (sample, channel): each part's value times its basis row
        Jc = sum(sparse.diags(p.ravel()) @ b[rep] for p, b in zip((du, dv, da), (B0, B1, B2))).tocsr()
        Jt = Jc.T.tocsr()
        nr = m * ch

        def mv(v):
            v = np.ravel(v)
            cvec = v[0] + np.r_[0.0, np.cumsum(v[1:nk])]
            e = Jc @ cvec + (Ja @ v[nk:] if scales else 0.0)
            return np.r_[band(e.reshape(m, ch)).ravel(), D2 @ v[1:nk]]

        def rmv(r):
            r = np.ravel(r)
            e = band(r[:nr].reshape(m, ch))
            g = Jt @ e.ravel()
            out = np.empty(nt)
            out[0] = g.sum()
            out[1:nk] = np.cumsum(g[::-1])[::-1][1:] + (D2.T @ r[nr:])
            if scales:
                out[nk:] = Ja.T @ e.ravel()
            return out

        return LinearOperator((nr + smooth_rows, nt), matvec=mv, rmatvec=rmv, dtype=float)

    lower = np.r_[lo - 10.0, np.zeros(nk - 1), np.full(ns if scales else 0, SCALE_RANGE[0])]
    upper = np.r_[hi + 10.0, np.full(nk - 1, np.inf), np.full(ns if scales else 0, SCALE_RANGE[1])]
    theta0 = np.clip(theta0, lower, upper)
    sol = least_squares(fun, theta0, jac=jac, bounds=(lower, upper), method="trf", tr_solver="lsmr",
                        tr_options={"maxiter": settings.lsmr_maxiter},
                        loss=settings.loss, f_scale=settings.f_scale_g, max_nfev=settings.max_nfev)
    u, ud, udd = curves(sol.x)
    pred = model.predict(u, ud, udd, scale(sol.x))
    frame["rt"] = model.rotation_t(u)
    # the prediction plus the common acceleration the fit attributed to the body
    pred = np.where(valid, y_g + common_out((pred.reshape(m, -1) - y) * w).reshape(y_g.shape), pred)
    rows = w.ravel() > 0
    res = (pred.reshape(m, -1) - y).ravel()[rows]
    yv = y.ravel()[rows]
    r2 = 1.0 - float(np.sum(res ** 2)) / max(float(np.sum((yv - yv.mean()) ** 2)), 1e-12)
    return Fit(t_s, u, ud, pred, float(np.sqrt(np.mean(res ** 2))), r2)


def evaluate(model: SlowModel, t_s, y_g, valid, u, udot, uddot) -> Fit:
    """A given map's predicted readings and fit figures (no fitting)."""
    pred = model.predict(u, udot, uddot)
    res = (pred - y_g)[valid]
    yv = y_g[valid]
    r2 = 1.0 - float(np.sum(res ** 2)) / max(float(np.sum((yv - yv.mean()) ** 2)), 1e-12)
    return Fit(t_s, u, udot, pred, float(np.sqrt(np.mean(res ** 2))), r2)
