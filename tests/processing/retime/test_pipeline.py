"""End to end on synthetic cases with a known time warp (conftest.py)."""
import dataclasses

import numpy as np
import pytest

from processing.errors import MocapError
from processing.retime.keys import object_path_from_keys
from hypothesis import given, settings, strategies as st

from processing.retime.pipeline import Curves, RetimeSettings, make_curves, retime, sensor_smooth_s

from retime_synth import make_case, with_still_tail


def run(case, settings=RetimeSettings(), given=None):
    path = object_path_from_keys(case.anim, "hand", settings.rate_hz)
    curves = make_curves(path.position, path.t0_s, path.unit_m, path.up, case.sensor_t, case.sensor_f,
                         settings.rate_hz, sensor_smooth_s(path.key_times, settings))
    res = retime(curves, settings, given)
    return res, np.abs(res.time_map(case.key_s) - case.true_s) * 60  # frames at 60 fps


@pytest.mark.parametrize("seed, a, scale", [(0, (0.2, -0.1, 0.05), 1.1), (1, (-0.3, 0.1, 0.0), 0.9)])
def test_dtw_returns_keys_to_their_true_times(seed, a, scale):
    res, err = run(make_case(seed=seed, a=a, scale=scale))
    assert np.median(err) < 1.5 and np.percentile(err, 95) < 5
    assert np.all(np.diff(res.time_map.dst_s) > 0)
    assert np.nanmin(res.time_map.confidence) >= 0


def test_unchanged_timing_stays_put(case):
    _, err = run(make_case(a=(0.0, 0.0, 0.0), scale=1.0))
    assert np.median(err) < 1.0


def test_anchored_dtw_passes_through_the_given_pairs(case):
    pairs = (np.array([2.0]), np.array([float(np.interp(2.0, case.key_s, case.true_s))]))
    res, err = run(case, RetimeSettings(anchor_peaks=True), given=pairs)
    assert res.time_map(pairs[0])[0] == pytest.approx(pairs[1][0], abs=1.5 / 60)
    assert np.median(err) < 1.5


def test_the_thesis_method_with_correct_peaks_is_exact_at_them(case):
    obj = np.array([1.0, 2.5, 4.0, 6.0])
    sen = np.interp(obj, case.key_s, case.true_s)
    res, err = run(case, RetimeSettings(method="peaks"), given=(obj, sen))
    assert np.allclose(res.time_map(obj), sen)
    assert np.median(err) < 10  # linear between peaks: the warp's curvature is lost


def test_thesis_method_unpairable_and_outside_messages(case):
    with pytest.raises(MocapError, match="cannot pair peaks"):
        run(case, RetimeSettings(method="peaks"), given=(np.array([1.0, 2.0]), np.array([1.0])))
    with pytest.raises(MocapError, match=r"^keys outside the performance: the keys' 0.00-\d+\.\d+ s map to -"):
        run(case, RetimeSettings(method="peaks"), given=(np.array([2.0]), np.array([0.5])))


def test_unknown_method():
    with pytest.raises(MocapError, match="retime method 'best'"):
        run(make_case(), dataclasses.replace(RetimeSettings(), method="best"))


def test_a_knock_on_the_sensor_breaks_strict_pairing_but_not_dtw():
    """The thesis's own failure case (§7): an extra peak from hitting the sensor."""
    c = make_case()
    knock = (c.sensor_t > 3.0) & (c.sensor_t < 3.05)
    c.sensor_f[knock] += [1.5, -0.8, 0.6]
    _, err = run(c)
    assert np.median(err) < 1.5
    with pytest.raises(MocapError, match="cannot pair peaks"):
        run(c, RetimeSettings(method="peaks"))


@given(seed=st.integers(0, 10_000))
@settings(max_examples=8, deadline=None)
def test_the_map_is_strictly_increasing_whatever_the_curves(seed):
    rng = np.random.default_rng(seed)
    n, m = rng.integers(40, 300, 2)
    key_h, perf_h = np.abs(rng.normal(size=n)) * rng.uniform(0.01, 5), np.abs(rng.normal(size=m))
    curves = Curves(60.0, 0.0, key_h, key_h, 1.0, perf_h)
    try:
        res = retime(curves)
    except MocapError as e:  # only "no path in the band" is an acceptable refusal
        assert "no path inside the band" in str(e)
        return
    t = np.linspace(0, (n - 1) / 60, 50)
    assert np.all(np.diff(res.time_map(t)) > 0)
    assert res.time_map.dst_s[0] >= 1.0 - 1e-9 and res.time_map.dst_s[-1] <= 1.0 + (m - 1) / 60 + 1e-9


def test_retiming_imports_neither_plotting_nor_dtaidistance():
    import subprocess
    import sys
    code = ("import sys; import processing.retime.pipeline, processing.retime.apply, processing.commands.retime; "
            "bad = [m for m in ('matplotlib', 'dtaidistance') if m in sys.modules]; print(bad); sys.exit(bool(bad))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_keys_from_a_slow_motion_capture_retime_to_real_time():
    """The thesis's workflow: act slowly for orientation, retime to a real-time pass. The
    keys run 4x slower overall, beyond the slope limit unless the pace is taken out first."""
    c = make_case(scale=4.0, key_step=0.4)
    path = object_path_from_keys(c.anim, "hand", 60)
    pace = (c.sensor_t[-1] - c.sensor_t[0]) / (path.key_times[-1] - path.key_times[0])
    for prescale in (True, False):
        s = RetimeSettings(prescale=prescale)
        curves = make_curves(path.position, path.t0_s, 1.0, path.up, c.sensor_t, c.sensor_f, 60,
                             sensor_smooth_s(path.key_times, s, pace))
        if prescale:
            err = np.abs(retime(curves, s).time_map(c.key_s) - c.true_s) * 60
            assert np.median(err) < 3 and np.percentile(err, 95) < 10
        else:
            with pytest.raises(MocapError, match="no path inside the band"):
                retime(curves, s)


def test_saturated_samples_cap_both_curves_at_the_rail():
    """Issue 14 point 8: what a +-2 g sensor can report is min(|f|, rail), whatever its
    orientation; with the performance's saturated frames given, both curves are capped there."""
    from processing.retime.performance import saturated
    from processing.retime.pipeline import RAIL_EXCESS_G

    c = make_case(noise_g=0.0)
    f = np.clip(c.sensor_f, -2.0, 2.0)  # the strokes reach 4 g: some axes clip
    sat = saturated(f).any(axis=1)
    assert 0.005 < sat.mean() < 0.5
    path = object_path_from_keys(c.anim, "hand", 60.0)
    args = (path.position, path.t0_s, path.unit_m, path.up, c.sensor_t, f, 60.0)
    raw, capped = make_curves(*args), make_curves(*args, sensor_saturated=sat)
    assert raw.perf_signed.max() > RAIL_EXCESS_G and capped.perf_signed.max() <= RAIL_EXCESS_G + 1e-12
    assert capped.key_signed.max() <= RAIL_EXCESS_G + 1e-12 and raw.key_signed.max() > RAIL_EXCESS_G
    below = raw.perf_signed < RAIL_EXCESS_G
    assert np.array_equal(capped.perf_signed[below], raw.perf_signed[below])  # nothing else changes
    assert capped.perf_weight is None
    weighted = make_curves(*args, sensor_saturated=sat, saturation="cap+weight")
    assert weighted.perf_weight.min() == 0.0 and np.median(weighted.perf_weight) == 1.0


@pytest.mark.parametrize("seed, a, scale", [(3, (0.25, -0.1, 0.0), 1.15), (0, (0.2, -0.1, 0.05), 1.1)])
def test_held_ends_time_the_first_and_last_dense_keys(seed, a, scale):
    """Dense keys (every frame of an animation): the keyed curve extended by its held end
    poses (curves_for), so the keys' ends are matched inside both curves, not at their edges."""
    from processing.retime.performance import Performance
    from processing.retime.pipeline import curves_for

    c = make_case(seed=seed, a=a, scale=scale, key_step=1 / 30)
    path = object_path_from_keys(c.anim, "hand", 60.0)
    perf = Performance(c.sensor_t, c.sensor_f, "s3")
    ends = {}
    for hold in (0.0, 0.5):
        s = RetimeSettings(key_hold_s=hold, hold="always")
        curves = curves_for(path, perf, s)
        assert len(curves.key_sensor) == len(path.position) + 2 * int(round(60 * hold))
        err = (retime(curves, s).time_map(c.key_s) - c.true_s) * 60
        ends[hold] = max(abs(err[0]), abs(err[-1]))
        assert np.median(np.abs(err)) < 1.5
    # without the hold the free end slides inwards (4 frames on these warps)
    assert ends[0.5] < 3.0 and ends[0.5] < 0.7 * ends[0.0]
    # sparse keys (every 0.1 s) are not extended: measured worse there (docs/BENCHMARKS.md)
    sparse = make_case(seed=seed, a=a, scale=scale)
    sp = object_path_from_keys(sparse.anim, "hand", 60.0)
    assert len(curves_for(sp, perf, RetimeSettings()).key_sensor) == len(sp.position)


def _resting_keys(c, rest_s: float, step: float = 1 / 30):
    """The case's keys followed by `rest_s` of keys holding the last pose (every `step` s), and
    their true times (the rest runs at the performance's pace)."""
    from processing.retime.keys import Channel, KeyedAnimation

    k = np.arange(1, int(round(rest_s / step)) + 1) * step
    times = np.r_[c.key_s, c.key_s[-1] + k]
    chans = {name: Channel(times, np.r_[ch.values, np.repeat(ch.values[-1], k.size)], "cubic")
             for name, ch in c.anim.objects["hand"].items()}
    return KeyedAnimation({"hand": chans}, unit_m=1.0, up="z"), times, np.r_[c.true_s, c.true_s[-1] + k]


def test_the_last_dense_key_lands_on_time_whatever_follows_it():
    """Issue 14 point 8: the end of the map. Dense keys (every 1/30 s) ending in motion, the
    performance resting 0.3 s past them: the last key's end is held (by the rest measured) and
    lands within 3 frames, where without a held end it comes about 4 frames early. Where the
    performance ends with the keys, moving, or where the keys already rest to the
    performance's end (a take's own animation), no pose is held at the end: a held pose there
    squeezed the last keys 19-31 frames early."""
    from processing.retime.performance import Performance
    from processing.retime.pipeline import curves_for

    c = make_case(seed=3, a=(0.25, -0.1, 0.0), scale=1.15, key_step=1 / 30)
    path = object_path_from_keys(c.anim, "hand", 60.0)
    perf = Performance(c.sensor_t, c.sensor_f, "s3")
    anim, rest_keys, rest_true = _resting_keys(c, 0.3)
    rest_path = object_path_from_keys(anim, "hand", 60.0)
    cases = {"rest after": (path, perf, c.key_s, c.true_s),
             "ends moving": (path, perf.cut(perf.span[0], c.true_s[-1] + 0.02), c.key_s, c.true_s),
             "keys rest to the end": (rest_path, perf, rest_keys, rest_true)}
    for name, (p, pf, keys, true) in cases.items():
        last = {}
        for how in ("still", "never", "always"):
            s = RetimeSettings(hold=how)
            curves = curves_for(p, pf, s)
            held_after = len(curves.key_sensor) - len(p.position) - int(round((p.t0_s - curves.key_t0_s) * 60))
            if how == "still":
                assert (held_after > 0) == (name == "rest after"), (name, held_after)
            tm = retime(curves, s).time_map
            # the map (and its CSV) covers the keys, not the held poses the match ran on
            assert tm.src_s[0] == pytest.approx(p.t0_s) and tm.src_s[-1] == pytest.approx(p.t0_s + (len(p.position) - 1) / 60)
            err = (tm(keys) - true) * 60
            last[how] = abs(err[-1])
            assert np.median(np.abs(err)) < 1.5, (name, how)
        assert last["still"] < 3.0, (name, last)
        if name == "rest after":
            assert last["still"] < 0.75 * last["never"], last
        else:
            assert last["always"] > 10.0, (name, last)  # why an end is not held there


def test_held_ends_must_be_known():
    c = make_case(key_step=1 / 30)
    path = object_path_from_keys(c.anim, "hand", 60.0)
    with pytest.raises(MocapError, match="held ends 'sometimes': expected one of still, always, never"):
        make_curves(path.position, path.t0_s, 1.0, path.up, c.sensor_t, c.sensor_f, 60.0,
                    key_hold_s=0.5, hold="sometimes")


@pytest.mark.parametrize("seed, a, scale, key_rest_s", [(5, (0.15, 0.1, -0.05), 1.0, 0.0),
                                                        (7, (0.3, -0.15, 0.0), 0.95, 0.6)])
def test_sparse_keys_stay_on_the_motion_when_the_actor_stands_on_past_open(seed, a, scale, key_rest_s):
    """The actor stood still 2.3 s after the motion (longer than --open, 0.5 s), the keys end
    with the motion or rest 0.6 s after it: the keys were matched whole with their end free only
    --open into the performance, so the last ones were drawn across the tail (the last motion
    key 106 and 44 frames late here, the median 39 frames off on the first). The rest beyond
    the keys' own is cut (ends.matched_span): the keys time as on the same take ending 0.3 s
    after the motion, and the resting keys after the motion's end stay at the motion's end."""
    from processing.retime.performance import Performance
    from processing.retime.pipeline import curves_for

    c = make_case(seed=seed, a=a, scale=scale, T=5.0)
    anim, keys, true = _resting_keys(c, key_rest_s, 0.1) if key_rest_s else (c.anim, c.key_s, c.true_s)
    path = object_path_from_keys(anim, "hand", 60.0)
    motion = keys <= c.key_s[-1] + 1e-9
    errs = {}
    for tail in (0.0, 2.0):
        t = with_still_tail(c, tail, seed) if tail else c
        s = RetimeSettings()
        tm = retime(curves_for(path, Performance(t.sensor_t, t.sensor_f, "s1"), s), s).time_map
        errs[tail] = (tm(keys) - true) * 60
        assert np.all(np.diff(tm.dst_s) > 0)
    long, short = np.abs(errs[2.0]), np.abs(errs[0.0])
    assert np.median(long[motion]) < 1.5 and np.percentile(long[motion], 95) < 5
    assert long[motion][-1] < short[motion][-1] + 2.0 and long[motion][-1] < 12.0
    assert long[-1] < 15.0  # a resting key is still where the motion ended, give or take its rest
