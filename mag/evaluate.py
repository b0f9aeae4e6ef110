"""The orchestrator: score every (grasp candidate, IK branch) pair along a task (docs/method.md#overview)."""

from __future__ import annotations

import os
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag import budget
from mag.candidates import Candidate, as_candidates, default_candidates
from mag.exceptions import TaskError, UsageError
from mag.ik import IKSolver, solver_for
from mag.indices import LcOption
from mag.objects import GraspObject, load_object
from mag.results import Evaluation
from mag.robot import Robot, load_robot_by_name_or_path
from mag.scoring import Weights, mag_index, normalise_over_pairs, parse_weights, time_average
from mag.series import SeriesJob, actuator_limits, pair_series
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


def branch_bound(robot: Robot, solver: object) -> int:
    """Most IK branches ``solver`` returns per candidate, for the memory estimate: its ``max_branches``
    (analytic 3R: 2, EAIK: 16, numerical: its cap), else the number of its branch names, else 8."""
    bound = getattr(solver, "max_branches", None)
    if isinstance(bound, int) and bound > 0:
        return bound
    names = getattr(solver, "names", None)
    return len(names) if isinstance(names, (tuple, list)) and names else 8


def _sample_count(task: Task) -> int:
    """K of a task without sampling it (a LineTask and a SampledTask say; any other task is sampled)."""
    k = getattr(task, "samples", None)
    return int(k) if isinstance(k, (int, np.integer)) and not isinstance(k, bool) else len(task.sample().t)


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


def check_jobs(jobs: int | None) -> int:
    """Worker processes: a positive integer, or None for every core of the machine."""
    if jobs is None:
        return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))
    if isinstance(jobs, bool) or not isinstance(jobs, int | np.integer) or jobs < 1:
        raise UsageError(f"got {jobs!r}; expected a positive number of processes (or None: all cores)", field="jobs")
    return int(jobs)


def evaluate(
    robot: Robot | str | Path,
    obj: GraspObject | str | Path,
    task: Task | str | Path,
    *,
    candidates: Sequence[Candidate] | Sequence[pin.SE3] | NDArray[np.float64] | None = None,
    weights: str | Weights | tuple[float, float, float] = "default",
    lc: LcOption = 1.0,
    ik: IKSolver | None = None,
    reject_saturated: bool = False,
    progress: Callable[[int, int], None] | None = None,
    jobs: int | None = 1,
) -> Evaluation:
    """Score every (candidate, branch) pair of an arm carrying an object along a task.

    Args:
        robot: A loaded :class:`~mag.robot.Robot`, a URDF path (sidecar next to it) or a robot name
            (``"panda"``, ``"planar_3r"``, ...).
        obj: A :class:`~mag.objects.GraspObject`, an object YAML path or a bundled name (``"rectangle"``).
        task: A :class:`~mag.task.Task`, a task YAML or trajectory CSV/NPZ path, or a bundled name
            (``"paper_line"``).
        candidates: Grasp candidates in the object frame, ids 1..N in order (a Candidate list keeps its
            ids): Candidates; (N, 3) grasp points [m] (default orientation of the object kind:
            identity for planar tasks and polygons, approach along the inward surface normal for
            solids); (N, 4, 4) or (N, 7) ``x, y, z, qx, qy, qz, qw`` grasp poses (EE frame in the
            object frame); or a list of ``pinocchio.SE3``. Default: the grid of
            docs/method.md#candidate-grid at 0.1 m pitch (planar) or the surface candidates (spatial solids).
        weights: Preset name (default, static, kinematic, dynamic), ``"W1,W2,W3"`` or a 3-tuple.
        lc: Characteristic length Lc in [m] for the grasp-matrix normalisation, or ``"unit"``.
        ik: IK solver (default: the one the robot's sidecar names).
        reject_saturated: Make pairs whose peak torque or speed exceeds the URDF effort or velocity
            limit infeasible (they are always flagged ``saturated``).
        progress: Called as ``progress(done, total)`` while candidates are solved.
        jobs: Worker processes over candidates (None: all cores); the result does not depend on it.

    Returns:
        An :class:`~mag.results.Evaluation` with C, D, R and MAG per pair; ``ranking()`` gives
        :class:`~mag.results.Grasp` records best first.

    Raises:
        UsageError: bad weights, Lc, or an empty or malformed candidate list.
        TaskError: the task needs more joints than the arm has, or no pair is feasible.
        MagError: any input file problem.
    """
    w = parse_weights(weights)
    lc = check_lc(lc)
    robot, obj, task = _as_robot(robot), _as_object(obj), _as_task(task)
    spatial = task.space is TaskSpace.SPATIAL
    cands = as_candidates(candidates, obj, spatial) if candidates is not None else default_candidates(obj, spatial)
    space = task.space
    m = len(space.rows)
    if robot.nv < m:
        raise TaskError(f"a {space.value} task constrains {m} task-space rows but {robot.name} has {robot.nv} "
                        f"joints; expected an arm with at least {m}", source=task.source or task.name)
    if robot.task_space is TaskSpace.PLANAR and space is TaskSpace.SPATIAL:
        raise TaskError(f"{robot.name} works in the x-y plane (its sidecar says task_space: planar); expected a "
                        "planar task", source=task.source or task.name, field="space")
    solver = ik if ik is not None else solver_for(robot)
    branches, K = branch_bound(robot, solver), _sample_count(task)
    budget.check(budget.pair_series_bytes(len(cands), branches, K, robot.nq, robot.nv),
                 f"{len(cands)} candidates x {branches} IK branches x {K} samples", source=task.source or task.name)
    path = task.sample()
    job = SeriesJob(robot, obj, path, tuple(cands), solver, space, np.asarray(task.gravity, dtype=float), lc,
                    at_times=task.at_times, keep_jacobians=False)
    series = pair_series(job, jobs=check_jobs(jobs), progress=progress)
    reasons = series.reasons.astype(object)
    limits = actuator_limits(robot, series.tau, series.qd, series.feasible, (series.tau_peak, series.qd_peak))
    if reject_saturated:
        sat = limits.saturated & series.feasible
        reasons[sat] = limits.reasons[sat]
    feasible = reasons == ""
    if not feasible.any():
        kinds = [w.kind.value if w is not None else "saturated" for w in series.why]
        common = Counter(kinds).most_common(1)[0][0]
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
        object_path=path,
    )
