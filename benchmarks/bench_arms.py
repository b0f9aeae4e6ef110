"""Benchmark: general arms (Panda 7-DoF, UR5 6-DoF) carrying a box along a spatial line.

200 surface candidates, all IK branches, 101 samples. Prints per arm the pair-samples per second
of the whole evaluation, the share of its time spent in numerical IK (branch search + tracking),
and, timed in the same run, a floor: the same Pinocchio calls (frame Jacobian, forward
kinematics + frame classical acceleration, RNEA) in a bare Python loop over the evaluated states
plus one batched SVD of the Jacobians.

Run: python benchmarks/bench_arms.py [--candidates 200] [--samples 101]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

from floor import bare_pinocchio_seconds

import mag
from mag.candidates import surface_candidates
from mag.data import data_root
from mag.numerical_ik import NumericalIK
from mag.robot import load_robot_by_name_or_path


class TimedIK(NumericalIK):
    """NumericalIK that accumulates the wall time spent in it."""

    spent: float = 0.0

    def branches_many(self, robot, ees, space):  # type: ignore[override]
        """Time the parent's work."""
        t0 = time.perf_counter()
        try:
            return super().branches_many(robot, ees, space)
        finally:
            self.spent += time.perf_counter() - t0


def candidates(obj: mag.GraspObject, count: int) -> list[mag.Candidate]:
    """At least ``count`` box-surface candidates (finer pitch until there are enough), first ``count`` kept."""
    pitch = 0.1
    cands = surface_candidates(obj, pitch)
    while len(cands) < count:
        pitch *= 0.9
        cands = surface_candidates(obj, pitch)
    step = len(cands) / count
    return [dataclasses.replace(cands[int(i * step)], id=i + 1) for i in range(count)]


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
    args = parser.parse_args()
    root = data_root()
    box = mag.load_object(root / "objects" / "box.yaml")
    task = dataclasses.replace(mag.load_task(root / "tasks" / "spatial_line.yaml"), samples=args.samples)
    cands = candidates(box, args.candidates)
    for name in ("panda", "ur5"):
        robot = load_robot_by_name_or_path(name)
        ik = TimedIK()
        t0 = time.perf_counter()
        ev = mag.evaluate(robot, box, task, candidates=cands, ik=ik)
        total = time.perf_counter() - t0
        samples = int(ev.feasible.sum()) * len(ev.t)
        fl = floor(robot, ev)
        print(f"{name}: {len(cands)} candidates, {len(ev)} pairs ({int(ev.feasible.sum())} feasible), "
              f"{len(ev.t)} samples")
        print(f"  evaluation: {total:.2f} s, {samples / total:,.0f} pair-samples/s; IK share {ik.spent / total:.0%}")
        print(f"  physics after IK: {total - ik.spent:.3f} s, {samples / max(total - ik.spent, 1e-9):,.0f} "
              f"pair-samples/s")
        print(f"  floor (bare Pinocchio + batched SVD): {fl:.3f} s, {samples / fl:,.0f} pair-samples/s")
        print(f"  ratio (evaluation without IK / floor): {(total - ik.spent) / fl:.2f}")


if __name__ == "__main__":
    main()
