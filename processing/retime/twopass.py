"""Two-pass retiming: a slow take (or keyed animation) onto a natural-speed take, every
sensor like with like (docs/RETIMING.md, "Two passes").

1. Cut the natural take's idle time (acted.py).
2. Multi-channel DTW: the readings predicted from the slow side at the overall pace
   (predict.py; 5 sensors x 3 axes) against the natural take's measured ones, with a
   slope limit that allows local slowdowns from 1x to 8x (dtw.py).
3. The same again with the dynamics predicted at the local pace of the first map,
   in a corridor around its path.
4. Sub-frame: a smooth monotone map fitted by least squares (refine.py).

The map is returned both ways: u(t) on the natural take's grid, and as a TimeMap from
slow time to natural time (timemap.py), with a per-second confidence.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.signal import savgol_filter

from ..errors import MocapError
from .acted import (SETTLE_G, STILL_WINDOW_S, frozen_spans, idle_cut, idle_spans, settle_time, still_mask,
                    stop_time)
from .dtw import (DtwSettings, align, corridor_from_path, decimate_features, dtw_in_band, goes_coarse,
                  with_free_ends)
from .predict import SlowModel
from .readings import SATURATED_G
from .refine import Fit, RefineSettings, evaluate, refine
from .timemap import TimeMap, strictly_increasing

MAX_SLOWDOWN = 8.0  # the slow pass is at most this much slower locally (and at least 1x) ...
MIN_SLOWDOWN = 1.0
DTW_MAX_STEP = 127  # the DTW's step codes are int8: no slope limit above this
DTW_PENALTY = 0.002  # per non-diagonal step, g^2: keeps the pace where the readings say nothing
CORRIDOR = 12  # samples either side of the first path for the second DTW pass
PACE_SMOOTH_S = 0.5  # the first map's local pace, smoothed over this (natural seconds)
SEGMENT_S = 1.0  # confidence segments, natural seconds
LOW_CONFIDENCE_R2 = 0.5  # below this share of the readings' variance explained, the match is doubtful
MIN_SAMPLES = 16
STILL_SENSOR_G = 0.1  # rms deviation of a sensor's readings over the acted part below which it held still
MISPLACED_SHARE = 0.015  # share of the slow take's motion the map may put where the natural take stands still
# A prediction that explains less of the readings (a walk: the unmodelled pelvis, heel strikes)
# pins the map's local tempo less: its last stage then takes knots this far apart, so that the
# map follows what the readings can tell and not the prediction's errors (the shared walk 0.69 /
# 2.82 -> 0.58 / 1.51 frames; 14 of 18 held-out simulator walks' medians better, BENCHMARKS.md
# "A stiffer map where the prediction explains less"). Not for a stage-2 fit in doubt (_doubt):
# it is aligned again from other starts, and stiff, those rows' animation was worse (+1.1 deg)
LOOSE_FIT_R2 = 0.9
LOOSE_FIT_KNOT_S = 0.3
END_STILL_S = 0.25  # a take ends still when its last still stretch is at least this long (seconds)
# stillness is seen half a still window late (acted.py); on the map the slow take's lag shrinks
# by its slowdown, the natural take's does not: the natural take must have settled by then
SETTLE_LAG_S = STILL_WINDOW_S / 2
# the map's pace into a stop: the fit's, this long (natural s) before the stop; the spline
# rounds the stop's corner over ~0.2 s (0.15 s knots), which puts the rows there late
STOP_PACE_WINDOW_S = (0.5, 0.25)
PAUSE_MIN_S = 0.3  # a still stretch of the slow take this long (slow s) may be a pause of its own ...
# ... if its readings came to it at least this fast (g per natural second, from 2 SETTLE_G to
# SETTLE_G of its pose): the simulator's slow-only pauses 6.6-11.4; stretches of a 4x-8x
# motion that only look still (a raise's top, a wave's turn) 0.05-1.4
PAUSE_ENTRY_G_S = 3.0
DTW_LOWPASS = 0.0  # samples (Gaussian sigma): impacts and the unmodelled pelvis are fast, the pose is not
# A doubtful match is aligned again with both sides of the DTW low-passed this much (Gaussian
# sigma, samples): a walk's or a dribble's sharp steps can make the DTW slip a step where those
# spikes line up better than the limbs' swing. Not the default: on the shared walk, sharp
# readings place the map better (0.79 / 3.6 frames against 1.4 / 13).
RETRY_LOWPASS = 3.0
# Two fits of about the same map differ by less than this in the share of the readings'
# variance they explain (the cmu walk: 0.837 both ways); fits closer than this are as good
RETRY_MARGIN_R2 = 0.005
# ... but between the first alignment and one started elsewhere (a sensor left out of the DTW,
# the DTW low-passed) the better fit is kept from this margin on: both are refined on every
# sensor against the same readings, a different start only (78 bench rows: such a candidate was
# the better map each time it occurred, e.g. a kinds cmu walk 0.797 against 0.795, 2.6 frames p95
# against 12.6; none the other way), and the match stays in doubt if the two place the motion
# far apart (_if_ambiguous)
KEEP_MARGIN_R2 = 0.002
# A match explaining less than this share of the readings is aligned again, also with the sensor
# its fit explains worst left out of the DTW (and only there: the refinement uses every sensor).
# A walk's shin, which the skeleton predicts worst (with every heading zero it leans forward
# where it leans back, so it sees its knee's motion mirrored: its predicted dynamics correlate
# -0.14 with its measured ones on a cmu walk; BENCHMARKS.md, "The shin's prediction on a walk"),
# made the DTW slip a stride at the walk's start (BENCHMARKS.md, "A doubtful match, four ways").
DOUBT_R2 = 0.95
# ... for a natural take up to this long (seconds): each alignment costs as much as the first
# (a 10-minute take against a 40-minute slow one: 21 s -> 52 s with one more, past its 30 s budget)
SECOND_LOOK_MAX_S = 180.0
# Two such maps whose fits explain the readings about equally (within RETRY_MARGIN_R2) but that
# put the motion this far apart (natural seconds, 95th percentile) leave the match in doubt: the
# readings do not tell which stride is which (simulator walks: slipped ones 0.29-1.0 s apart,
# good ones 0.1-0.18 s)
AMBIGUOUS_S = 0.25
# A natural take too long for a second look (SECOND_LOOK_MAX_S) whose readings correlate this
# much with themselves one lag of REPEAT_LAG_S later repeats (a walk's strides): its map, shifted
# by that lag, is checked against the readings (_if_repeating). The synthetic 10-minute walk of
# the speed case (correlation about 0.9) slipped strides unseen: median 200 frames, r2 0.88.
REPEAT_CORR = 0.5
REPEAT_LAG_S = (0.4, 3.0)
# A still stretch of the slow take that is mostly frozen (acted.frozen_spans: as still as its
# pose-B hold) is a pause however gently it was entered (a slowed wave stopping at its turn)
FROZEN_PAUSE_SHARE = 0.5


@dataclass(frozen=True)
class TwoPassSettings:
    rate_hz: float = 60.0
    refine: RefineSettings = field(default_factory=RefineSettings)
    open_s: float = 0.5  # the match may start/end this far inside the natural take's acted part
    band: float = 0.3
    second_pass: bool = True
    dtw_dynamics: bool = True  # the DTW's prediction includes the dynamics at the (overall, then local) pace
    first_pass_dynamics: bool = True  # ... in the first pass too (False: gravity only, the pace is not known yet)
    corridor: int = CORRIDOR
    dtw_lowpass: float = DTW_LOWPASS  # Gaussian sigma, samples, on both sides of the DTW
    retry_lowpass: float = RETRY_LOWPASS  # a doubtful match tried again with this DTW low-pass (0: never)
    channels: str = "xyz"
    dtw_left_out: tuple = ()  # sensor indices the DTW passes do not see (the refinement still does)
    retry_without_worst: bool = True  # a doubtful match (DOUBT_R2) tried again without its worst sensor
    pin_idle: bool = False  # the DTW starts from the natural take's first idle, pinned (_idle_pin)
    retry_pinned: bool = True  # a doubtful match tried again pinned too where the natural take idles
    still_body: bool = True  # a sensor held still: the body did not accelerate, none is taken out in the fit
    corners: bool = True  # the refined map may turn a corner where the natural take leaves an idle
    # both takes ending still: the slow take's still end is held from where the natural take
    # has settled (_time_map). Right for a slow take, whose output is posed at natural frames;
    # keys keep theirs (a key file's final rest would otherwise be squeezed and its keys dropped)
    still_end_as_one: bool = True
    # the slow side's rows into a hold come at one natural instant: into the natural take's idle
    # stretches, and a pause of the slow take alone entered from speed (_time_map). Right for a
    # slow take posed at natural frames; keys keep their spacing through a hold (they enter every
    # hold "from speed" at their own pace, and collapsed they would stack on one instant), and
    # only the natural take's idle before its motion holds them back
    holds_as_one: bool = True
    # a loosely explained match's last stage on coarser knots (LOOSE_FIT_KNOT_S; 0: never). Right
    # for a slow take, whose own noise is in the prediction; keys are exact, and what they leave
    # unexplained is the natural take's (the keyed cmuiclone walk 0.12 / 9.65 -> 0.26 / 13.67 frames)
    loose_knot_s: float = LOOSE_FIT_KNOT_S
    # refinement stages: (knot spacing s, low-pass sigma s, fit each sensor's dynamics factor)
    stages: tuple = ((0.6, 0.1, False), (0.3, 0.05, False), (0.15, 0.0, True))  # "xyz": the three limb axes; "roll-free": along the bone and the rest's size


@dataclass(frozen=True)
class TwoPassResult:
    time_map: TimeMap  # slow time -> natural time
    fit: Fit  # u(t) on the natural grid, predicted readings
    t_nat: np.ndarray  # natural grid
    measured: np.ndarray  # (m, 5, 3)
    valid: np.ndarray
    before: np.ndarray  # (m, 5, 3) predicted at the overall pace, linear map (for the plot)
    confidence: float  # r^2 of the fit
    low_confidence: bool
    dtw_u: np.ndarray  # u(t) after the DTW passes
    misplaced: float = 0.0  # share of the slow take's motion mapped where the natural take stands still
    doubt: str = ""  # why the match is doubtful, for the user ("" when it is not)


def _features(f: np.ndarray, channels: str, sensors, lowpass: float = 0.0) -> np.ndarray:
    f = np.clip(f[:, sensors], -SATURATED_G, SATURATED_G)
    if lowpass > 0:
        f = gaussian_filter1d(f, lowpass, axis=0, mode="nearest")
    if channels == "roll-free":
        f = np.stack([f[..., 0], np.hypot(f[..., 1], f[..., 2])], axis=-1)
    return f.reshape(len(f), -1)


def _a_sensor_held_still(y: np.ndarray) -> bool:
    """Whether some sensor's readings (m, k, 3) barely moved: it would have read any
    acceleration of the body (the standing legs of an arm motion), so there was none, and
    taking a common one out of all sensors would only remove the moving limbs' own."""
    dev = np.sqrt(((y - y.mean(axis=0)) ** 2).sum(axis=2).mean(axis=0))
    return bool(np.any(dev < STILL_SENSOR_G))


def _slope_limit(pace: float) -> int:
    """K such that local slowdowns MIN..MAX fit within [pace/K, pace*K]."""
    return max(2, int(np.ceil(max(MAX_SLOWDOWN / pace, pace / MIN_SLOWDOWN))))


def _path_to_u(path, u_of_i, n_nat):
    """Mean slow time per natural sample along a DTW path (x: slow, y: natural)."""
    i, j = path[:, 0], path[:, 1]
    cnt = np.bincount(j, minlength=n_nat)
    s = np.bincount(j, weights=u_of_i[i], minlength=n_nat)
    have = cnt > 0
    out = np.interp(np.arange(n_nat), np.flatnonzero(have), s[have] / cnt[have])
    return out


def _local_pace(u: np.ndarray, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    w = int(round(PACE_SMOOTH_S * rate_hz)) | 1
    if len(u) > w >= 5:
        ud = savgol_filter(u, w, 2, deriv=1, delta=1 / rate_hz, mode="interp")
        udd = savgol_filter(u, w, 2, deriv=2, delta=1 / rate_hz, mode="interp")
    else:
        ud, udd = np.gradient(u, 1 / rate_hz), np.zeros_like(u)
    return np.maximum(ud, 0.0), udd


def align_twopass(model: SlowModel, t_nat: np.ndarray, y: np.ndarray, valid: np.ndarray,
                  settings: TwoPassSettings = TwoPassSettings(), sensors=None, u_start=None) -> TwoPassResult:
    """The map from the slow model's span onto natural samples (t_nat (m,), readings y (m, 5, 3)).
    `sensors`: the sensor indices to match (default all; `valid` should be False for the others);
    `u_start`: a map u(t) on t_nat already close (an earlier alignment): the DTW passes are skipped.
    A doubtful match (below DOUBT_R2, or marked low confidence) is aligned again: with its
    worst-explained sensor left out of the DTW, with the DTW low-passed (RETRY_LOWPASS), and
    both; where the natural take idles, each of those ways from its first idle pinned too
    (_idle_pin). The first is kept unless others explain more of the readings (KEEP_MARGIN_R2),
    then the best of those; if that one is marked low confidence, the best unmarked one within
    RETRY_MARGIN_R2 of it, if any. One about as good as the kept one (when that is not clearly
    better than the first, or was chosen unmarked) that places the motion far apart leaves the
    match in doubt (_if_ambiguous); a natural take too
    long for a second look is in doubt where it repeats itself and the map moved by one repeat
    fits as well (_if_repeating)."""
    first = _align_once(model, t_nat, y, valid, settings, sensors, u_start) or \
        _align_once(model, t_nat, y, valid, replace(settings, pin_idle=False), sensors, u_start)
    short = t_nat[-1] - t_nat[0] <= SECOND_LOOK_MAX_S
    if u_start is not None:
        return first
    if first.confidence >= DOUBT_R2 and not first.low_confidence:
        return first if short else _if_repeating(first, model, settings.rate_hz)
    used = list(range(first.measured.shape[1])) if sensors is None else list(sensors)
    left_out = []
    if settings.retry_without_worst and short and len(used) > 2 and not settings.dtw_left_out:
        left_out = [(_worst_explained(first, used),)]
    tries = [replace(settings, dtw_left_out=k) for k in left_out]
    lp = settings.retry_lowpass
    if lp > 0 and lp != settings.dtw_lowpass and (short or first.low_confidence):
        tries += [replace(settings, dtw_lowpass=lp, dtw_left_out=k) for k in [settings.dtw_left_out] + left_out]
    idles = settings.retry_pinned and short and not settings.pin_idle and \
        idle_spans(y[:, used], float(t_nat[0]), settings.rate_hz)
    if idles:
        # the natural take idles: each of them again from its first idle pinned, which a match
        # that slipped there need not show (a slip into the move out of pose B can spend little
        # slow motion in the idle itself: MISPLACED_SHARE then misses it, BENCHMARKS.md)
        tries += [replace(s, pin_idle=True) for s in [settings] + tries]
    others = [r for r in (_align_once(model, t_nat, y, valid, s, sensors, None) for s in tries) if r is not None]
    # the first alignment unless others explain more; then the best of those
    better = [r for r in others if r.confidence > first.confidence + KEEP_MARGIN_R2]
    best = max(better, key=lambda r: r.confidence) if better else first
    clean = [r for r in [first] + others if not r.low_confidence and r.confidence >= best.confidence - RETRY_MARGIN_R2]
    by_sign = best.low_confidence and bool(clean)
    if by_sign:
        # a fit as good (within the margin) that shows no sign of a slip is the better map: the
        # sign (slow motion in the idle) is what the readings' fit cannot see (BENCHMARKS.md)
        best = max(clean, key=lambda r: r.confidence)
    if not best.low_confidence and (by_sign or best.confidence <= first.confidence + RETRY_MARGIN_R2):
        # not clearly better than the first, or chosen by its sign: any about as good that
        # places the motion elsewhere (the first among them) leaves the match in doubt
        rivals = [r for r in [first] + others if r is not best and r.confidence >= best.confidence - RETRY_MARGIN_R2]
        best = _if_ambiguous(best, rivals, model.span)
    if not short and not best.low_confidence:
        best = _if_repeating(best, model, settings.rate_hz)
    if first.low_confidence and best is not first:
        # still marked: on other seeds the retries' maps range from 3 to 60 frames off and their
        # own signs (r², idle) do not tell those apart
        # one kept for showing no slip's sign (by_sign) may explain a little less than the first
        # (which was then marked for that sign: a lower r² than LOW_CONFIDENCE_R2 is below any unmarked one)
        how = ("which explains more" if best.confidence > first.confidence else
               "which explains about as much without slow motion where the natural take stands still")
        best = replace(best, low_confidence=True, doubt=f"{best.doubt or first.doubt}; matched again, {how}, "
                       "but the match may still have slipped")
    return best


def _period(y: np.ndarray, valid: np.ndarray, rate_hz: float) -> float | None:
    """The lag (s, within REPEAT_LAG_S) at which readings (m, 5, 3) best come back to themselves
    (the highest peak of their autocorrelation there), if they correlate at least REPEAT_CORR
    with themselves at it; None otherwise."""
    x = np.where(valid, y, 0.0).reshape(len(y), -1)
    x = x - x.mean(axis=0)
    n = len(x)
    lo, hi = int(REPEAT_LAG_S[0] * rate_hz), min(int(REPEAT_LAG_S[1] * rate_hz), n - 1)
    if hi <= lo:
        return None
    spec = np.fft.rfft(x, 1 << int(np.ceil(np.log2(2 * n))), axis=0)
    ac = np.fft.irfft((spec * spec.conj()).real.sum(axis=1))[:n]
    ac = ac / np.maximum(ac[0], 1e-12) * n / (n - np.arange(n))  # unbiased: each lag's own overlap
    a = ac[lo - 1:hi + 1]
    peaks = np.flatnonzero((a[1:-1] > a[:-2]) & (a[1:-1] >= a[2:])) + lo  # a lag the readings come back at
    if not len(peaks):
        return None
    k = int(peaks[np.argmax(ac[peaks])])
    return k / rate_hz if ac[k] >= REPEAT_CORR else None


def _if_repeating(best: TwoPassResult, model: SlowModel, rate_hz: float) -> TwoPassResult:
    """`best`, marked doubtful if its readings repeat (_period) and its map shifted by one
    repeat either way explains them about as well (RETRY_MARGIN_R2): then the readings cannot
    tell one repeat from the next, and a DTW over many of them may have slipped by whole ones."""
    lag = _period(best.measured, best.valid, rate_hz)
    if lag is None:
        return best
    t, u = best.fit.t_s, best.fit.u_s

    def r2(v):
        return evaluate(model, t, best.measured, best.valid, v, *_local_pace(v, rate_hz)).r2

    own = r2(u)
    shifted = max(r2(np.interp(t + s, t, u)) for s in (lag, -lag))
    if shifted < own - RETRY_MARGIN_R2:
        return best
    return replace(best, low_confidence=True, doubt=(
        f"the natural take repeats itself every {lag:.2f} s and the map moved by one repeat explains "
        f"its readings about as well (fit r2 {shifted:.2f} against {own:.2f}): the match may have slipped "
        "by whole repeats (steps, waves) somewhere"))


def _if_ambiguous(best: TwoPassResult, rivals, span) -> TwoPassResult:
    """`best`, marked doubtful if one of `rivals` (about as good fits) puts the motion elsewhere."""
    t = best.fit.t_s
    u = best.fit.u_s
    inside = (u > span[0] + 0.1) & (u < span[1] - 0.1)  # the ends' holds are any time
    if not inside.any():
        return best
    for other in rivals:
        apart = np.abs(np.interp(u, np.maximum.accumulate(other.fit.u_s), t) - t)[inside]
        if float(np.percentile(apart, 95)) > AMBIGUOUS_S:
            where = float(t[inside][np.argmax(apart)])
            return replace(best, low_confidence=True, doubt=(
                f"two matches explain the readings about equally well (fit r2 {best.confidence:.2f} and "
                f"{other.confidence:.2f}) but place the motion up to {60 * apart.max():.0f} frames apart; it "
                f"may have slipped a step near {where:.1f} s of the natural take"))
    return best


def _worst_explained(res: TwoPassResult, sensors) -> int:
    """The sensor whose readings the fit explains least (residual over variance)."""
    v = res.valid
    res_k = ((res.fit.predicted - res.measured) ** 2 * v).sum(axis=(0, 2))
    centred = res.measured - (res.measured * v).sum(0) / np.maximum(v.sum(0), 1)
    share = res_k / np.maximum((centred ** 2 * v).sum(axis=(0, 2)), 1e-12)
    return int(max(sensors, key=lambda k: share[k]))


def _align_once(model: SlowModel, t_nat, y, valid, settings: TwoPassSettings, sensors, u_start) -> TwoPassResult | None:
    """One alignment (DTW passes, refinement, time map); None when asked to pin (`pin_idle`) and
    there is nothing to pin (_idle_pin), which would only repeat the unpinned one."""
    sensors = list(range(y.shape[1])) if sensors is None else list(sensors)
    seen = [k for k in sensors if k not in settings.dtw_left_out]  # what the DTW passes match
    r = settings.rate_hz
    if len(t_nat) < MIN_SAMPLES or model.n < MIN_SAMPLES:
        raise MocapError(f"too little to align: {len(t_nat)} samples of the natural take's acted part and "
                         f"{model.n} of the slow side's; each needs at least {MIN_SAMPLES} "
                         f"({MIN_SAMPLES / r:.2f} s at {r:g} Hz)")
    keep = idle_cut(y[:, sensors], r)
    jn = np.flatnonzero(keep)  # natural samples the DTW sees
    m = len(jn)
    u0, u1 = model.span
    pace = (u1 - u0) * r / max(m - 1, 1)  # overall slowdown over the non-idle natural time
    K = _slope_limit(pace)
    if K > DTW_MAX_STEP:
        raise MocapError(f"the two acted parts differ too much in length to be one motion: {u1 - u0:.1f} s of the "
                         f"slow side (slow take or keyed BVH) against {(m - 1) / r:.1f} s of natural motion "
                         f"without its idle; the match follows local slowdowns of {MIN_SLOWDOWN:g}x-{MAX_SLOWDOWN:g}x")
    # slow side resampled to the natural rate at the overall pace ("prescaled")
    u_i = np.linspace(u0, u1, m)
    dtw = DtwSettings(band=settings.band, max_slope=K, penalty=DTW_PENALTY,
                      open_ends=int(round(settings.open_s * r)))
    ia = ja = 0  # where the DTW starts: (0, 0), or a pin (_idle_pin) with a straight line before it
    if settings.pin_idle and u_start is None:
        pin = None if settings.second_pass and goes_coarse(dtw, m, m) else _idle_pin(model, t_nat, y, sensors, jn, u_i, r)
        if pin is None:
            return None  # nothing to pin: the unpinned alignment, already tried
        ia, ja = pin
    ones = np.full(m, pace if settings.dtw_dynamics and settings.first_pass_dynamics else 1.0)
    x = _features(model.predict(u_i, ones, np.zeros(m)), settings.channels, seen, settings.dtw_lowpass)
    yk = _features(y[jn], settings.channels, seen, settings.dtw_lowpass)
    o = int(round(settings.open_s * r))
    if u_start is not None:
        u_k = np.asarray(u_start, float)[jn]
    elif settings.second_pass and goes_coarse(dtw, m, m):
        # a long take: the first pass on the decimated copy only; the second (corridor) pass
        # is the full-rate one (align's own corridor pass would be a third)
        f = dtw.coarse_factor
        coarse = replace(dtw, band_min=max(2, dtw.band_min // f), open_ends=-(-o // f),
                         coarse_above=np.iinfo(np.int64).max)
        cpath, _ = align(decimate_features(x, f), decimate_features(yk, f), coarse)
        mc = -(-m // f)
        u_k = np.interp(np.arange(m), np.arange(mc) * f + (f - 1) / 2,
                        _path_to_u(cpath, decimate_features(u_i[:, None], f)[:, 0], mc))
        lo, hi = corridor_from_path(cpath, f, m, m, max(settings.corridor, dtw.corridor))
    else:
        path, _ = align(x[ia:], yk[ja:], dtw)
        u_k = _path_to_u(_headed(path, ia, ja), u_i, m)
        lo, hi = corridor_from_path(path, 1, m - ia, m - ja, settings.corridor)
    if settings.second_pass and u_start is None:
        ud, udd = _local_pace(u_k, r)
        # the slow side again, each sample's dynamics at the local pace of the first map
        pace_i = np.interp(u_i, u_k, ud) if settings.dtw_dynamics else np.ones(m)
        acc_i = np.interp(u_i, u_k, udd) if settings.dtw_dynamics else np.zeros(m)
        x2 = _features(model.predict(u_i, pace_i, acc_i), settings.channels, seen, settings.dtw_lowpass)
        lo, hi = with_free_ends(lo, hi, m - ja, o, o)
        path, _ = dtw_in_band(x2[ia:], yk[ja:], lo, hi, K, o, o, normalise=False, penalty=DTW_PENALTY)
        u_k = _path_to_u(_headed(path, ia, ja), u_i, m)
    # back on the whole natural grid: idle holds the slow time
    u_all = np.interp(np.arange(len(t_nat)), jn, u_k)
    u_dtw = u_all.copy()
    ud0, udd0 = _local_pace(u_all, r)
    fit = evaluate(model, t_nat, y, valid, u_all, ud0, udd0)
    common = settings.refine.common
    if settings.still_body and _a_sensor_held_still(y[jn][:, sensors]):
        common = "none"
    idles = idle_spans(y[:, sensors], float(t_nat[0]), r)
    # where the natural take leaves an idle the map's pace jumps from the hold to the motion's:
    # a smooth map rounds that corner and runs ahead of the motion's start (BENCHMARKS.md,
    # "A corner at the onset"; corners at arrivals and stops too made more maps worse than better)
    corners = [onset for _, onset, _ in idles] if settings.corners else []
    for i, (knot_s, lowpass_s, scales) in enumerate(settings.stages):  # coarse to fine: a wide basin, then detail
        if i == len(settings.stages) - 1 and i > 0 and settings.loose_knot_s > 0 and \
                _loosely_explained(model, fit, y, sensors, r):
            knot_s = max(knot_s, settings.loose_knot_s)
        rs = RefineSettings(**{**settings.refine.__dict__, "knot_s": knot_s, "lowpass_s": lowpass_s,
                               "fit_dynamic_scale": scales and settings.refine.fit_dynamic_scale,
                               "common": common})
        fit = refine(model, t_nat, y, valid, fit.u_s, rs, corners)
    before = model.predict(np.interp(t_nat, [t_nat[0], t_nat[-1]], [u0, u1]), np.full(len(t_nat), pace),
                           np.zeros(len(t_nat)))
    ends = ((_still_end(model.f_g[:, sensors], model.u0_s, r), _still_end(y[:, sensors], float(t_nat[0]), r))
            if settings.still_end_as_one else (None, None))
    stop = _stop(model.f_g[:, sensors], model.u0_s, y[:, sensors], float(t_nat[0]), r) \
        if settings.still_end_as_one else None
    pauses = []
    if settings.holds_as_one:
        pauses = idle_spans(model.f_g[:, sensors], model.u0_s, model.rate_hz, PAUSE_MIN_S)
    else:
        idles = [s for s in idles if s[0] <= float(t_nat[0]) + 1.0 / r]  # the idle before the motion
    frozen = frozen_spans(model.f_g[:, sensors], model.u0_s, model.rate_hz, model.hold_range_g,
                          PAUSE_MIN_S) if pauses else []
    tm = _time_map(fit, model, valid, y, r, *ends, stop=stop, idles=idles, pauses=pauses,
                   nat_still=still_mask(y[:, sensors], r) if pauses else None, frozen=frozen)
    misplaced = _misplaced_motion(model, fit, y[:, sensors], sensors, r)
    doubt = _doubt(fit.r2, misplaced)
    return TwoPassResult(tm, fit, t_nat, y, valid, before, fit.r2, bool(doubt), u_dtw, misplaced, doubt)


def _headed(path: np.ndarray, ia: int, ja: int) -> np.ndarray:
    """A DTW path that started at (ia, ja), with a straight line from (0, 0) to there before it."""
    if ia == 0 and ja == 0:
        return path
    n0 = max(ia, ja) + 1
    head = np.c_[np.linspace(0, ia, n0).round(), np.linspace(0, ja, n0).round()].astype(np.int64)
    return np.r_[head[:-1], path + (ia, ja)]


def _idle_pin(model: SlowModel, t_nat, y, sensors, jn, u_i, rate_hz):
    """Where the DTW starts (slow index on u_i, index into the natural samples jn) when pinned:
    the end of what is kept of the natural take's first idle at the slow time whose readings
    come closest to the idle's pose, among those the slow take can have reached by then (up to
    MAX_SLOWDOWN times the natural take's time before the idle). The natural take's idle before
    the motion holds the motion's first pose, which the slow take reaches after its own move out
    of pose B; a walk passes near that pose every stride, and unpinned the DTW may put the
    slow take's first strides into the natural move out of pose B and match a stride later
    after the idle (simulator walks, BENCHMARKS.md). None: no idle, or too near the end."""
    spans = idle_spans(y[:, sensors], float(t_nat[0]), rate_hz)
    if not spans:
        return None
    arrival, onset, _ = spans[0]
    held = (t_nat >= arrival) & (t_nat <= onset)
    js = np.flatnonzero(held[jn])
    if not len(js):
        return None
    pose = y[held][:, sensors].mean(axis=0)
    reach = model.u0_s + MAX_SLOWDOWN * (arrival - float(t_nat[0]))
    u = model.u0_s + np.arange(model.n) / model.rate_hz
    near = u <= reach
    dist = np.sqrt(((model.f_g[near][:, sensors] - pose) ** 2).sum(axis=2).mean(axis=1))
    i_a = int(round(np.interp(u[near][np.argmin(dist)], u_i, np.arange(len(u_i)))))
    j_a = int(js[-1])
    if max(i_a, j_a) > len(u_i) - MIN_SAMPLES:
        return None
    return i_a, j_a


def _misplaced_motion(model: SlowModel, fit: Fit, y: np.ndarray, sensors, rate_hz) -> float:
    """The share of the slow take's motion (its readings' change) that the map runs through
    while the natural take idles. Both takes act the same motion, so where the natural one
    stands still the slow one stands still too (or pauses): slow motion spent there is a
    contradiction, the sign of a match that slipped (a stride or a wave matched to the idle
    before the motion). Only idle counts (still longer than an acted pause, acted.py)."""
    speed = np.linalg.norm(model.df_g[:, sensors].reshape(model.n, -1), axis=1)  # g per slow second
    total = speed.sum() / model.rate_hz
    if total <= 0:
        return 0.0
    idle = ~idle_cut(y, rate_hz)[1:]  # the middle of each idle stretch
    u = fit.u_s
    mid = np.clip(np.round((0.5 * (u[1:] + u[:-1]) - model.u0_s) * model.rate_hz).astype(int), 0, model.n - 1)
    return float(np.sum(np.abs(np.diff(u))[idle] * speed[mid[idle]]) / total)


def _loosely_explained(model: SlowModel, fit: Fit, y: np.ndarray, sensors, rate_hz) -> bool:
    """The fit explains less than LOOSE_FIT_R2 of the readings but is not in doubt: its map's
    last stage takes coarser knots (TwoPassSettings.loose_knot_s)."""
    return fit.r2 < LOOSE_FIT_R2 and not _doubt(fit.r2, _misplaced_motion(model, fit, y[:, sensors], sensors, rate_hz))


def _doubt(r2: float, misplaced: float) -> str:
    """Why the match is doubtful, in a sentence for the user (empty when it is not)."""
    if r2 < LOW_CONFIDENCE_R2:
        return (f"the slow side explains only {100 * max(r2, 0):.0f} % of the natural take's readings "
                f"(fit r2 {r2:.2f}): not the same motion, or not the rig the sensors were worn as")
    if misplaced > MISPLACED_SHARE:
        return (f"the map puts {100 * misplaced:.0f} % of the slow take's motion where the natural take stands "
                "still; the match has probably slipped (a repeated step or wave) near there")
    return ""


def _still_end(f: np.ndarray, t0: float, rate_hz: float) -> float | None:
    """Where readings (n, k, 3) from time t0 settle for good: the start of the still stretch
    they end on (None if they do not end on one at least END_STILL_S long)."""
    moving = np.flatnonzero(~still_mask(f, rate_hz))
    last = int(moving[-1]) + 1 if len(moving) else 0
    return None if len(f) - last < END_STILL_S * rate_hz else t0 + last / rate_hz


def _stop(f_slow: np.ndarray, u0: float, y: np.ndarray, t0: float, rate_hz: float):
    """(slow, natural) time where a motion that stopped from speed stops in each take, or
    None (a take not ending at rest, or a gentle settle: no jolt in the natural take,
    acted.stop_time). The slow take's jolt, slowed down, is small, and where its readings
    settle is within half a natural frame of its stop (on 14 of the simulator's 17 such
    clips; 5 frames early where the last steps slow down); the natural take rings down from
    its jolt for a few frames."""
    u_stop, t_settle = settle_time(f_slow, u0, rate_hz), settle_time(y, t0, rate_hz)
    t_stop = None if t_settle is None else stop_time(y, t0, rate_hz, t_settle)
    return None if u_stop is None or t_stop is None else (u_stop, t_stop)


def _pace_between(udot: np.ndarray, t: np.ndarray, t0: float, t1: float) -> float:
    """The map's median pace over natural times t0..t1 (0 where it has no sample)."""
    near = (t > t0) & (t < t1)
    return float(np.median(udot[near])) if near.any() else 0.0


def _unfrozen(k, frozen, p0, p1):
    """Slow time k less the frozen time (stretches `frozen` within p0..p1) passed by then."""
    out = np.asarray(k, float).copy()
    for c0, c1 in frozen:
        c0, c1 = max(c0, p0), min(c1, p1)
        if c1 > c0:
            out -= np.clip(k, c0, c1) - c0
    return out


def _through_pause(keys, dst, t, udot, p0, p1, entry_s, nat_still, holds: bool = False, frozen=()):
    """Rows dst (natural times) of slow times `keys` with the slow take's pause p0..p1 at one
    natural instant: the natural take does not pause, so the map jumps there, which the
    spline rounds (the simulator's arm-wave pairs, p95 5.7-8.0 frames, 3.9-5.2 pinned).
    Around the pause the rows keep the map's pace from
    before and after it (STOP_PACE_WINDOW_S) and meet at the mean of the two paces' instants.
    Only for a pause entered from speed (PAUSE_ENTRY_G_S): a slow stretch of a 4x motion, which
    only looks still, is not one. `holds`: instead, the rows of a still stretch that is not
    such a pause run at one pace from its arrival to its onset (the readings do not place rows
    inside a hold in both takes, nor inside a slow stretch that only looks still: the fit
    wanders there), and a pause's are left as they are. `frozen`: stretches where the slow take
    held as still as in its pose-B hold (acted.frozen_spans); where the natural take does not
    hold at all over the stretch, they are one instant of its one pace (a slow stretch that
    ends in a pause: the simulator's raises, p95 3.5-6.8 -> 1.8-3.7 frames), and a stretch
    mostly frozen is a pause, however gently entered. Where the natural take holds somewhere
    over it, the frozen part is the motion's own hold (the demo's reach), and the rows keep one
    pace."""
    a, b = STOP_PACE_WINDOW_S
    tb, ta = np.interp([p0, p1], keys, dst)
    over = (t >= tb) & (t <= ta)
    not_a_pause = dst
    if over.any() and nat_still[over].any():
        frozen = ()  # the natural take holds there too: a hold in both, not one instant
    moving = float(_unfrozen(p1, frozen, p0, p1)) - p0  # slow time in it not frozen
    mostly_frozen = moving < FROZEN_PAUSE_SHARE * (p1 - p0)
    if holds:
        inside = (keys > p0) & (keys < p1)
        not_a_pause = dst.copy()
        # at one pace through the slow time that is not frozen: a frozen stretch is one instant
        k = keys[inside] if mostly_frozen else _unfrozen(keys[inside], frozen, p0, p1)
        not_a_pause[inside] = tb + (k - p0) / ((p1 - p0) if mostly_frozen else moving) * (ta - tb)
    if over.any() and nat_still[over].mean() >= 0.5:
        return not_a_pause  # the natural take holds there too: not the slow take's pause alone
    if mostly_frozen:
        entry_s = 0.0  # the actor held still there: a pause, however gently entered
    pb, pa = _pace_between(udot, t, tb - a, tb - b), _pace_between(udot, t, ta + b, ta + a)
    if pb <= 0 or pa <= 0 or SETTLE_G * pb < PAUSE_ENTRY_G_S * max(entry_s, 1e-9):
        return not_a_pause
    if holds:
        return dst
    kb, ka = p0 - pb * a, p1 + pa * a
    tkb, tka = np.interp([kb, ka], keys, dst)
    t_p = 0.5 * (tkb + (p0 - kb) / pb + tka - (ka - p1) / pa)
    out = dst.copy()
    m = (keys >= kb) & (keys < p0)
    out[m] = np.minimum(tkb + (keys[m] - kb) / pb, t_p)
    out[(keys >= p0) & (keys <= p1)] = t_p
    m = (keys > p1) & (keys <= ka)
    out[m] = np.maximum(tka - (ka - keys[m]) / pa, t_p)
    return np.maximum.accumulate(out)


def _time_map(fit: Fit, model: SlowModel, valid, y, rate_hz, slow_end_s=None, nat_end_s=None, stop=None,
              idles=(), pauses=(), nat_still=None, frozen=()) -> TimeMap:
    """Slow time -> natural time, one row per slow sample the natural take reaches: each at
    the FIRST natural time the map reaches it (where the natural take idles, the slow pose
    waits, and the idle belongs after the motion it follows), with a confidence per natural
    second (the share of the readings' variance the fit explains there). When both takes end
    still (from `slow_end_s` and `nat_end_s` on), and the natural take has settled by the time
    the map reaches the slow one's still end, the slow take's rows from there follow the map's
    pace into it (STOP_PACE_WINDOW_S) up to where the natural take has settled, and are held
    there (the map through two still ends is arbitrary; spread over the natural take's rest it
    would put the end of the motion late, at one instant early where a gentle end creeps on).
    A slow take that only looks still (a gentle end at 4x-8x) while the natural take still
    moves keeps its map, up to where the natural take settles. A motion that stopped from speed (`stop`: its stop in both takes, _stop) is
    pinned there instead: the slow take's rest is at the first of the natural stop and the
    time the map reaches the slow one (the spline rounds the stop's corner, late), and no
    row before it is later than the map's pace into the stop (STOP_PACE_WINDOW_S) allows.
    Where the natural take idles (`idles`: its arrival into each idle stretch and its onset
    after it, acted.idle_spans), the slow take is at one pose: what the map reaches after the
    arrival comes at the onset or later (the fit, which the idle does not pin, creeps through
    a gentle start: up to 1.8 s early on a simulator walk), and the rows just after the onset
    no earlier than the map's pace after it allows back from there. A pause of the slow take alone
    (`pauses`: its still stretches, acted.idle_spans, entered from speed) is one natural
    instant (_through_pause), unless the natural take (`nat_still`, per natural sample) holds
    over most of where the fit puts it."""
    u0, u1 = model.span
    ucm = np.maximum.accumulate(np.clip(fit.u_s, u0, u1))
    t = fit.t_s
    seg_nat = np.floor((t - t[0]) / SEGMENT_S).astype(int)
    res = ((fit.predicted - y) ** 2 * valid).reshape(len(y), -1).sum(1)
    yc = y - (y * valid).sum(0) / np.maximum(valid.sum(0), 1)
    tot = ((yc ** 2) * valid).reshape(len(y), -1).sum(1)
    k = seg_nat.max() + 1
    rs, ts = np.bincount(seg_nat, res, k), np.bincount(seg_nat, tot, k)
    conf_nat = np.clip(1.0 - rs / np.maximum(ts, 1e-9), 0.0, 1.0)[seg_nat]
    keys = np.arange(ucm[0], ucm[-1] + 1e-9, 1.0 / rate_hz)
    i = np.clip(np.searchsorted(ucm, keys, side="left"), 1, len(t) - 1)
    du = ucm[i] - ucm[i - 1]
    w = np.where(du > 0, (keys - ucm[i - 1]) / np.where(du > 0, du, 1.0), 1.0)
    dst = t[i - 1] + np.clip(w, 0.0, 1.0) * (t[i] - t[i - 1])
    dst[keys <= ucm[0]] = t[0]
    a, b = STOP_PACE_WINDOW_S
    for arrival, onset, _ in idles:
        held = keys > float(np.interp(arrival, t, ucm))
        dst = np.where(held, np.maximum(dst, onset), dst)
        # out of the idle, the rows follow the map's pace 0.25-0.5 s after the onset back to it:
        # the spline rounds the corner from the hold to the motion's pace, early there
        pace = _pace_between(fit.udot, t, onset + b, onset + a)
        if pace > 0:
            k_a = float(np.interp(onset + a, t, ucm))
            first = held & (keys < k_a)
            dst = np.where(first, np.maximum(dst, onset + a - (k_a - keys) / pace), dst)
    if len(pauses) and nat_still is None:
        nat_still = still_mask(y, rate_hz)
    for holds in (True, False):  # the holds at one pace first, then the pauses at one instant
        for p0, p1, entry_s in pauses:
            dst = _through_pause(keys, dst, t, fit.udot, p0, p1, entry_s, nat_still, holds, frozen)
    if stop is not None:
        t_end = min(float(np.interp(stop[0], keys, dst)), stop[1])
        dst = np.where(keys > stop[0], t_end, np.minimum(dst, t_end))
        pace = _pace_between(fit.udot, t, t_end - a, t_end - b)
        if pace > 0:  # the rows before the stop: no later than that pace back from it
            last = (keys <= stop[0]) & (keys >= stop[0] - pace * a)
            dst = np.where(last, np.minimum(dst, t_end - (stop[0] - keys) / pace), dst)
    elif slow_end_s is not None and nat_end_s is not None and slow_end_s < keys[-1]:
        t_end = float(np.interp(slow_end_s, keys, dst))
        tail = keys > slow_end_s
        if nat_end_s <= t_end + SETTLE_LAG_S:
            # both have settled: the slow take's rest follows the map's pace into it up to where
            # the natural take has settled (a gentle end creeps on below the still test, which
            # the slowed take passes earlier in the motion: one instant put it up to 29 frames early)
            pace = _pace_between(fit.udot, t, t_end - a, t_end - b)
            end = max(nat_end_s + SETTLE_LAG_S, t_end)
            dst[tail] = np.minimum(t_end + (keys[tail] - slow_end_s) / pace, end) if pace > 0 else t_end
        else:
            dst[tail] = np.minimum(dst[tail], nat_end_s + SETTLE_LAG_S)
    return TimeMap(strictly_increasing(keys, 1e-9), strictly_increasing(dst, 1e-6), conf_nat[i])
