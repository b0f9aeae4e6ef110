"""Benchmark: the paper case (three objects, default candidates, both branches, 101 samples).

Prints the pair-samples per second of the whole evaluation and, timed in the same run, the floor of
benchmarks/floor.py at the evaluated states: one batched RNEA (``pin.rneaInParallel``, one thread)
and one batched numpy SVD of the task-row Jacobians (the paper's 3R has no EAIK call). The last line
is the ratio evaluation time / floor time.

Run: python benchmarks/bench_paper.py [--repeat N]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from floor import Floor, rnea_seconds, svd_seconds, task_jacobians

import mag
from mag.inputs.data import PAPER_OBJECTS, paper_object, paper_robot, paper_task


def time_evaluation(robot, objects, task) -> tuple[float, int, list[mag.Evaluation]]:
    """Seconds for evaluating every object, pair-samples with physics, and the results."""
    t0 = time.perf_counter()
    results = [mag.evaluate(robot, obj, task) for obj in objects]
    elapsed = time.perf_counter() - t0
    samples = sum(int(ev.feasible.sum()) * len(ev.t) for ev in results)
    return elapsed, samples, results


def time_floor(robot: mag.Robot, results: list[mag.Evaluation]) -> Floor:
    """The floor at the evaluated states of every object: one batched RNEA and one batched SVD of the
    task-row (x, y, theta) Jacobians over all of them."""
    def stacked(field: str) -> np.ndarray:
        return np.concatenate([getattr(ev, field)[ev.feasible].reshape(-1, robot.nv) for ev in results])

    q, qd, qdd = stacked("q"), stacked("qd"), stacked("qdd")
    rnea, tau = rnea_seconds(robot.model, q, qd, qdd)
    svd = svd_seconds(task_jacobians(robot.model, robot.data, robot.ee_frame_id, q, [0, 1, 5]))
    return Floor(rnea, svd, 0.0, len(q), 0, tau)


def main() -> None:
    """Run and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=int(os.environ.get("MAG_BENCH_REPEAT", "3")),
                        help="runs; the fastest is reported (default 3, or $MAG_BENCH_REPEAT)")
    args = parser.parse_args()
    robot = mag.load_robot(paper_robot())
    task = mag.load_task(paper_task())
    objects = [mag.load_object(paper_object(n)) for n in PAPER_OBJECTS]
    best_eval, best_floor, samples = np.inf, np.inf, 0
    for _ in range(args.repeat):
        elapsed, samples, results = time_evaluation(robot, objects, task)
        best_eval = min(best_eval, elapsed)
        best_floor = min(best_floor, time_floor(robot, results).total)
    print(f"pair-samples: {samples} (3 objects, both branches, {len(task.sample().t)} samples)")
    print(f"evaluation: {best_eval:.3f} s, {samples / best_eval:,.0f} pair-samples/s")
    print(f"floor (batched RNEA + batched SVD): {best_floor:.3f} s, {samples / best_floor:,.0f} pair-samples/s")
    print(f"ratio: {best_eval / best_floor:.2f}")


if __name__ == "__main__":
    main()
