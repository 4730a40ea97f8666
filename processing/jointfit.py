"""All bones' orientations over a take, fitted jointly to all sensors (docs/ORIENTATION.md,
"Joint fit with the rig").

A sensor reads, in its limb frame, f = R^T (z + a / g): R the limb's orientation, a the
sensor's own acceleration. With the rig known, a follows from the motion: the sensor sits
`lever` of the way along its bone, its bone hangs from its parents, so

    a_s = a_root + sum over moving ancestors b of l_b d_b'' + lever_s l_s d_s''

(d_b = R_b x the bone's direction: its second derivative holds the tangential and the
centripetal terms), a_root the unsensed root's acceleration, one smooth unknown shared by
all sensors (the derivative of a velocity spline: its mean over a window is a change of
velocity over that window, so it cannot stand in for a tilt). Each bone's orientation is
R_b(t) = S_b(t) exp(delta_b(t)): S_b a rotation spline through the per-sensor estimate (the
seed, its heading carried on continuously: `level_heading`) at the knots, delta_b a cubic
B-spline; both smooth, so d'' exists. The fit is a robust least-squares problem
(scipy.optimize.least_squares with an analytic sparse Jacobian, `_Window.jac`), solved in
overlapping windows of the take; only its tilt is taken back (the heading stays the
per-sensor path's convention), and the reading residual it leaves is what the model could
not explain (the confidence).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.interpolate import BSpline
from scipy.ndimage import median_filter
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation, RotationSpline, Slerp

from .core.dynamic import G_M_S2, confidence
from .core.layout import N_SENSORS
from .directions import Directions
from .rig import Rig
from .skeleton import X_AXIS

EZ = np.array([0.0, 0.0, 1.0])
LOSS, XS = "soft_l1", "jac"  # robust: heel strikes and jolts are not in the model
# Inner (lsmr) iterations per trust-region step: lsmr's default runs to hundreds here, each a
# pass over the whole Jacobian; an inexact step does as well this close to the seed.
LSMR_ITER = 100


@dataclass(frozen=True)
class JointFitSettings:
    knot_s: float = 0.1  # orientation knots: limb motion has little above 5 Hz
    # The root's velocity: a walk's pelvis bounces and sways at the step rate and its harmonics
    # (at the true rotations, root knots of 0.25 s leave a median 0.44 g per sensor unexplained
    # on the CMU walk, 0.1 s knots 0.24 g; docs/BENCHMARKS.md "Joint fit", residual analysis).
    root_knot_s: float = 0.1
    # The seed spline runs through the per-sensor estimate's running median over this window:
    # an impact the per-sensor path read as a tilt is a spike that a knot would otherwise pick
    # up and the smooth correction could not take out again.
    seed_median_s: float = 0.2
    window_s: float = 10.0  # solved at a time ...
    overlap_s: float = 1.0  # ... with this much on each side, dropped after the solve
    reading_g: float = 0.05  # reading residual scale (g): noise + what the model lacks
    smooth_rad: float = 0.05  # allowed second difference of the correction between knots
    delta_rad: float = 0.5  # the correction's own prior (keeps the heading near the seed's)
    velocity_m_s: float = 2.0  # the root's velocity prior
    lever: float = 0.5  # where along its bone the sensor sits (fraction), prior ...
    lever_sd: float = 0.25  # ... and its spread (the lever is fitted per window)
    max_nfev: int = 12  # robust iterations per window: the seed is close
    min_frames: int = 60  # runs shorter than a second keep the seed
    max_bridge_frames: int = 15  # losses up to 0.25 s are bridged (as the compensation does)


def _design(t: np.ndarray, spacing: float, deriv: int = 0):
    """Cubic B-spline design matrix (n, K) on uniform knots covering t (sparse csr)."""
    k = 3
    n_int = max(int(np.ceil((t[-1] - t[0]) / spacing)), 1)
    inner = np.linspace(t[0], t[-1], n_int + 1)
    h = inner[1] - inner[0]
    knots = np.concatenate([inner[0] - h * np.arange(k, 0, -1), inner, inner[-1] + h * np.arange(1, k + 1)])
    nb = len(knots) - k - 1
    if deriv == 0:
        return BSpline.design_matrix(t, knots, k).tocsr(), nb
    cols = []
    for j in range(nb):
        c = np.zeros(nb)
        c[j] = 1.0
        cols.append(BSpline(knots, c, k).derivative(deriv)(t))
    return sp.csr_matrix(np.column_stack(cols)), nb


@dataclass
class _Chain:
    """Which fitted bones (sensor indices) move each sensor, with their lengths."""
    sensed: list[int]  # sensor index per fitted bone (the bone of sensor k is fitted bone k)
    ancestors: list[list[tuple[int, float]]]  # per sensor: (sensor index of a moving ancestor, length)
    length: np.ndarray  # (5,) each sensor's bone length


def _chain(rig: Rig, sensors: list[int]) -> _Chain:
    names = [f"s{k + 1}" for k in range(N_SENSORS)]
    by_sensor = {names.index(b.sensor): i for i, b in enumerate(rig.bones) if b.sensor}
    anc, length = [], np.zeros(N_SENSORS)
    for k in sensors:
        b = rig.bones[by_sensor[k]]
        length[k] = b.length_m
        out, p = [], b.parent
        while p >= 0:
            pb = rig.bones[p]
            if pb.sensor and names.index(pb.sensor) in sensors:
                out.append((names.index(pb.sensor), pb.length_m))
            elif pb.unsensed != "parent":
                break  # a bone that keeps its rest direction: nothing above it moves this sensor
            p = pb.parent
        anc.append(out)
    return _Chain(sensors, anc, length)


def least_turn(a, b, share=1.0):
    """Rotation vectors (n, 3) of the least rotations taking unit vectors a to b (n, 3),
    scaled by share (n,) or scalar: share 0.5 goes half way along the great circle."""
    axis = np.cross(a, b)
    sin, cos = np.linalg.norm(axis, axis=-1), np.sum(a * b, axis=-1)
    angle = np.arctan2(sin, cos) * share
    return axis / np.maximum(sin, 1e-300)[:, None] * angle[:, None]


def level_heading(r: Rotation) -> Rotation:
    """The same tilts (r^T z) with the heading carried on continuously: no turn about the
    vertical from frame to frame. A tilt alone fixes the heading by convention (the
    pitch-roll tilt's yaw 0), and a limb that swings through the vertical then folds back
    at it (a shin swinging back is shown forward): its direction's second derivative,
    which the joint fit needs, is wrong there. Here the limb turns each frame by the least
    rotation that takes its gravity direction on to the next frame's, as a swinging limb
    does; the heading starts at r[0]'s (pose A's facing)."""
    g = r.inv().apply(EZ)
    step = Rotation.from_rotvec(least_turn(g[:-1], g[1:]))
    # r[t] step^-1 and r[t+1] hold the same tilt, so they differ by a turn about world z only.
    turn = (r[:-1] * step.inv() * r[1:].inv()).as_rotvec()[:, 2]
    return Rotation.from_euler("z", np.concatenate([[0.0], np.cumsum(turn)])[:, None]) * r


def _skew(v):
    """(..., 3) -> (..., 3, 3) cross-product matrices: skew(a) @ b = a x b."""
    z = np.zeros(v.shape[:-1])
    return np.stack([np.stack([z, -v[..., 2], v[..., 1]], -1), np.stack([v[..., 2], z, -v[..., 0]], -1),
                     np.stack([-v[..., 1], v[..., 0], z], -1)], -2)


def right_jacobian(phi):
    """SO(3)'s right Jacobian at rotation vectors phi (..., 3): exp(phi + e) = exp(phi) exp(Jr e)
    to first order in e."""
    th = np.linalg.norm(phi, axis=-1)[..., None, None]
    small = th < 1e-6
    ths = np.where(small, 1.0, th)
    a = np.where(small, 0.5 - th ** 2 / 24, (1 - np.cos(ths)) / ths ** 2)
    b = np.where(small, 1 / 6 - th ** 2 / 120, (ths - np.sin(ths)) / ths ** 3)
    k = _skew(phi)
    return np.eye(3) - a * k + b * (k @ k)


def _blocks(m):
    """(n, 3, 3) -> the (3n, 3n) block-diagonal sparse matrix."""
    n = len(m)
    return sp.bsr_matrix((m, np.arange(n), np.arange(n + 1)), shape=(3 * n, 3 * n)).tocsr()


def _second_difference(n, dt):
    """(n, n) sparse: second difference over dt, the end rows those of their neighbours."""
    rows = np.clip(np.arange(n), 1, n - 2)
    i = np.repeat(np.arange(n), 3)
    j = (rows[:, None] + [-1, 0, 1]).ravel()
    return sp.csr_matrix((np.tile([1.0, -2.0, 1.0], n) / dt ** 2, (i, j)), shape=(n, n))


class _Window:
    """One window's problem: readings f (n, m, 3) of the m fitted sensors, weights w (n, m).

    The residuals run sensor by sensor (sensor, frame, axis), so each sensor's rows of the
    Jacobian are block-diagonal products with the spline design matrices (`jac`)."""

    def __init__(self, t, f, w, seed: list, chain: _Chain, s: JointFitSettings):
        self.s, self.chain = s, chain
        n, m = f.shape[:2]
        self.n, self.m = n, m
        self.f = np.moveaxis(f, 1, 0)  # (m, n, 3)
        self.w = np.asarray(w, float).T / s.reading_g  # (m, n): reading weight / residual scale
        dt = float(np.median(np.diff(t)))
        A, self.K = _design(t, s.knot_s)
        Ad, self.Kr = _design(t, s.root_knot_s, deriv=1)
        i3 = sp.eye(3, format="csr")
        self.A, self.Ad, self.D2 = A, Ad, _second_difference(n, dt)
        self.AI, self.AdI = sp.kron(A, i3, format="csr"), sp.kron(Ad, i3, format="csr")
        self.D2I = sp.kron(self.D2, i3, format="csr")
        tk = np.linspace(t[0], t[-1], max(int(np.ceil((t[-1] - t[0]) / s.knot_s)), 1) + 1)
        idx = np.unique(np.clip(np.searchsorted(t, tk), 0, n - 1))
        ref = []
        w_med = max(int(round(s.seed_median_s / dt)), 1)
        for r in seed:
            q = r.as_quat()
            q *= np.concatenate([[1.0], np.cumprod(np.where(np.sum(q[1:] * q[:-1], -1) < 0, -1.0, 1.0))])[:, None]
            q = Rotation.from_quat(median_filter(q, size=(w_med, 1), mode="nearest")[idx])
            ref.append((RotationSpline(t[idx], q)(t) if len(idx) > 3 else r).as_matrix())
        self.S = np.stack(ref)  # (m, n, 3, 3) the seed spline
        pos = {k: j for j, k in enumerate(chain.sensed)}
        # Which bones' d'' move sensor j, and by how much (m; the lever's share added at run time).
        self.coef = np.zeros((m, m))
        for j, k in enumerate(chain.sensed):
            for anc, length in chain.ancestors[j]:
                self.coef[j, pos[anc]] += length
        self.length = chain.length[chain.sensed]
        self.nc = m * self.K * 3
        self.nx = self.nc + self.Kr * 3 + m
        # The priors are linear: their rows of the Jacobian are constant.
        d2 = sp.diags([1.0, -2.0, 1.0], [0, 1, 2], shape=(self.K - 2, self.K))
        smooth = sp.kron(sp.eye(m), sp.kron(d2, i3)) / s.smooth_rad
        smooth = sp.hstack([smooth, sp.csr_matrix((smooth.shape[0], self.nx - self.nc))])
        self.prior_scale = np.concatenate([np.full(self.nc, 1 / s.delta_rad),
                                           np.full(self.Kr * 3, 1 / s.velocity_m_s), np.full(m, 1 / s.lever_sd)])
        self.prior_mean = np.concatenate([np.zeros(self.nc + self.Kr * 3), np.full(m, s.lever)])
        self.J_prior = sp.vstack([smooth, sp.diags(self.prior_scale)]).tocsr()
        self._at = None

    def unpack(self, x):
        m, K = self.m, self.K
        c = x[:self.nc].reshape(m, K, 3)
        v = x[self.nc:self.nc + self.Kr * 3].reshape(self.Kr, 3)
        return c, v, x[-self.m:]

    def state(self, x):
        """Everything the residuals and the Jacobian share at x (computed once per x)."""
        if self._at is not None and np.array_equal(self._at[0], x):
            return self._at[1]
        c, v, lever = self.unpack(x)
        phi = np.stack([self.A @ c[j] for j in range(self.m)])  # (m, n, 3)
        R = self.S @ Rotation.from_rotvec(phi.reshape(-1, 3)).as_matrix().reshape(self.m, self.n, 3, 3)
        dd = np.stack([self.D2 @ R[j, :, :, 0] for j in range(self.m)])  # (d = R x)''
        coef = self.coef + np.diag(lever * self.length)
        a = self.Ad @ v + np.einsum("jb,bni->jni", coef, dd)
        pred = np.einsum("jnki,jnk->jni", R, EZ + a / G_M_S2)  # R^T (z + a / g)
        st = dict(c=c, v=v, lever=lever, phi=phi, R=R, dd=dd, coef=coef, pred=pred)
        self._at = (x.copy(), st)
        return st

    def residuals(self, x):
        st = self.state(x)
        r_read = ((st["pred"] - self.f) * self.w[..., None]).ravel()
        r_smooth = (np.diff(st["c"], 2, axis=1) / self.s.smooth_rad).ravel()
        return np.concatenate([r_read, r_smooth, (x - self.prior_mean) * self.prior_scale])

    def jac(self, x):
        """Analytic Jacobian. With R = S exp(phi) and a change e of phi, R turns by
        w = Jr(phi) e (body frame): the direction d = R x by -R [x]_x w, the reading
        R^T u by [R^T u]_x w directly and by R^T du through the accelerations it moves."""
        st = self.state(x)
        m, R = self.m, st["R"]
        jr = right_jacobian(st["phi"])
        RT = np.swapaxes(R, -1, -2) * (self.w[..., None, None] / G_M_S2)
        ddir = [self.D2I @ _blocks(-R[b] @ _skew(X_AXIS) @ jr[b]) @ self.AI for b in range(m)]
        rows = []
        for j in range(m):
            rt = _blocks(RT[j])
            row = []
            for b in range(m):
                blk = None
                if st["coef"][j, b] != 0:
                    blk = st["coef"][j, b] * (rt @ ddir[b])
                if b == j:
                    own = _blocks(_skew(st["pred"][j]) @ jr[j] * self.w[j][:, None, None]) @ self.AI
                    blk = own if blk is None else blk + own
                row.append(blk if blk is not None else sp.csr_matrix((3 * self.n, 3 * self.K)))
            row.append(rt @ self.AdI)
            lev = np.zeros((3 * self.n, m))
            lev[:, j] = np.einsum("nik,nk->ni", RT[j], self.length[j] * st["dd"][j]).ravel()
            row.append(sp.csr_matrix(lev))
            rows.append(row)
        return sp.vstack([sp.bmat(rows, format="csr"), self.J_prior], format="csr")

    def solve(self):
        x0 = self.prior_mean.copy()
        res = least_squares(self.residuals, x0, jac=self.jac, method="trf", loss=LOSS,
                            tr_solver="lsmr", max_nfev=self.s.max_nfev, x_scale=XS,
                            tr_options={"maxiter": LSMR_ITER})
        st = self.state(res.x)
        rots = [Rotation.from_matrix(st["R"][j]) for j in range(self.m)]
        return rots, np.linalg.norm(st["pred"] - self.f, axis=-1).T


def fit_directions(seed: Directions, f_limb: np.ndarray, rig: Rig, bad: np.ndarray | None = None,
                   s: JointFitSettings = JointFitSettings(), seq: np.ndarray | None = None,
                   time_s: np.ndarray | None = None) -> Directions:
    """The per-sensor directions `seed` refined by the joint fit: f_limb (n, 5, 3) the limb-frame
    readings of the frames seq (default the seed's; else a superset of them, with their
    times time_s), bad (n, 5) readings that are not values (saturated, clipped).

    Frames with a reading but no seed (a clipped cycle's other sensors) are readings for the
    fit only; the result is on the seed's frames. Short losses are bridged on the cycle grid
    (no reading there: weight 0); longer gaps in the seed split the take. Each frame's
    result leans on the fit by how much the per-sensor model left unexplained (1 - the
    seed's confidence): where gravity alone explains the reading (slow motion, still
    poses), the seed stays."""
    names = [f"s{k + 1}" for k in range(N_SENSORS)]
    sensors = sorted(names.index(b.sensor) for b in rig.bones if b.sensor)
    chain = _chain(rig, sensors)
    quat = seed.quat.copy()
    resid = seed.dyn.copy()
    rseq = np.asarray(seed.seq if seq is None else seq)
    seq = np.asarray(seed.seq)
    rtime = seed.time_s if time_s is None else np.asarray(time_s, float)
    at = np.searchsorted(rseq, seq)  # the seed's frames among the readings'
    if np.any(at >= len(rseq)) or not np.array_equal(rseq[np.minimum(at, len(rseq) - 1)], seq):
        raise ValueError("the readings' frames do not hold the directions' frames")
    f = np.asarray(f_limb, float)[:, sensors]
    read_ok = np.isfinite(f).all(-1)
    if bad is not None:
        read_ok &= ~np.asarray(bad)[:, sensors]
    ok = read_ok[at] & np.isfinite(seed.quat[:, sensors]).all(-1)  # a reading and a seed
    w_read = read_ok.astype(float)
    w_read[at] = ok
    cut = np.flatnonzero(np.diff(seq) > s.max_bridge_frames + 1) + 1
    for a0, b0 in zip(np.concatenate([[0], cut]), np.concatenate([cut, [len(seq)]])):
        q = seq[a0:b0] - seq[a0]
        n = int(q[-1]) + 1
        if b0 - a0 < s.min_frames or not ok[a0:b0].any(axis=0).all():
            continue
        r0, r1 = at[a0], at[b0 - 1] + 1  # the readings within the run's span
        qr = rseq[r0:r1] - seq[a0]
        t = np.interp(np.arange(n), qr, rtime[r0:r1])
        w = np.zeros((n, len(sensors)))
        w[qr] = w_read[r0:r1]
        fg = np.zeros((n, len(sensors), 3))
        fg[qr] = np.where(w_read[r0:r1, :, None] > 0, f[r0:r1], 0.0)
        seed_r = []
        for j, k in enumerate(sensors):
            good = ok[a0:b0, j]
            rk = Rotation.from_quat(seed.quat[a0:b0][good, k][:, [1, 2, 3, 0]])
            seed_r.append(level_heading(Slerp(q[good], rk)(np.clip(np.arange(n), q[good][0], q[good][-1]))))
        dt = float(np.median(np.diff(t)))
        step = max(int(round(s.window_s / dt)), 2)
        pad = int(round(s.overlap_s / dt))
        fit_r = [[] for _ in sensors]
        fit_res = np.zeros((n, len(sensors)))
        for a in range(0, n, step):
            lo, hi = max(a - pad, 0), min(a + step + pad, n)
            lo = min(lo, max(hi - s.min_frames, 0))
            sl = slice(lo, hi)
            rots, res = _Window(t[sl], fg[sl], w[sl], [r[sl] for r in seed_r], chain, s).solve()
            keep = slice(a - lo, min(a + step, n) - lo)
            for j in range(len(sensors)):
                fit_r[j].append(rots[j][keep])
            fit_res[a:min(a + step, n)] = res[keep]
        rows = np.arange(a0, b0)
        for j, k in enumerate(sensors):
            fr = Rotation.concatenate(fit_r[j])[q]
            sr = Rotation.from_quat(np.where(np.isfinite(seed.quat[rows, k]), seed.quat[rows, k],
                                             [1.0, 0, 0, 0])[:, [1, 2, 3, 0]])
            lean = 1.0 - np.where(ok[rows, j], seed.confidence()[rows, k], 0.0)
            lean = np.where(np.isfinite(lean), lean, 1.0)
            # The fit's heading is its own (level_heading): only its tilt is taken, as the least
            # turn of the seed's, so the heading stays the per-sensor path's convention.
            out = sr * Rotation.from_rotvec(least_turn(sr.inv().apply(EZ), fr.inv().apply(EZ), lean)).inv()
            quat[rows, k] = out.as_quat(scalar_first=True)
            resid[rows, k] = np.where(ok[rows, j], fit_res[q, j], np.inf)
    d = np.stack([Rotation.from_quat(np.nan_to_num(quat[:, k][:, [1, 2, 3, 0]], nan=0) + [0, 0, 0, 1e-300]
                                     ).apply(X_AXIS) for k in range(N_SENSORS)], 1)
    d[~np.isfinite(quat).all(-1)] = np.nan
    meta = dict(seed.meta)
    meta["jointfit"] = {"rig": rig.name, "knot_s": s.knot_s, "window_s": s.window_s}
    meta["conf"] = ("1 / (1 + (reading residual of the joint fit, g / 0.1)^2); "
                    "0 at a saturated reading")
    conf = confidence(np.where(np.isfinite(resid), resid, np.inf))
    return Directions(seed.seq, seed.time_s, d, np.where(np.isfinite(resid), resid, seed.dyn), quat, meta, conf)


def fit_take(frames, cal, mountings: np.ndarray, seed: Directions, rig: Rig,
             s: JointFitSettings = JointFitSettings()) -> Directions:
    """The take workflow's joint fit: the readings of the good frames (as `orient_take` uses
    them) and of the clipped ones' sensors that are values (`clipped_sensors`), and the good
    frames' per-sensor directions `seed` -> refined directions of the good frames."""
    from .core.orientation import limb_force
    from .core.saturation import clipped_sensors, saturated

    fr = frames[frames.locked & ~frames.suspect]
    good = ~fr.clipped
    if not np.array_equal(fr.seq[good], seed.seq):
        raise ValueError("the directions are not those of these frames")
    f = cal.apply(fr.values).reshape(len(fr), N_SENSORS, 3)
    bad = clipped_sensors(fr.clipped, f)
    bad[good] = saturated(f[good])  # the rails as the per-sensor path finds them
    return fit_directions(seed, limb_force(f, mountings), rig, bad, s, fr.seq, fr.time_s)
