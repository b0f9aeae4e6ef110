"""Benchmark: two Panda arms carrying a long box (scenes/two_panda_box.yaml), 60 candidates.

Prints the tuples ranked per second, and the share of the time spent in per-arm physics (IK,
rates, RNEA: computed once per arm, candidate and branch) versus the combination of the arms'
series into tuples (enumeration, stacked grasp matrices, normalisation, MAG), for both
load-sharing models.

Run: python benchmarks/bench_coop.py [--candidates 60]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import mag.coop as coop
from mag.inputs.candidates import surface_candidates
from mag.inputs.data import data_root
from mag.inputs.scene import load_scene


def main() -> None:
    """Run and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--candidates", type=int, default=60)
    args = parser.parse_args()
    scene = load_scene(data_root() / "scenes" / "two_panda_box.yaml")
    pitch = 0.1
    cands = surface_candidates(scene.object, pitch)
    while len(cands) < args.candidates:
        pitch *= 0.9
        cands = surface_candidates(scene.object, pitch)
    step = len(cands) / args.candidates
    cands = tuple(dataclasses.replace(cands[int(i * step)], id=i + 1) for i in range(args.candidates))
    scene = dataclasses.replace(scene, candidates=cands, max_tuples=None)

    spent = {"physics": 0.0}
    original = coop.pair_series

    def timed(*a, **k):
        t0 = time.perf_counter()
        try:
            return original(*a, **k)
        finally:
            spent["physics"] += time.perf_counter() - t0

    coop.pair_series = timed
    try:
        for sharing in ("equal", "min-norm"):
            spent["physics"] = 0.0
            t0 = time.perf_counter()
            ev = coop.evaluate_scene(scene, load_sharing=sharing)
            total = time.perf_counter() - t0
            combine = total - spent["physics"]
            n_feasible = int(ev.feasible.sum())
            print(f"{sharing}: {len(cands)} candidates, {len(ev)} tuples ({n_feasible} feasible), {total:.2f} s")
            print(f"  tuples ranked per second: {len(ev) / total:,.0f} (combination alone: "
                  f"{len(ev) / max(combine, 1e-9):,.0f})")
            print(f"  per-arm physics {spent['physics']:.2f} s ({spent['physics'] / total:.0%}), "
                  f"combination {combine:.3f} s ({combine / total:.0%})")
    finally:
        coop.pair_series = original


if __name__ == "__main__":
    main()
