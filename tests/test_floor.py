"""The benchmarks' floor (benchmarks/floor.py) is computed from the real libraries, at mag's evaluated states.

No timing is asserted here (speed belongs in the benchmarks): only that every part of the floor ran,
over the states and poses mag must have handled, and that its results are Pinocchio's and EAIK's.
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROOT

import mag
from mag.inputs.robot import load_robot_by_name_or_path
from mag.physics.ik import EAIKSolver, solver_for
from mag.physics.ik.eaik_ik import q_to_angles

sys.path.insert(0, str(ROOT / "benchmarks"))
import bench_arms  # noqa: E402
import floor  # noqa: E402


def _small(name: str, box: mag.GraspObject, spatial_task: mag.Task) -> tuple[mag.Robot, object, mag.Evaluation]:
    """An arm, its solver and a small evaluation of the bench_arms task (6 candidates, 11 samples)."""
    robot = load_robot_by_name_or_path(name)
    solver = solver_for(robot)
    task = dataclasses.replace(spatial_task, samples=11)
    ev = mag.evaluate(robot, box, task, candidates=bench_arms.candidates(box, 6, robot), ik=solver, collisions=False)
    assert ev.feasible.any()
    return robot, solver, ev


@pytest.fixture(scope="module")
def ur5(box, spatial_task):
    return _small("ur5", box, spatial_task)


@pytest.fixture(scope="module")
def panda(box, spatial_task):
    return _small("panda", box, spatial_task)


def test_floor_parts_all_ran_over_every_evaluated_state(ur5):
    """Each part of the floor took time, over every feasible pair-sample and each feasible candidate's poses."""
    robot, solver, ev = ur5
    fl = floor.evaluation_floor(robot, ev, range(6), solver)
    assert fl.rnea > 0 and fl.svd > 0 and fl.eaik > 0 and fl.total == fl.rnea + fl.svd + fl.eaik
    assert fl.states == int(ev.feasible.sum()) * len(ev.t)
    assert fl.poses == len(np.unique(ev.ids[ev.feasible])) * len(ev.t)  # a 6R candidate's branches share its IK


def test_floor_torques_are_pinocchio_rnea(ur5):
    """The floor's batched torques equal pin.rnea at the evaluated states, to 1e-9."""
    robot, solver, ev = ur5
    fl = floor.evaluation_floor(robot, ev, range(6), solver)
    q, qd, qdd = (x[ev.feasible].reshape(-1, x.shape[-1]) for x in (ev.q, ev.qd, ev.qdd))
    data = robot.model.createData()
    for k in np.linspace(0, len(q) - 1, 7).astype(int):
        np.testing.assert_allclose(fl.tau[k], pin.rnea(robot.model, data, q[k], qd[k], qdd[k]), rtol=0, atol=1e-9)


def test_floor_rnea_on_the_paper_arm(arm, paper_results):
    """On the 3R's paper states too the batched RNEA is pin.rnea, and it covers each object's feasible states."""
    ev = paper_results["rectangle"]
    fl = floor.evaluation_floor(arm, ev, [0, 1, 5])
    q, qd, qdd = (x[ev.feasible].reshape(-1, arm.nv) for x in (ev.q, ev.qd, ev.qdd))
    assert fl.states == len(q) and fl.eaik == 0.0 and fl.poses == 0
    data = arm.model.createData()
    for k in (0, len(q) // 2, len(q) - 1):
        np.testing.assert_allclose(fl.tau[k], pin.rnea(arm.model, data, q[k], qd[k], qdd[k]), rtol=0, atol=1e-9)


def _solved_states(robot: mag.Robot, solver: EAIKSolver, ev: mag.Evaluation, per_candidate: bool) -> float:
    """Largest distance [rad] from each evaluated state to the nearest solution of the floor's EAIK call."""
    work = floor.eaik_work(robot, solver, ev)
    _, solutions = floor.eaik_seconds(work)
    rows = np.flatnonzero(ev.feasible)
    if per_candidate:
        _, first = np.unique(ev.ids[rows], return_index=True)
        pose_of = {int(i): j for j, i in enumerate(ev.ids[rows][np.sort(first)])}
    worst, K = 0.0, len(ev.t)
    for n, r in enumerate(rows):
        angles = q_to_angles(solver.chain, ev.q[r])
        block = pose_of[int(ev.ids[r])] if per_candidate else n
        for k in (0, K // 2, K - 1):
            Q = np.array(solutions[0][block * K + k].Q, dtype=float)
            if solver.chain.locked is not None:
                Q[:, solver.chain.locked] = angles[k, solver.chain.locked]
            gap = np.abs(np.angle(np.exp(1j * (Q - angles[k]))))
            worst = max(worst, float(gap.max(axis=1).min()))
    return worst


def test_floor_eaik_solves_the_evaluated_ur5_poses(ur5):
    """The floor's batched EAIK call solves the poses mag tracked: each UR5 state is one of its solutions."""
    robot, solver, ev = ur5
    assert _solved_states(robot, solver, ev, per_candidate=True) < 1e-6


def test_floor_eaik_solves_the_evaluated_panda_poses(panda):
    """A Panda pair's poses, reduced at its held joint 7, are solved by the floor's call: the states are solutions."""
    robot, solver, ev = panda
    assert isinstance(solver, EAIKSolver) and solver.chain.end_locked
    fl = floor.evaluation_floor(robot, ev, range(6), solver)
    assert fl.eaik > 0 and fl.poses == fl.states == int(ev.feasible.sum()) * len(ev.t)
    assert _solved_states(robot, solver, ev, per_candidate=False) < 1e-6


def test_bare_pinocchio_seconds_is_positive(ur5):
    """The kept interface times the batched RNEA and SVD parts (both ran)."""
    robot, _, ev = ur5
    q, qd, qdd = (x[ev.feasible].reshape(-1, x.shape[-1]) for x in (ev.q, ev.qd, ev.qdd))
    assert floor.bare_pinocchio_seconds(robot.model, robot.data, robot.ee_frame_id, q, qd, qdd, range(6)) > 0
