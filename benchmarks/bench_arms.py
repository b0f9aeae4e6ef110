"""Benchmark: general arms (Panda 7-DoF, UR5 6-DoF, xarm7 7-DoF) carrying a box along a spatial line.

200 surface candidates, all IK branches, 101 samples. For each arm it times the whole evaluation
(`mag.evaluate`, with ``--jobs`` processes) and, in the same run, a floor: bare Pinocchio physics at
the evaluated states (frame Jacobian, forward kinematics + frame classical acceleration, RNEA, in a
Python loop), one batched SVD of the Jacobians, plus one batched EAIK call per evaluated sample
where EAIK applies (UR5, Panda). It prints, per arm,
``<arm>: total X.XX s, total/floor Y.YY`` and, last, ``worst total/floor (panda, ur5): Y.YY``.

Each arm is evaluated ``--repeat`` times (3), as a planner ranks again and again in one process; the
fastest evaluation and the fastest floor give the figures, and every run's time is printed.

Run: python benchmarks/bench_arms.py [--candidates 200] [--samples 101] [--jobs 1] [--arms panda,ur5,xarm7]
[--repeat 3]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
from floor import bare_pinocchio_seconds

import mag
from mag.inputs.candidates import surface_candidates
from mag.inputs.data import data_root
from mag.inputs.robot import IKKind, load_robot_by_name_or_path
from mag.physics.ik import EAIKSolver, choose_ik, solver_for
from mag.physics.ik.eaik_ik import base_frame_poses
from mag.physics.kinematics import ee_trajectories


def candidates(obj: mag.GraspObject, count: int) -> list[mag.Candidate]:
    """At least ``count`` box-surface candidates (finer pitch until there are enough), first ``count`` kept."""
    pitch = 0.1
    cands = surface_candidates(obj, pitch)
    while len(cands) < count:
        pitch *= 0.9
        cands = surface_candidates(obj, pitch)
    step = len(cands) / count
    return [dataclasses.replace(cands[int(i * step)], id=i + 1) for i in range(count)]


def eaik_floor(robot: mag.Robot, solver: EAIKSolver, ev: mag.Evaluation, task: mag.Task,
               cands: list[mag.Candidate]) -> float:
    """Seconds of one batched EAIK call over every evaluated (feasible pair, sample) pose."""
    f = ev.feasible
    index = {c.id: i for i, c in enumerate(cands)}
    picked = [cands[index[int(i)]] for i in ev.ids[f]]
    poses = base_frame_poses(robot, ee_trajectories(task.sample(), picked)).reshape(-1, 4, 4)
    eaik_robot = solver.chain.solver(0.0)
    listed = list(poses)
    t0 = time.perf_counter()
    eaik_robot.calculate_IK_batched(listed, 1)
    return time.perf_counter() - t0


def floor(robot: mag.Robot, ev: mag.Evaluation) -> float:
    """Seconds for the bare Pinocchio calls at the evaluated states plus one batched SVD."""
    f = ev.feasible
    q = ev.q[f].reshape(-1, robot.nq)
    qd = ev.qd[f].reshape(-1, robot.nv)
    qdd = ev.qdd[f].reshape(-1, robot.nv)
    return bare_pinocchio_seconds(robot.model, robot.data, robot.ee_frame_id, q, qd, qdd, list(range(6)))


def main() -> None:
    """Run and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--candidates", type=int, default=200)
    parser.add_argument("--samples", type=int, default=101)
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--arms", default="panda,ur5,xarm7")
    parser.add_argument("--ik", default="auto", help="auto, eaik or numerical")
    parser.add_argument("--repeat", type=int, default=3,
                        help="evaluations per arm; the fastest evaluation and the fastest floor are reported")
    args = parser.parse_args()
    # As the mag command and its workers do; a planner embedding mag calls it once (mag/allocator.py).
    print(f"  allocator tuned: {'yes' if mag.tune_allocator() else 'no (not glibc)'}")
    root = data_root()
    box = mag.load_object(root / "objects" / "box.yaml")
    task = dataclasses.replace(mag.load_task(root / "tasks" / "spatial_line.yaml"), samples=args.samples)
    cands = candidates(box, args.candidates)
    ratios = {}
    for name in args.arms.split(","):
        robot = load_robot_by_name_or_path(name, mag.RobotOptions(ik=IKKind(args.ik)))
        choice = choose_ik(robot)
        solver = solver_for(robot)
        totals, floors = [], []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            ev = mag.evaluate(robot, box, task, candidates=cands, ik=solver, jobs=args.jobs)
            totals.append(time.perf_counter() - t0)
            fl = floor(robot, ev)
            if isinstance(solver, EAIKSolver):
                fl += eaik_floor(robot, solver, ev, task, cands)
            floors.append(fl)
        total, fl = min(totals), min(floors)
        samples = int(ev.feasible.sum()) * len(ev.t)
        ratios[name] = total / fl
        print(f"  {name}: IK {choice.kind.value} ({choice.why})")
        print(f"  {len(cands)} candidates, {len(ev)} pairs ({int(ev.feasible.sum())} feasible), {len(ev.t)} samples, "
              f"jobs {args.jobs}: {samples / total:,.0f} pair-samples/s; floor {fl:.3f} s")
        print(f"  runs: {', '.join(f'{x:.2f}' for x in totals)} s (the first in a fresh process for the first arm)")
        print(f"{name}: total {total:.2f} s, total/floor {total / fl:.2f}")
    worst = [ratios[a] for a in ("panda", "ur5") if a in ratios]
    if worst:
        print(f"worst total/floor (panda, ur5): {np.max(worst):.2f}")


if __name__ == "__main__":
    main()
