"""`mocap retime --plot`: both acceleration curves with their peaks, the pairs, the keyed
curve replayed on the time map over the sensor's, and the time map with its confidence."""
from __future__ import annotations

import numpy as np

from . import pyplot


def plot_retime(path, curves, result, object_peaks_s=None, sensor_peaks_s=None) -> None:
    plt = pyplot()
    r = curves.rate_hz
    which = "eq19" if result.method == "peaks" else "sensor"
    hk = curves.key_curve(which)
    tk = curves.key_t0_s + np.arange(hk.size) / r
    tp = curves.perf_t0_s + np.arange(curves.perf.size) / r
    tm = result.time_map
    fig, ax = plt.subplots(3, 1, figsize=(11, 9), constrained_layout=True)

    ax[0].plot(tk, hk, lw=1, color="tab:blue")
    ax[0].set(title=f"keyed object ({'eq. 19 |a|' if which == 'eq19' else 'predicted sensor | |a-g| - 1 g |'})",
              xlabel="key time (s)", ylabel="g")
    ax[1].plot(tp, curves.perf, lw=1, color="tab:orange", label="sensor | |a| - 1 g | (eq. 21)")
    scale = np.percentile(curves.perf, 99) / max(np.percentile(hk, 99), 1e-9)
    ax[1].plot(tm(tk), hk * scale, lw=1, color="tab:blue", alpha=0.6, label="keyed curve on the time map (scaled)")
    ax[1].set(title="performance", xlabel="performance time (s)", ylabel="g")
    for a, pk, t, h in ((ax[0], object_peaks_s, tk, hk), (ax[1], sensor_peaks_s, tp, curves.perf)):
        if pk is not None and len(pk):
            a.plot(pk, np.interp(pk, t, h), "v", color="k", ms=6, label="peaks")
    if result.pairs is not None:
        for a_s, b_s in zip(*result.pairs):
            ax[0].axvline(a_s, color="tab:green", lw=0.6, alpha=0.6)
            ax[1].axvline(b_s, color="tab:green", lw=0.6, alpha=0.6)
    ax[1].legend(loc="upper right", fontsize=8)

    conf = np.nan_to_num(tm.confidence, nan=0.5)
    ax[2].plot(tm.src_s, tm.src_s - tm.src_s[0] + tm.dst_s[0], ":", color="grey", lw=1, label="unchanged timing")
    sc = ax[2].scatter(tm.src_s, tm.dst_s, c=conf, s=3, cmap="RdYlGn", vmin=0, vmax=1)
    if result.pairs is not None:
        ax[2].plot(*result.pairs, "o", mfc="none", color="tab:green", label="paired peaks")
    fig.colorbar(sc, ax=ax[2], label="segment confidence")
    ax[2].set(title=f"time map ({result.method})", xlabel="key time (s)", ylabel="performance time (s)")
    ax[2].legend(loc="upper left", fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)
