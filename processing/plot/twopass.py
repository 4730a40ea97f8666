"""`mocap retime SLOW --take NATURAL --plot`: every sensor's measured natural readings with
the slow side's prediction before (played at the overall pace) and after the match, and
the time map with its confidence."""
from __future__ import annotations

import numpy as np

from . import pyplot

AXIS_COLORS = ("tab:red", "tab:green", "tab:blue")


def plot_twopass(path, match, sensors=None, title: str = "") -> None:
    plt = pyplot()
    sensors = list(range(match.measured.shape[1])) if sensors is None else list(sensors)
    n = len(sensors)
    fig, ax = plt.subplots(n + 1, 2, figsize=(14, 2.2 * (n + 1)), constrained_layout=True, squeeze=False)
    t = match.t_nat
    y = np.where(match.valid, match.measured, np.nan)
    for row, k in enumerate(sensors):
        for col, (pred, what) in enumerate(((match.before, "before: slow take at its overall pace"),
                                            (match.fit.predicted, "after: on the time map"))):
            a = ax[row, col]
            for c in range(3):
                a.plot(t, y[:, k, c], color=AXIS_COLORS[c], lw=1.2, label=f"measured {'xyz'[c]}" if row == 0 else None)
                a.plot(t, pred[:, k, c], color=AXIS_COLORS[c], lw=0.8, ls="--", alpha=0.8,
                       label=f"predicted {'xyz'[c]}" if row == 0 else None)
            a.set(ylabel=f"s{k + 1} (g)")
            if row == 0:
                a.set_title(what)
                a.legend(loc="upper right", fontsize=7, ncol=2)
    tm = match.time_map
    a = ax[n, 0]
    a.plot(tm.src_s, tm.src_s - tm.src_s[0] + tm.dst_s[0], ":", color="grey", lw=1, label="unchanged timing")
    sc = a.scatter(tm.src_s, tm.dst_s, c=np.nan_to_num(tm.confidence, nan=0.5), s=3, cmap="RdYlGn", vmin=0, vmax=1)
    fig.colorbar(sc, ax=a, label="confidence")
    a.set(title="time map", xlabel="slow take time (s)", ylabel="natural take time (s)")
    a.legend(loc="upper left", fontsize=8)
    a = ax[n, 1]
    a.plot(match.fit.t_s, match.fit.udot, lw=1)
    a.set(title="local slowdown of the slow pass (du/dt)", xlabel="natural take time (s)", ylabel="x")
    if title:
        fig.suptitle(title)
    fig.savefig(path, dpi=100)
    plt.close(fig)
