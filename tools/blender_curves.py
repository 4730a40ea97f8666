"""docs/img/blender_import.png: the four renders of tools/blender_figures.py above the curves the
add-on keys as custom properties (from `mocap take-info`, the same JSON), with its markers.
Main venv:  .venv/bin/python tools/blender_curves.py TAKE/ docs/img"""
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

take, out = Path(sys.argv[1]), Path(sys.argv[2])
with tempfile.TemporaryDirectory() as d:
    subprocess.run([sys.executable, "-m", "processing.cli", "take-info", str(take), "-o", f"{d}/i.json"], check=True)
    info = json.loads(Path(f"{d}/i.json").read_text())
frames = 1 + np.arange(info["frames"])
fig = plt.figure(figsize=(10, 7.5))
for i in range(4):
    ax = fig.add_subplot(3, 4, 1 + i)
    ax.imshow(plt.imread(out / f"_import_{i}.png")[40:330, 120:380])
    ax.set_axis_off()
ax1, ax2 = fig.add_subplot(3, 1, 2), fig.add_subplot(3, 1, 3)
for s in info["sensors"]:
    label = f"{s['sensor']} {s['bone']}"
    ax1.plot(frames, s["accel_minus_1g"], lw=0.8, label=label)
    ax2.plot(frames, s["elevation_deg"], lw=0.8, label=label)
m = info["markers"]
for name, t in (("pose A", m["pose_a"][0]), ("pose B", m["pose_b"][0]), ("motion start", m["motion_start"])):
    f = 1 + (t - info["bvh_t0_s"]) * info["fps"]
    for ax in (ax1, ax2):
        ax.axvline(f, color="k", lw=0.6, ls="--")
    ax1.text(f + 3, ax1.get_ylim()[1] * 0.8, name, fontsize=8)
ax1.set_ylabel("|a| - 1 g (g)")
ax2.set_ylabel("elevation (°)")
ax2.set_xlabel("scene frame")
ax1.legend(fontsize=7, ncol=5, loc="lower left")
fig.tight_layout()
fig.savefig(out / "blender_import.png", dpi=80)
print(out / "blender_import.png")
