"""Benchmark: general arms (Panda 7-DoF, UR5 6-DoF, xarm7 7-DoF) carrying a box along a spatial line.

mag's default candidates for each arm (``--candidates N``: N on a finer surface grid), all IK branches, 101
samples. For each arm it times the whole evaluation
(`mag.evaluate`, with ``--jobs`` processes) with collisions on and off, interleaved in one run (on,
off, on, off, ...), and, after each evaluation with collisions on, the floor of benchmarks/floor.py at
its evaluated states: one batched RNEA (``pin.rneaInParallel``, ``--jobs`` threads), one batched SVD
of the Jacobians, and one batched EAIK call where EAIK applies (UR5, Panda). It prints, per arm,
``<arm>: total X.XX s, total/floor Y.YY`` (collisions on), ``<arm>: collisions on/off Z.ZZ`` and
``<arm>: per pair-sample: X us (floor Y us)``, ``<arm>: measures on/off M.MM`` (with and without the
manipulability measures beside MAG, off by default; collisions on), and, last, ``worst total/floor (panda, ur5): Y.YY``.

Each arm is evaluated ``--repeat`` times (3) each way, as a planner ranks again and again in one
process; the fastest evaluation of each kind and the fastest floor give the figures, and every run's
time is printed.

Run: python benchmarks/bench_arms.py [--candidates 200] [--samples 101] [--jobs 1] [--arms panda,ur5,xarm7]
[--repeat 3]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import numpy as np
from floor import Floor, evaluation_floor

import mag
from mag.exceptions import TaskError
from mag.inputs.candidates import surface_candidates
from mag.inputs.data import data_root
from mag.inputs.gripper import default_rolls, finger_depth
from mag.inputs.robot import IKKind, load_robot_by_name_or_path
from mag.physics.ik import choose_ik, solver_for


def candidates(obj: mag.GraspObject, count: int, robot: mag.Robot | None = None) -> list[mag.Candidate]:
    """``count`` box-surface candidates spread evenly over a fine enough grid (the pitch shrunk until there
    are enough), built as mag's defaults are for ``robot``: the tool point at its gripper's finger depth
    inside the surface and each point's rolls kept together (no gripper: on the surface, one roll)."""
    gripper = None if robot is None else robot.gripper
    depth, rolls = finger_depth(gripper), default_rolls(gripper)
    points = -(-count // rolls)
    pitch = 0.1
    cands = surface_candidates(obj, pitch, depth=depth, rolls=rolls)
    while len(cands) < points * rolls:
        pitch *= 0.9
        cands = surface_candidates(obj, pitch, depth=depth, rolls=rolls)
    step = len(cands) // rolls / points
    picked = [cands[int(i * step) * rolls + k] for i in range(points) for k in range(rolls)][:count]
    return [dataclasses.replace(c, id=i + 1) for i, c in enumerate(picked)]


def timed(robot: mag.Robot, box: mag.GraspObject, task: mag.Task, cands: list[mag.Candidate] | None, solver: object,
          jobs: int, collisions: bool, measures: bool = False) -> tuple[float, mag.Evaluation]:
    """Seconds of one evaluation and its result (``measures``: the manipulability measures beside MAG)."""
    t0 = time.perf_counter()
    ev = mag.evaluate(robot, box, task, candidates=cands, ik=solver, jobs=jobs, collisions=collisions,
                      measures=measures)
    return time.perf_counter() - t0, ev


def bench_arm(name: str, args: argparse.Namespace, box: mag.GraspObject, task: mag.Task) -> float | None:
    """Evaluate one arm with collisions on and off, interleaved; print its lines; return total/floor (None when
    no pair is feasible: there is no state to time the floor at)."""
    robot = load_robot_by_name_or_path(name, mag.RobotOptions(ik=IKKind(args.ik)))
    cands = candidates(box, args.candidates, robot) if args.candidates > 0 else None
    choice = choose_ik(robot)
    solver = solver_for(robot)
    on, off, floors, bare = [], [], [], []
    for _ in range(args.repeat):
        try:
            seconds, ev = timed(robot, box, task, cands, solver, args.jobs, True)
        except TaskError as exc:
            print(f"  {name}: skipped, {exc}")
            return None
        on.append(seconds)
        floors.append(evaluation_floor(robot, ev, range(6), solver, threads=args.jobs))
        off.append(timed(robot, box, task, cands, solver, args.jobs, False)[0])
        bare.append(timed(robot, box, task, cands, solver, args.jobs, True, measures=True)[0])  # measures asked for
    total, fl = min(on), min(floors, key=lambda x: x.total)
    pair_samples = int(ev.feasible.sum()) * len(ev.t)
    print(f"  {name}: IK {choice.kind.value} ({choice.why})")
    print(f"  {len(np.unique(ev.ids))} candidates, {len(ev)} pairs ({int(ev.feasible.sum())} feasible), "
          f"{len(ev.t)} samples, "
          f"jobs {args.jobs}: {pair_samples / total:,.0f} pair-samples/s")
    print(f"  floor {floor_parts(fl)}")
    print(f"  runs, collisions on: {', '.join(f'{x:.2f}' for x in on)} s; off: {', '.join(f'{x:.2f}' for x in off)} s"
          " (the first in a fresh process for the first arm)")
    print(f"{name}: total {total:.2f} s, total/floor {total / fl.total:.2f}")
    print(f"{name}: collisions on/off {total / min(off):.2f}")
    print(f"{name}: measures on/off {min(bare) / total:.2f}")
    us, floor_us = 1e6 * total / pair_samples, 1e6 * fl.total / pair_samples
    print(f"{name}: per pair-sample: {us:.2f} us (floor {floor_us:.2f} us)")
    return total / fl.total


def floor_parts(fl: Floor) -> str:
    """The floor's parts, for the log."""
    return (f"{fl.total:.3f} s: RNEA {1e3 * fl.rnea:.1f} ms ({fl.states} states), SVD {1e3 * fl.svd:.1f} ms, "
            f"EAIK {1e3 * fl.eaik:.1f} ms ({fl.poses} poses)")


def main() -> None:
    """Run and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--candidates", type=int, default=0,
                        help="0: mag's default candidates for each arm; N: N candidates on a finer surface grid")
    parser.add_argument("--samples", type=int, default=101)
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--arms", default="panda,ur5,xarm7")
    parser.add_argument("--ik", default="auto", help="auto, eaik or numerical")
    parser.add_argument("--repeat", type=int, default=int(os.environ.get("MAG_BENCH_REPEAT", "5")),
                        help="evaluations per arm and kind; the fastest evaluations and the fastest floor are reported")
    args = parser.parse_args()
    # As the mag command and its workers do; a planner embedding mag calls it once (mag/allocator.py).
    print(f"  allocator tuned: {'yes' if mag.tune_allocator() else 'no (not glibc)'}")
    root = data_root()
    box = mag.load_object(root / "objects" / "box.yaml")
    task = dataclasses.replace(mag.load_task(root / "tasks" / "spatial_line.yaml"), samples=args.samples)
    ratios = {name: bench_arm(name, args, box, task) for name in args.arms.split(",")}
    worst = [r for a in ("panda", "ur5") if (r := ratios.get(a)) is not None]
    if worst:
        print(f"worst total/floor (panda, ur5): {np.max(worst):.2f}")


if __name__ == "__main__":
    main()
