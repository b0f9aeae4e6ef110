"""Benchmark: bounded memory (docs/method.md#bounded-memory) on the planar 3R with many candidates.

Writes a CSV of N grasp points spread over the paper's rectangle, runs
``mag evaluate --object rectangle --candidates CSV --max-memory 2G`` in a child process and prints
its wall time and peak resident memory, then whether the joint arrays were streamed (the whole
series would need more than the budget) and the best grasp. Prints
``candidates: N, pairs: P, wall X.X s, peak memory Y.YY GiB (budget 2.00 GiB)``.

Run: python benchmarks/bench_memory.py [--candidates 100000] [--jobs 2] [--max-memory 2G]
"""

from __future__ import annotations

import argparse
import csv
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from mag import budget

ROOT = Path(__file__).resolve().parents[1]


def grid_points(n: int) -> list[tuple[float, float]]:
    """``n`` points on a regular grid inside the 1.25 x 0.5 m rectangle (object frame) [m]."""
    nx = int(np.ceil(np.sqrt(n * 2.5)))
    ny = int(np.ceil(n / nx))
    xs, ys = np.linspace(-0.6, 0.6, nx), np.linspace(-0.24, 0.24, ny)
    return [(float(x), float(y)) for x in xs for y in ys][:n]


def main() -> None:
    """Run the child and print its figures."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--candidates", type=int, default=100_000)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--max-memory", default="2G")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        cands, out = Path(tmp) / "candidates.csv", Path(tmp) / "out.csv"
        with cands.open("w", newline="") as fh:
            w = csv.writer(fh, lineterminator="\n")
            w.writerow(["rx", "ry"])
            w.writerows((repr(x), repr(y)) for x, y in grid_points(args.candidates))
        cmd = [sys.executable, "-m", "mag.cli", "evaluate", "--object", str(ROOT / "objects" / "rectangle.yaml"),
               "--candidates", str(cands), "--max-memory", args.max_memory, "--jobs", str(args.jobs),
               "--out", str(out), "--top", "1", "--quiet"]
        t0 = time.perf_counter()
        done = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if done.returncode != 0:
            sys.exit(f"mag evaluate failed ({done.returncode}): {done.stderr.strip()}")
        with out.open() as fh:
            pairs = sum(1 for _ in fh) - 1
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024  # Linux: kB
    limit = budget.parse_size(args.max_memory)
    full = budget.pair_series_bytes(args.candidates, 2, 101, 3, 3)
    print(f"whole series estimate {budget.human(full)}: {'streamed' if full > limit else 'kept'}")
    lines = done.stdout.strip().splitlines()
    print("\n".join(line for line in lines[1:4] if not line.strip().startswith("...")))
    print(f"candidates: {args.candidates}, pairs: {pairs}, wall {wall:.1f} s, peak memory "
          f"{peak / 2**30:.2f} GiB (budget {limit / 2**30:.2f} GiB)")


if __name__ == "__main__":
    main()
