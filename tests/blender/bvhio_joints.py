"""Run with the MAIN venv (bvhio is in its test extra): every joint's world position in a BVH,
as bvhio computes it, at the given frames -> JSON {joint: [[x, y, z], ...]} (file units/axes).

    python bvhio_joints.py take.bvh 0,10,20 out.json
"""
import json
import sys

import bvhio

path, frames, out = sys.argv[1], [int(f) for f in sys.argv[2].split(",")], sys.argv[3]
root = bvhio.readAsHierarchy(path)
joints = [j for j, _, _ in root.layout()]
pos = {j.Name: [] for j in joints}
for f in frames:
    root.loadPose(f)
    for j in joints:
        pos[j.Name].append(list(j.PositionWorld))
with open(out, "w") as fh:
    json.dump(pos, fh)
