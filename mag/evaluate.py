"""The orchestrator: score every (grasp candidate, IK branch) pair along a task (spec sections 5-7)."""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from mag import budget
from mag.candidates import Candidate, default_candidates
from mag.exceptions import TaskError, UsageError
from mag.ik import IKSolver, solver_for
from mag.indices import LcOption
from mag.objects import GraspObject, load_object
from mag.results import Evaluation
from mag.robot import Robot, load_robot_by_name_or_path
from mag.scoring import Weights, mag_index, normalise_over_pairs, parse_weights, time_average
from mag.series import actuator_limits, pair_series
from mag.task import Task, TaskSpace, load_task


def _expect(value: object, types: tuple[type, ...], argument: str, what: str) -> None:
    if not isinstance(value, types) or isinstance(value, bool):
        raise UsageError(f"got {type(value).__name__} {str(value)[:60]!r}; expected {what}", field=argument)


def _as_robot(robot: Robot | str | Path) -> Robot:
    _expect(robot, (Robot, str, Path), "robot", "a Robot, a URDF path or a robot name")
    return robot if isinstance(robot, Robot) else load_robot_by_name_or_path(robot)


def _as_object(obj: GraspObject | str | Path) -> GraspObject:
    _expect(obj, (GraspObject, str, Path), "obj", "a GraspObject or an object YAML path")
    return obj if isinstance(obj, GraspObject) else load_object(obj)


def _as_task(task: Task | str | Path) -> Task:
    _expect(task, (Task, str, Path), "task", "a Task or a task YAML path")
    return task if isinstance(task, Task) else load_task(task)


def check_candidates(candidates: object) -> tuple[Candidate, ...]:
    """A tuple of :class:`Candidate` from a sequence of them (UsageError naming the bad item otherwise)."""
    if isinstance(candidates, (str, bytes)) or not hasattr(candidates, "__iter__"):
        raise UsageError(f"got {type(candidates).__name__}; expected a sequence of Candidate", field="candidates")
    out = tuple(candidates)  # type: ignore[call-overload]
    for i, c in enumerate(out):
        if not isinstance(c, Candidate):
            raise UsageError(f"got {type(c).__name__}; expected a Candidate", field=f"candidates[{i}]")
    return out


def _branch_bound(robot: Robot, solver: object) -> int:
    """Most IK branches a solver returns per candidate (for the memory estimate)."""
    bound = getattr(solver, "max_branches", None)
    if isinstance(bound, int) and bound > 0:
        return bound
    names = getattr(solver, "names", None)
    return len(names) if isinstance(names, (tuple, list)) and names else 8


def check_lc(lc: LcOption | str) -> LcOption:
    """Validate the characteristic length option."""
    if isinstance(lc, bool) or not isinstance(lc, (str, int, float, np.floating, np.integer)):
        raise UsageError(f"got {lc!r}; expected a positive length in m or 'unit'", field="lc")
    if isinstance(lc, str):
        if lc.strip().lower() == "unit":
            return "unit"
        try:
            lc = float(lc)
        except ValueError:
            raise UsageError(f"got {lc!r}; expected a positive length in m or 'unit'", field="lc") from None
    if not np.isfinite(lc) or lc <= 0:
        raise UsageError(f"got {lc!r}; expected a positive length in m or 'unit'", field="lc")
    return float(lc)


def evaluate(
    robot: Robot | str | Path,
    obj: GraspObject | str | Path,
    task: Task | str | Path,
    *,
    candidates: Sequence[Candidate] | None = None,
    weights: str | Weights | tuple[float, float, float] = "default",
    lc: LcOption = 1.0,
    ik: IKSolver | None = None,
    reject_saturated: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> Evaluation:
    """Score every (candidate, branch) pair of an arm carrying an object along a task.

    Args:
        robot: A loaded :class:`~mag.robot.Robot`, a URDF path (sidecar next to it) or a robot name.
        obj: A :class:`~mag.objects.GraspObject` or an object YAML path.
        task: A :class:`~mag.task.Task` or a task YAML path.
        candidates: Grasp candidates (default: the spec's grid at 0.1 m pitch).
        weights: Preset name (default, static, kinematic, dynamic), ``"W1,W2,W3"`` or a 3-tuple.
        lc: Characteristic length Lc in [m] for the grasp-matrix normalisation, or ``"unit"``.
        ik: IK solver (default: the one the robot's sidecar names).
        reject_saturated: Make pairs whose peak torque or speed exceeds the URDF effort or velocity
            limit infeasible (they are always flagged ``saturated``).
        progress: Called as ``progress(done, total)`` while candidates are solved.

    Returns:
        An :class:`~mag.results.Evaluation` with C, D, R and MAG per pair.

    Raises:
        UsageError: bad weights, Lc, or an empty candidate list.
        TaskError: the task needs more joints than the arm has, or no pair is feasible.
        MagError: any input file problem.
    """
    w = parse_weights(weights)
    lc = check_lc(lc)
    robot, obj, task = _as_robot(robot), _as_object(obj), _as_task(task)
    cands = check_candidates(candidates) if candidates is not None \
        else default_candidates(obj, task.space is TaskSpace.SPATIAL)
    if not cands:
        raise UsageError("empty candidate list; expected at least one grasp candidate", field="candidates")
    space = task.space
    m = len(space.rows)
    if robot.nv < m:
        raise TaskError(f"a {space.value} task constrains {m} task-space rows but {robot.name} has {robot.nv} "
                        f"joints; expected an arm with at least {m}", source=task.source or task.name)
    if robot.task_space is TaskSpace.PLANAR and space is TaskSpace.SPATIAL:
        raise TaskError(f"{robot.name} works in the x-y plane (its sidecar says task_space: planar); expected a "
                        "planar task", source=task.source or task.name, field="space")
    solver = ik if ik is not None else solver_for(robot)
    branches = _branch_bound(robot, solver)
    budget.check(budget.pair_series_bytes(len(cands), branches, int(task.samples), robot.nq, robot.nv),
                 f"{len(cands)} candidates x {branches} IK branches x {task.samples} samples",
                 source=task.source or task.name)
    path = task.sample()
    series = pair_series(robot, obj, path, cands, solver, space, task.gravity, lc=lc, progress=progress)
    reasons = series.reasons.astype(object)
    limits = actuator_limits(robot, series.tau, series.qd, series.feasible)
    if reject_saturated:
        sat = limits.saturated & series.feasible
        reasons[sat] = limits.reasons[sat]
    feasible = reasons == ""
    if not feasible.any():
        common = Counter(r.split(" at t")[0] for r in reasons).most_common(1)[0][0]
        raise TaskError(f"no (candidate, branch) pair is feasible along the task ({len(feasible)} pairs; most "
                        f"common reason: {common}); expected a task inside the arm's workspace",
                        source=task.source or task.name)
    d, p = normalise_over_pairs(np.nan_to_num(series.D), np.nan_to_num(series.P), feasible)
    C = np.where(feasible, time_average(np.nan_to_num(series.CN), path.t), np.nan)
    D = time_average(d, path.t)
    R = time_average(p, path.t)
    picked = [cands[i] for i in series.candidate_index]
    return Evaluation(
        robot=robot.name,
        object_name=obj.name,
        task=task.name,
        weights=w,
        lc=lc,
        t=path.t,
        ids=np.array([c.id for c in picked], dtype=np.int64),
        is_com=np.array([c.is_com for c in picked], dtype=bool),
        r_p=np.array([c.r_p for c in picked]).reshape(len(picked), 3),
        R_g=np.array([c.R_g for c in picked]).reshape(len(picked), 3, 3),
        branches=series.branches,
        feasible=feasible,
        reasons=reasons.astype(str),
        C=C,
        D=D,
        R=R,
        MAG=mag_index(C, D, R, w),
        q=series.q,
        qd=series.qd,
        qdd=series.qdd,
        tau=series.tau,
        CN=series.CN,
        Dm=series.D,
        P=series.P,
        joint_names=tuple(robot.joint_names),
        max_tau_ratio=limits.max_tau_ratio,
        max_qd_ratio=limits.max_qd_ratio,
        saturated=limits.saturated,
    )
