#!/usr/bin/env python3
"""What the training frames can teach a run: oracle weights for `eval --weights`.

A joint that the training frames do not turn (`still_joint_degrees`) shares its parent's
skinning transform in every training frame, so no training image can tell a weight on it from
one on its parent: the run keeps the initial weights' split inside each such group of joints
(`joint_groups` in the run's model.json). This writes the weights that would be right under
that constraint: per vertex, each group's total weight from the capture's true weights,
split inside the group as the run's initial (bone heat) weights split it. `eval --weights`
on the result scores the best any learning from those training frames could do with the
initial weights' split where the frames carry no evidence.

usage: scripts/still-group-oracle.py RUN CAPTURE OUT.npy
  RUN      a finished run on CAPTURE (its model.json has joint groups when some joints are still)
  CAPTURE  a generated capture (template/weights.npy holds its true weights)
Needs numpy and scipy (scripts/requirements-cross-check.txt).
"""
import json
import sys
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree


def vertices(obj: Path) -> np.ndarray:
    with obj.open() as f:
        return np.array([[float(x) for x in line.split()[1:4]] for line in f if line.startswith("v ")])


def main() -> int:
    if len(sys.argv) != 4:
        print(__doc__, file=sys.stderr)
        return 2
    run, capture, out = Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3])
    groups = json.loads((run / "model.json").read_text())["skin_net"].get("joint_groups") or []
    initial = np.load(run / "character" / "weights.npy")
    truth = np.load(capture / "template" / "weights.npy")
    joints = truth.shape[1]
    if initial.shape[1] != joints:
        print(f"{run}: {initial.shape[1]} joints, {capture}: {joints}", file=sys.stderr)
        return 1
    if not groups:
        groups = list(range(joints))
    # The run's template is the capture's, decimated: each capture vertex takes the initial
    # weights of its nearest run vertex.
    run_vertices = vertices(run / "character" / "template.obj")
    capture_vertices = vertices(capture / "template" / "mesh.obj")
    distance, nearest = cKDTree(run_vertices).query(capture_vertices)
    # The run's prior adds the same epsilon: a group without initial weight splits evenly.
    split = initial[nearest] + 1e-6
    member = np.eye(max(groups) + 1)[np.array(groups)]  # [J, G]
    oracle = split / ((split @ member) @ member.T) * ((truth @ member) @ member.T)
    oracle /= oracle.sum(axis=1, keepdims=True)
    np.save(out, oracle.astype(np.float32))
    print(
        f"wrote {out}: {oracle.shape[0]} vertices, {joints} joints in {member.shape[1]} groups; "
        f"nearest run vertex {distance.mean() * 100:.2f} cm away on average ({distance.max() * 100:.2f} at most)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
