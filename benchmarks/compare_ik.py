"""Compare the numerical IK of two source trees on xarm7: time, branches and scores on the same candidates.

Each tree runs in its own process (``PYTHONPATH=<tree>``) on the first N of the benchmark's box
candidates (as ``bench_arms.py`` builds them, 101 samples, one process), with its numerical IK
(``mag.physics.ik.solver_for``, or ``mag.numerical_ik.NumericalIK`` in releases before mag/physics/ik/). It prints
each tree's time, then the candidates whose branch sets at t = 0 differ (as many branches, and
the same start within 1e-6 rad in every joint for each branch name both trees report a path for:
a branch lost along the path keeps no q), the pairs whose feasibility differs, and the largest C, D,
R differences over the pairs feasible in both.

Run: python benchmarks/compare_ik.py OLD_TREE NEW_TREE [--candidates 50] [--arm xarm7]
(an old release as a tree: ``git worktree add /tmp/old_mag d9d38fd``).
"""

from __future__ import annotations

import argparse
import os
import pickle
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

WORKER = r'''
import dataclasses, pickle, sys, time
import numpy as np
import mag
from mag.inputs.candidates import surface_candidates
from mag.inputs.data import data_root
from mag.inputs.robot import load_robot_by_name_or_path
n, arm, out = int(sys.argv[1]), sys.argv[2], sys.argv[3]
box = mag.load_object(data_root() / "objects" / "box.yaml")
task = dataclasses.replace(mag.load_task(data_root() / "tasks" / "spatial_line.yaml"), samples=101)
pitch = 0.1
cands = surface_candidates(box, pitch)
while len(cands) < 200:
    pitch *= 0.9
    cands = surface_candidates(box, pitch)
step = len(cands) / 200
cands = [dataclasses.replace(cands[int(i * step)], id=i + 1) for i in range(200)][:n]
robot = load_robot_by_name_or_path(arm)
try:
    from mag.physics.ik import solver_for
    ik = solver_for(robot)
except ImportError:
    from mag.numerical_ik import NumericalIK
    ik = NumericalIK()
t0 = time.perf_counter()
ev = mag.evaluate(robot, box, task, candidates=cands, ik=ik)
seconds = time.perf_counter() - t0
pickle.dump({"seconds": seconds, **{k: np.asarray(getattr(ev, k))
             for k in ("ids", "branches", "feasible", "q", "C", "D", "R")}}, open(out, "wb"))
'''


def run(tree: Path, n: int, arm: str, out: Path) -> dict:
    """The evaluation of ``tree`` (its own process), as arrays."""
    env = dict(os.environ, PYTHONPATH=str(tree.resolve()))
    # run from the output's folder: the current directory would come first on sys.path
    subprocess.run([sys.executable, "-c", WORKER, str(n), arm, str(out)], env=env, check=True, cwd=out.parent)
    with open(out, "rb") as fh:
        return pickle.load(fh)


def main() -> None:
    """Run both trees and print the comparison."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", type=Path)
    parser.add_argument("new", type=Path)
    parser.add_argument("--candidates", type=int, default=50)
    parser.add_argument("--arm", default="xarm7")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        a = run(args.old, args.candidates, args.arm, Path(tmp) / "old.pkl")
        b = run(args.new, args.candidates, args.arm, Path(tmp) / "new.pkl")
    print(f"old: {a['seconds']:.2f} s, {len(a['ids'])} pairs ({int(a['feasible'].sum())} feasible)")
    print(f"new: {b['seconds']:.2f} s, {len(b['ids'])} pairs ({int(b['feasible'].sum())} feasible); "
          f"speed-up {a['seconds'] / b['seconds']:.1f}x")
    differ = []
    for c in sorted(set(a["ids"].tolist()) | set(b["ids"].tolist())):
        qa, qb = a["q"][a["ids"] == c, 0], b["q"][b["ids"] == c, 0]  # branches b1, b2, ... in q(0) order
        both = np.isfinite(qa).all(axis=1) & np.isfinite(qb).all(axis=1) if len(qa) == len(qb) else None
        same = both is not None and bool(np.all(np.abs(qa[both] - qb[both]) < 1e-6))
        if not same:
            differ.append(c)
    print(f"candidates whose branches differ: {len(differ)} of {args.candidates} {differ}")
    keys_a = {(int(i), str(n)): k for k, (i, n) in enumerate(zip(a["ids"], a["branches"], strict=True))}
    keys_b = {(int(i), str(n)): k for k, (i, n) in enumerate(zip(b["ids"], b["branches"], strict=True))}
    common = [(keys_a[k], keys_b[k]) for k in keys_a if k in keys_b and k[0] not in differ]
    ia = np.array([i for i, _ in common], dtype=int)
    ib = np.array([j for _, j in common], dtype=int)
    fa, fb = a["feasible"][ia], b["feasible"][ib]
    print(f"pairs of the other candidates: {len(common)}, feasibility differs for {int((fa != fb).sum())}")
    both = fa & fb
    for key in ("C", "D", "R"):
        gap = np.abs(a[key][ia][both] - b[key][ib][both])
        print(f"  max |{key} old - {key} new| over {int(both.sum())} pairs feasible in both: "
              f"{gap.max() if gap.size else 0.0:.3g}")


if __name__ == "__main__":
    main()
