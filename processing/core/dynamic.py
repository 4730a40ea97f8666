"""Dynamic acceleration: how far a reading is from gravity alone, and flagging it.

A sensor at rest reads 1 g; any other magnitude, or a magnitude that changes fast,
means the body's own acceleration is in the reading and the tilt from it is off.
`measure` gives per frame and sensor | |f| - 1 | (g) and d|f|/dt (g/s); `flag` marks
the frames where either exceeds its limit, widened by a margin on both sides;
`compensate` estimates gravity's direction through the bursts from the whole take
(docs/ORIENTATION.md, "Dynamic acceleration", with the measurements behind it).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .still import StillSettings, still_mask

G_M_S2 = 9.80665  # standard gravity: the swing term is computed in m/s^2, readings are in g
SWING_REST = StillSettings(window_s=0.1, max_std=0.003)  # ~0.2 deg of wander over 0.1 s


@dataclass(frozen=True)
class DynamicSettings:
    max_dev_g: float = 0.05  # | |f| - 1 g | above this: the tilt may be off by ~3 degrees
    max_rate_g_per_s: float = 1.0  # a magnitude changing faster than this is a jolt
    margin_s: float = 0.05  # flag this much around each flagged frame


# Confidence in a frame's tilt: 1 / (1 + (r / CONFIDENCE_HALF_G)^2), r the part of the reading
# (g) the estimate does not explain. 0.1 g unexplained can tilt the estimate by up to ~6 deg:
# there the confidence is one half.
CONFIDENCE_HALF_G = 0.1


def confidence(unexplained_g: np.ndarray) -> np.ndarray:
    """(n, k) in [0, 1] from the unexplained part of the reading (g); NaN -> 0."""
    r = np.nan_to_num(np.asarray(unexplained_g, float), nan=np.inf, posinf=np.inf)
    return 1.0 / (1.0 + (r / CONFIDENCE_HALF_G) ** 2)


def magnitude_deviation(f: np.ndarray) -> np.ndarray:
    """(n, k, 3) readings in g -> (n, k) | |f| - 1 |."""
    return np.abs(np.linalg.norm(f, axis=-1) - 1.0)


def measure(time_s: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(deviation (n, k) in g, rate of |f| (n, k) in g/s)."""
    mag = np.linalg.norm(f, axis=-1)
    rate = np.gradient(mag, time_s, axis=0) if len(time_s) > 1 else np.zeros_like(mag)
    return np.abs(mag - 1.0), np.abs(rate)


@dataclass(frozen=True)
class CompensationSettings:
    gravity_hz: float = 1.0  # gravity's direction, low-passed: below the 2 Hz of walking steps
    energy_hz: float = 2.0  # how fast the trust in the raw reading may change
    trust_g: float = 0.1  # local | |f| - 1 | at which raw and low-passed weigh equally
    order: int = 2  # Butterworth order (run forwards and backwards: zero phase)
    median_s: float = 0.2  # running median first: impacts and jolts shorter than half this go
    max_bridge_frames: int = 15  # losses up to 0.25 s are bridged for the filter; longer split
    # The limb's own swing: the sensor sits this far along the bone from the joint the
    # bone turns about (m; one value or one per sensor). Deliberately short: for a
    # sensor at least this far out, removing the swing of a point nearer the joint
    # takes part of the error away and adds none; 0 turns the correction off.
    joint_distance_m: float | tuple = 0.1
    swing_window_s: float = 0.6  # the direction is smoothed over this before differentiating
    # The estimate may turn away from the (swing-corrected) reading by at most the angle
    # an acceleration of tilt_bound_k times the local rms | |f| - 1 | can tilt it: an
    # acceleration in a random direction tilts by |a_perp| ~ sqrt(2) |a_par| and changes
    # the magnitude by |a_par|; 2 leaves room above that. Where the magnitude stays near
    # 1 g while the direction moves (fast rotation) the reading wins; this is what keeps
    # the estimate never worse than the plain tilt (docs/ORIENTATION.md). 0: no bound.
    tilt_bound_k: float = 2.0
    # Beyond this angle between the reading and the estimate the bound leaves the estimate
    # be: the reading then implies ~2 g of the body's own acceleration (its direction says
    # nothing of gravity's), and the great circle from it to the estimate is ill-defined
    # (sin < 1/2: a small change of either turns the path twice as much); slerping along it
    # anyway put the estimate 90 deg off the reading in a direction of chance (BROAD s4 at
    # 36.6 s: both at 5 deg elevation, the bound's output at 82 deg). 180: always bound.
    antipodal_deg: float = 150.0
    # A flick: where the reading's magnitude departs from 1 g just as the inward pull of the
    # reading's own turn would make it (least squares over flick_window_s, a positive lever,
    # R^2 above the first of flick_r2), the turn is the limb's and the estimate leans back on
    # the (swing-corrected) reading, wholly from the second R^2 on (docs/ORIENTATION.md,
    # step 6). The turn rate comes from the reading's direction after the running median,
    # smoothed over flick_turn_s (a flick of the hand lasts ~0.3 s); below flick_min_g of rms
    # departure there is nothing to explain. flick_r2 (1, 1) turns the test off.
    flick_window_s: float = 0.5
    flick_turn_s: float = 0.2
    flick_r2: tuple = (0.7, 0.9)
    flick_min_g: float = 0.05
    flick_max_lever_m: float = 1.0  # no limb's sensor sits farther than this from the joint it turns about
    flick_smooth_s: float = 0.15  # the reading leaned on, smoothed (cubic SG, 9 frames at 60 Hz)


def _lowpass(x, fs, hz, order):
    from scipy.signal import butter, sosfiltfilt

    sos = butter(order, min(hz, 0.45 * fs), fs=fs, output="sos")
    pad = 3 * (2 * len(sos) + 1)
    if len(x) <= pad:
        return None
    return sosfiltfilt(sos, x, axis=0)


def _running_median(time_s, f, s: CompensationSettings):
    """f (n, k, 3) through the running median over median_s (unchanged if the run is shorter)."""
    from scipy.ndimage import median_filter

    fs = 1.0 / float(np.median(np.diff(time_s)))
    w = int(round(s.median_s * fs)) | 1
    return median_filter(f, size=(w, 1, 1), mode="nearest") if w > 1 and len(f) > w else f


def _blend(time_s, f, s: CompensationSettings, median=None):
    """Median (`median`: f's, already taken), then raw vs low-passed direction by recent |f|
    deviation -> unit (n, k, 3)."""
    fs = 1.0 / float(np.median(np.diff(time_s)))
    f = _running_median(time_s, f, s) if median is None else median
    n = np.linalg.norm(f, axis=-1, keepdims=True)
    u = f / np.where(n > 0, n, 1)
    slow = _lowpass(u, fs, s.gravity_hz, s.order)
    energy = _lowpass(magnitude_deviation(f) ** 2, fs, s.energy_hz, s.order)
    if slow is None or energy is None:
        return u
    wt = (1.0 / (1.0 + np.maximum(energy, 0) / s.trust_g ** 2))[..., None]
    g = wt * u + (1 - wt) * slow
    return g / np.linalg.norm(g, axis=-1, keepdims=True)


def _turn(time_s, g, window_s: float, accel: bool = True):
    """Directions g (n, k, 3) smoothed over window_s (cubic SG), the body-frame angular
    velocity across them (rad/s) and, if accel, the angular acceleration; None when the run
    is shorter than the window. g = R^T z turns as dg/dt = -w x g, so the part of w across
    g is dg/dt x g, and alpha = -g x d2g/dt2 (the part about g, the heading rate, is not
    observable and taken as zero)."""
    from scipy.signal import savgol_filter

    dt = float(np.median(np.diff(time_s)))
    w = int(round(window_s / dt)) | 1
    if len(g) <= w:
        return None
    gs = savgol_filter(g, w, 3, axis=0)
    gs /= np.linalg.norm(gs, axis=-1, keepdims=True)
    om = np.cross(savgol_filter(gs, w, 3, deriv=1, delta=dt, axis=0), gs)
    al = -np.cross(gs, savgol_filter(gs, w, 3, deriv=2, delta=dt, axis=0)) if accel else None
    return gs, om, al


def swing_acceleration(time_s, g, window_s: float) -> np.ndarray | None:
    """Per unit distance along the bone, the acceleration (g per m, limb frame) of a
    point on it when the limb turns about a fixed joint: alpha x e_x + w x (w x e_x).

    The limb's angular velocity and acceleration (body frame) come from its gravity
    direction g (n, k, 3) smoothed over window_s (`_turn`). None when the run is shorter
    than the window.
    """
    t = _turn(time_s, g, window_s)
    if t is None:
        return None
    _, om, al = t
    ex = np.array([1.0, 0.0, 0.0])
    return (np.cross(al, ex) + np.cross(om, np.cross(om, ex))) / G_M_S2


def bound_tilt(time_s, f, g, s: CompensationSettings):
    """g (n, k, 3) turned back towards the reading f's direction where it departs from it by
    more than asin(tilt_bound_k * rms | |f| - 1 |), the rms low-passed at energy_hz; left
    as it is where it departs by more than antipodal_deg."""
    fs = 1.0 / float(np.median(np.diff(time_s)))
    energy = _lowpass(magnitude_deviation(f) ** 2, fs, s.energy_hz, s.order)
    if energy is None or s.tilt_bound_k <= 0:
        return g
    limit = np.arcsin(np.clip(s.tilt_bound_k * np.sqrt(np.maximum(energy, 0)), 0, 1))
    u = f / np.linalg.norm(f, axis=-1, keepdims=True)
    angle = np.arccos(np.clip(np.sum(u * g, axis=-1), -1, 1))
    # Slerp from u towards g by the limit (the whole way where within it, or where u is
    # nearly opposite g).
    frac = np.where((angle > limit) & (angle <= np.radians(s.antipodal_deg)), limit / np.maximum(angle, 1e-12), 1.0)
    sin_a = np.sin(angle)
    turn = sin_a > 1e-9
    wu = np.where(turn, np.sin((1 - frac) * angle) / np.where(turn, sin_a, 1), 1 - frac)
    wg = np.where(turn, np.sin(frac * angle) / np.where(turn, sin_a, 1), frac)
    out = wu[..., None] * u + wg[..., None] * g
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def flick_weight(time_s, f, s: CompensationSettings, real: np.ndarray | None = None,
                 median: np.ndarray | None = None) -> np.ndarray:
    """(n, k) in [0, 1]: how far the reading's own turn explains its magnitude.

    A limb turning at w about a joint l along it pulls its sensor inward along the bone by
    l w^2, which changes |f| by -l w^2 u_x / g (u the reading's direction: the pull shortens
    a reading whose bone points up, lengthens one pointing down). A translation changes |f|
    regardless of how the reading's direction turns. So the lever l is fitted by least
    squares to |f| - 1 over flick_window_s around each frame, on the running median's
    readings, and the frame weighs by the fit's R^2 (0 below flick_r2[0], 1 from
    flick_r2[1]) where l > 0 and the rms departure is at least flick_min_g. real (n, k): the
    frames that are readings (not bridged over a loss or a saturated axis); none is weighed
    whose window holds one that is not. median: f's running median, already taken.
    """
    from scipy.ndimage import uniform_filter1d

    lo, hi = s.flick_r2
    fs = 1.0 / float(np.median(np.diff(time_s)))
    w = int(round(s.flick_window_s * fs)) | 1
    m = int(round(s.median_s * fs)) | 1
    zero = np.zeros(f.shape[:2])
    if lo >= 1 or len(f) <= max(w, m):
        return zero
    f = _running_median(time_s, f, s) if median is None else median
    mag = np.linalg.norm(f, axis=-1)
    t = _turn(time_s, f / mag[..., None], s.flick_turn_s, accel=False)
    if t is None:
        return zero
    u, om, _ = t
    pull = -np.sum(om ** 2, axis=-1) * u[..., 0] / G_M_S2  # d|f| per metre of lever, g
    dev = mag - 1.0
    mean = lambda x: uniform_filter1d(x, w, axis=0, mode="nearest")  # noqa: E731
    pd, pp, dd = mean(pull * dev), mean(pull ** 2), mean(dev ** 2)
    lever = pd / np.maximum(pp, 1e-18)
    ok = (pd > 0) & (lever <= s.flick_max_lever_m) & (dd >= s.flick_min_g ** 2)
    # The fit needs the whole window of readings: none within half a window of the run's ends,
    # none where the window holds a bridged frame (a straight line, not a reading).
    ok[: w // 2] = ok[len(ok) - w // 2:] = False
    if real is not None:
        ok &= mean((~np.asarray(real, bool)).astype(float)) < 0.5 / w
    r2 = np.where(ok, pd ** 2 / np.maximum(pp * dd, 1e-18), 0.0)
    return np.clip((r2 - lo) / max(hi - lo, 1e-9), 0.0, 1.0)


def _flick_reading(time_s, fc, s: CompensationSettings):
    """The swing-corrected reading's direction, smoothed over flick_smooth_s (cubic SG, which
    keeps a flick's peak) of the frame-to-frame noise the estimate otherwise does not carry."""
    from scipy.signal import savgol_filter

    n = int(round(s.flick_smooth_s / float(np.median(np.diff(time_s))))) | 1
    if n > 3 and len(fc) > n:
        fc = savgol_filter(fc, n, 3, axis=0)
    return fc / np.linalg.norm(fc, axis=-1, keepdims=True)


def _segment_compensate(time_s, f, s: CompensationSettings, real=None):
    """One gap-free run, all sensors: (gravity estimate (n, k, 3), dynamic part (n, k), g).
    real (n, k): the frames that are readings, not bridged (None: all)."""
    if len(time_s) < 2:
        n = np.linalg.norm(f, axis=-1, keepdims=True)
        return f / np.where(n > 0, n, 1), magnitude_deviation(f)
    fm = _running_median(time_s, f, s)  # (the blend's and the flick test's)
    g = _blend(time_s, f, s, fm)
    fc = f  # the reading less the modelled swing
    dist = np.broadcast_to(np.asarray(s.joint_distance_m, float), f.shape[1:2])
    if np.any(dist > 0):
        b = swing_acceleration(time_s, g, s.swing_window_s)
        if b is not None:
            # A limb at rest does not swing, whatever the smoothed derivatives say
            # next to a move: no correction while the sensor holds still.
            rest = np.stack([still_mask(time_s, f[:, k], 1.0, SWING_REST) for k in range(f.shape[1])], 1)
            fc = f - np.where(rest[..., None], 0.0, dist[None, :, None] * b)
            g = _blend(time_s, fc, s)
    g = bound_tilt(time_s, fc, g, s)
    # A flick: the turn is the limb's; the estimate leans back on the (swing-corrected) reading.
    w = flick_weight(time_s, f, s, real, fm)[..., None]
    if np.any(w > 0):  # (and no change at all where there is none: the joint fit's seed)
        g = (1 - w) * g + w * _flick_reading(time_s, fc, s)
        g /= np.linalg.norm(g, axis=-1, keepdims=True)
    return g, np.linalg.norm(f - g, axis=-1)


def compensate(time_s: np.ndarray, seq: np.ndarray, f: np.ndarray,
               s: CompensationSettings = CompensationSettings(),
               bad: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Gravity's direction from limb-frame readings f (n, k, 3), using the whole take.

    Gravity turns with the limb, smoothly; the body's own acceleration comes in bursts
    (steps, swings) that change the reading's magnitude. A running median first removes
    jolts shorter than median_s / 2 (heel strikes). Where the magnitude has stayed
    near 1 g the reading is trusted as it is; during bursts the estimate leans on the
    zero-phase low-passed direction, i.e. on the gravity directions before and after
    (docs/ORIENTATION.md, "Dynamic acceleration"). Then the limb's own swing about its
    joint (swing_acceleration, at joint_distance_m along the bone) is taken out of the
    reading and the estimate made again. Losses of up to max_bridge_frames are
    bridged for the filter (the lost frames stay lost); longer gaps split the take.
    bad (n, k): readings that are not values (saturated): bridged like lost frames, and
    the estimate at them is the bridged one.
    Returns unit gravity estimates (n, k, 3) and the dynamic part |f - g| (n, k) in g.
    """
    f = np.asarray(f, float)
    seq = np.asarray(seq)
    out, dyn = np.empty_like(f), np.empty(f.shape[:2])
    cut = np.flatnonzero(np.diff(seq) > s.max_bridge_frames + 1) + 1
    for a, b in zip(np.concatenate([[0], cut]), np.concatenate([cut, [len(seq)]])):
        # Short losses inside a run are bridged on the cycle grid, for the filter only.
        q = seq[a:b] - seq[a]
        grid = np.arange(q[-1] + 1)
        tg = np.interp(grid, q, time_s[a:b])
        ok = np.ones((b - a, f.shape[1]), bool) if bad is None else ~np.asarray(bad)[a:b]
        fg = np.stack([[np.interp(grid, q[ok[:, k]], f[a:b, k, i][ok[:, k]]) if ok[:, k].any()
                        else np.full(len(grid), np.nan) for i in range(3)]
                       for k in range(f.shape[1])]).transpose(2, 0, 1)
        real = np.zeros((len(grid), f.shape[1]), bool)
        real[q] = ok
        g, d = _segment_compensate(tg, fg, s, real)
        out[a:b], dyn[a:b] = g[q], d[q]
    return out, dyn


def flag(time_s: np.ndarray, f: np.ndarray, s: DynamicSettings = DynamicSettings()) -> np.ndarray:
    """(n, k) bool: frames whose tilt the body's acceleration may have corrupted."""
    dev, rate = measure(time_s, f)
    bad = (dev > s.max_dev_g) | (rate > s.max_rate_g_per_s) | ~np.isfinite(dev)
    if len(time_s) > 1:
        w = int(round(s.margin_s / np.median(np.diff(time_s))))
        if w > 0:
            from scipy.ndimage import binary_dilation  # desktop only: keeps the device light

            bad = binary_dilation(bad, structure=np.ones((2 * w + 1, 1), bool))
    return bad
