"""Benchmark: the paper case (three objects, default candidates, both branches, 101 samples).

Prints the pair-samples per second of the whole evaluation and, timed in the same run, a floor:
the same number of bare Pinocchio calls (frame Jacobian, forward kinematics + frame classical
acceleration, RNEA) in a Python loop plus one batched numpy SVD over the same Jacobians. The last
line is the ratio evaluation time / floor time.

Run: python benchmarks/bench_paper.py [--repeat N]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from floor import bare_pinocchio_seconds

import mag
from mag.inputs.data import PAPER_OBJECTS, paper_object, paper_robot, paper_task


def time_evaluation(robot, objects, task) -> tuple[float, int, list[mag.Evaluation]]:
    """Seconds for evaluating every object, pair-samples with physics, and the results."""
    t0 = time.perf_counter()
    results = [mag.evaluate(robot, obj, task) for obj in objects]
    elapsed = time.perf_counter() - t0
    samples = sum(int(ev.feasible.sum()) * len(ev.t) for ev in results)
    return elapsed, samples, results


def time_floor(robot, results: list[mag.Evaluation]) -> float:
    """Seconds for the bare Pinocchio calls at the same states, plus one batched SVD."""
    states = [(ev.q[i], ev.qd[i], ev.qdd[i]) for ev in results for i in np.flatnonzero(ev.feasible)]
    q = np.concatenate([s[0] for s in states])
    qd = np.concatenate([s[1] for s in states])
    qdd = np.concatenate([s[2] for s in states])
    return bare_pinocchio_seconds(robot.model, robot.data, robot.ee_frame_id, q, qd, qdd, [0, 1, 5])


def main() -> None:
    """Run and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs; the fastest is reported")
    args = parser.parse_args()
    robot = mag.load_robot(paper_robot())
    task = mag.load_task(paper_task())
    objects = [mag.load_object(paper_object(n)) for n in PAPER_OBJECTS]
    best_eval, best_floor, samples = np.inf, np.inf, 0
    for _ in range(args.repeat):
        elapsed, samples, results = time_evaluation(robot, objects, task)
        best_eval = min(best_eval, elapsed)
        best_floor = min(best_floor, time_floor(robot, results))
    print(f"pair-samples: {samples} (3 objects, both branches, {len(task.sample().t)} samples)")
    print(f"evaluation: {best_eval:.3f} s, {samples / best_eval:,.0f} pair-samples/s")
    print(f"floor (bare Pinocchio + batched SVD): {best_floor:.3f} s, {samples / best_floor:,.0f} pair-samples/s")
    print(f"ratio: {best_eval / best_floor:.2f}")


if __name__ == "__main__":
    main()
