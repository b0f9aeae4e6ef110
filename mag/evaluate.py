"""Single-arm entry point: the one-arm case of the scene pipeline (docs/method.md#overview)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag.exceptions import UsageError
from mag.feasibility.grasp_fit import centred_on_chords, hand_poses_in_tool
from mag.inputs.candidates import Candidate, as_candidates, default_candidates
from mag.inputs.environment import Obstacle, besides_the_task
from mag.inputs.gripper import default_rolls, finger_depth
from mag.inputs.objects import GraspObject, load_object
from mag.inputs.robot import Robot, load_robot_by_name_or_path
from mag.inputs.scene import Arm, LoadSharing, Scene
from mag.inputs.task import Task, TaskSpace, load_task
from mag.inputs.weights import Weights, parse_weights
from mag.options import check_effects, check_jobs, check_lc
from mag.physics.ik import IKSolver
from mag.physics.start_state import check_q_start
from mag.results.evaluation import Evaluation, joint_layout
from mag.scoring.indices import LcOption
from mag.scoring.pipeline import Run, RunOptions, branch_bound, run

__all__ = ["branch_bound", "check_jobs", "check_lc", "evaluate", "one_arm_scene"]


def _expect(value: object, types: tuple[type, ...], argument: str, what: str) -> None:
    if not isinstance(value, types) or isinstance(value, bool):
        raise UsageError(f"got {type(value).__name__} {str(value)[:60]!r}; expected {what}", field=argument)


def check_progress(progress: object) -> Callable[[int, int], None] | None:
    """``progress`` as given when it is None or callable (``progress(done, total)``); else a UsageError."""
    if progress is not None and not callable(progress):
        raise UsageError(f"got {type(progress).__name__} {str(progress)[:60]!r}; expected a function "
                         "progress(done, total) or None", field="progress")
    return progress


MAX_APPROACH = 2.0
"""Longest pre-grasp distance or clearance asked for [m]."""


def check_length(value: float | None, name: str) -> float | None:
    """A pre-grasp distance or clearance [m]: None, or a finite number in [0, :data:`MAX_APPROACH`]."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) or \
            not 0.0 <= float(value) <= MAX_APPROACH:
        raise UsageError(f"got {value!r}; expected a length from 0 to {MAX_APPROACH:g} m", field=name)
    return float(value)


def _as_robot(robot: Robot | str | Path) -> Robot:
    _expect(robot, (Robot, str, Path), "robot", "a Robot, a URDF path or a robot name")
    return robot if isinstance(robot, Robot) else load_robot_by_name_or_path(robot)


def _as_object(obj: GraspObject | str | Path) -> GraspObject:
    _expect(obj, (GraspObject, str, Path), "obj", "a GraspObject or an object YAML path")
    return obj if isinstance(obj, GraspObject) else load_object(obj)


def _as_task(task: Task | str | Path) -> Task:
    _expect(task, (Task, str, Path), "task", "a Task or a task YAML path")
    return task if isinstance(task, Task) else load_task(task)


def _start_state(robot: Robot, q_start: object, nearest_branch: bool) -> NDArray[np.float64] | None:
    """The checked ``q_start`` (None without one); ``nearest_branch`` needs one."""
    if nearest_branch and q_start is None:
        raise UsageError("nearest_branch needs the current joint state; expected q_start too", field="nearest_branch")
    return check_q_start(robot, q_start) if q_start is not None else None


def evaluate(
    robot: Robot | str | Path,
    obj: GraspObject | str | Path,
    task: Task | str | Path,
    *,
    candidates: Sequence[Candidate] | Sequence[pin.SE3] | NDArray[np.float64] | str | Path | None = None,
    weights: str | Weights | tuple[float, float, float] = "default",
    lc: LcOption = 1.0,
    ik: IKSolver | None = None,
    reject_saturated: bool = False,
    progress: Callable[[int, int], None] | None = None,
    jobs: int | None = 1,
    q_start: NDArray[np.float64] | None = None,
    nearest_branch: bool = False,
    environment: Sequence[Obstacle] | Sequence[dict] | str | Path | None = None,
    collisions: bool = True, rolls: int | None = None, approach: float | None = None,
    min_clearance: float | None = None, measures: bool = False, require_feasible: bool = True,
) -> Evaluation:
    """Score every (candidate, branch) pair of an arm carrying an object along a task.

    Args:
        robot: A loaded :class:`~mag.inputs.robot.Robot`, a URDF path (sidecar next to it) or a name (``"panda"``).
        obj, task: A :class:`~mag.inputs.objects.GraspObject`, :class:`~mag.inputs.task.Task`, their YAML (a task:
            or trajectory CSV/NPZ) path, or a bundled name (``"rectangle"``, ``"spatial_line"``).
        candidates: Grasp candidates in the object frame, ids 1..N in order (Candidates keep theirs): (N, 3) points
            [m] (the object kind's default orientation), (N, 4, 4) or (N, 7) ``x, y, z, qx, qy, qz, qw`` EE poses,
            ``pinocchio.SE3``s, or a CSV's path (as ``--candidates``). Default: docs/method.md#candidate-grid.
        weights: Preset (default, static, kinematic, dynamic), ``"W1,W2,W3"`` or a 3-tuple. lc: Lc [m] or ``"unit"``.
        ik: IK solver (default: the one the robot's sidecar names).
        reject_saturated: Pairs over the URDF effort or velocity limit are infeasible (else flagged ``saturated``).
        progress: ``progress(done, total)`` while candidates are solved. jobs: Worker processes (None: all).
        q_start: The arm's current joint state, (nv,) [rad, m] in ``robot.joint_names`` order (or (nq,)):
            each pair's ``start_distance`` (docs/method.md#start-state), ``ranking(by="start_distance")``.
        nearest_branch: With ``q_start``: per candidate only the branch starting nearest it stays feasible.
        environment: Obstacles besides the task's (an environment YAML, mappings or ``Obstacle``s; world, m).
        collisions: Check the paths (arm, held object, obstacles, mount plane) and the gripper's opening
            (docs/method.md#collisions); False: kinematics only. rolls: Turns about the approach axis of the
            default candidates (default 4 with an opening gripper, else 1; docs/method.md#the-gripper).
        approach: Pre-grasp distance [m] whose straight approach, fingers open, must be free on the same branch
            (docs/method.md#the-approach). min_clearance: Least clearance [m] of a feasible path
            (docs/method.md#clearance). measures: Compute the measures beside MAG (default off: NaN columns).

    Returns an :class:`~mag.results.evaluation.Evaluation` (C, D, R, MAG per pair; ``ranking()``: best first). Raises:
        UsageError: bad weights, Lc, candidates or options. TaskError: the task needs more joints than the arm
            has, or no pair is feasible (``require_feasible=False``: the evaluation, each pair with its reason).
            MagError: any input file problem.
    """
    w, lc, n_jobs, progress = parse_weights(weights), check_lc(lc), check_jobs(jobs), check_progress(progress)
    robot, obj, task = _as_robot(robot), _as_object(obj), _as_task(task)
    start, obstacles = _start_state(robot, q_start, nearest_branch), besides_the_task(task, environment)
    check_effects(bool(collisions), approach, min_clearance, rolls, candidates is not None, _spatial(task),
                  environment="environment" if obstacles else None)
    scene = one_arm_scene(robot, obj, task, chosen_candidates(robot, obj, task, candidates, rolls), w, lc)
    result = run(scene, RunOptions(weights=w, reject_saturated=reject_saturated, jobs=n_jobs, solvers=(ik,),
                                   progress=progress, scene_messages=False, starts=(start,), obstacles=obstacles,
                                   nearest_branch=bool(nearest_branch), collisions=bool(collisions),
                                   approach=check_length(approach, "approach"), measures=bool(measures),
                                   min_clearance=check_length(min_clearance, "min_clearance"),
                                   require_feasible=bool(require_feasible)))
    return as_evaluation(scene, result)


def _tool_approach(robot: Robot) -> tuple[float, float, float]:
    """The hand's approach axis in ``robot``'s tool frame (z without a gripper)."""
    axis = (0.0, 0.0, 1.0) if robot.gripper is None else robot.gripper.tool_approach
    return (float(axis[0]), float(axis[1]), float(axis[2]))


def _spatial(task: Task) -> bool:
    """True for a spatial task (six task rows)."""
    return task.space is TaskSpace.SPATIAL


def chosen_candidates(robot: Robot, obj: GraspObject, task: Task, candidates: object | None,
                      rolls: int | None) -> tuple[Candidate, ...]:
    """The given candidates (as given), else the defaults: at the gripper's finger depth, with its rolls, for the
    hand's frame (:func:`mag.feasibility.grasp_fit.hand_poses_in_tool`), each on the middle of its chord along
    the closing axis (:func:`mag.feasibility.grasp_fit.centred_on_chords`)."""
    spatial = _spatial(task)
    if candidates is not None:
        return _in_plane(as_candidates(candidates, obj, spatial), spatial)
    defaults = default_candidates(obj, spatial, depth=finger_depth(robot.gripper),
                                  rolls=default_rolls(robot.gripper) if rolls is None else rolls)
    if not spatial:
        return defaults
    return centred_on_chords(robot.gripper, obj, hand_poses_in_tool(robot.gripper, defaults))


def _in_plane(candidates: tuple[Candidate, ...], spatial: bool) -> tuple[Candidate, ...]:
    """``candidates``, refusing for a planar task one whose grasp orientation turns the tool out of the plane (a
    roll or pitch other than 0 or a half turn): it was the robot URDF's error, far from the candidate."""
    if spatial:
        return candidates
    for c in candidates:
        z = float(np.asarray(c.R_g, dtype=float)[2, 2])
        if abs(abs(z) - 1.0) > 1e-9:
            tilt = float(np.degrees(np.arccos(np.clip(abs(z), -1.0, 1.0))))
            raise UsageError(f"candidate {c.id}: its grasp orientation tilts the tool z axis {tilt:.4g} deg out of a "
                             "planar task's z (a roll or pitch); expected a turn about z only (roll, pitch 0; or a "
                             "half turn, rpy [pi, 0, 0], for an arm hung upside down)", field="candidates")
    return candidates


def one_arm_scene(robot: Robot, obj: GraspObject, task: Task, candidates: tuple[Candidate, ...], weights: Weights,
                  lc: LcOption) -> Scene:
    """The scene of one arm (named after the robot, its grasp orientations the candidates' own)."""
    return Scene(name=task.name, arms=(Arm(robot.name, robot, np.eye(3)),), object=obj, task=task,
                 candidates=candidates, weights=weights, load_sharing=LoadSharing.EQUAL, lc=lc, source=task.source)


def as_evaluation(scene: Scene, result: Run) -> Evaluation:
    """The single-arm result of a one-arm run: one row per (candidate, branch) pair, in pair order."""
    series, limits, scored = result.series[0], result.limits[0], result.scored
    pairs = scored.tuples[:, 0]
    identity = len(pairs) == len(series.why) and bool(np.all(pairs == np.arange(len(pairs))))

    def take(x: NDArray) -> NDArray:
        return x if identity else x[pairs]  # the pairs in order: no copy of the (N, K) series

    picked = [scene.candidates[i] for i in scored.cand[:, 0]]
    return Evaluation(
        robot=scene.arms[0].robot.name,
        object_name=scene.object.name,
        task=scene.task.name,
        weights=scene.weights,
        lc=scene.lc,
        t=result.path.t,
        ids=np.array([c.id for c in picked], dtype=np.int64),
        is_com=np.array([c.is_com for c in picked], dtype=bool),
        r_p=np.array([c.r_p for c in picked]).reshape(len(picked), 3),
        R_g=np.array([c.R_g for c in picked]).reshape(len(picked), 3, 3),
        branches=take(series.branches),
        feasible=scored.feasible,
        reasons=take(series.reasons),
        C=scored.C,
        D=scored.D,
        R=scored.R,
        MAG=scored.MAG,
        q=take(series.q),
        qd=take(series.qd),
        qdd=take(series.qdd),
        tau=take(series.tau),
        CN=np.array(take(series.CN)) if series.kept else take(series.CN),  # streamed: a read-only broadcast
        Dm=take(series.D),
        P=take(series.P),
        joint_names=tuple(scene.arms[0].robot.joint_names),
        joint_nq=joint_layout(scene.arms[0].robot.model),
        tool_approach=_tool_approach(scene.arms[0].robot),
        max_tau_ratio=take(limits.max_tau_ratio),
        max_qd_ratio=take(limits.max_qd_ratio),
        saturated=take(limits.saturated),
        object_path=result.path,
        pair_index=pairs,
        series=series,
        start_distance=take(result.start_distance[0]) if result.start_distance else None,
        clearance=take(series.clearance) if len(series.clearance) == len(series.why) else None,
        measures=take(series.measures) if series.measures.shape[:1] == (len(series.why),) else None,
        measure_stats=take(series.measure_stats) if series.measure_stats.shape[:1] == (len(series.why),) else None,
        notes=result.notes,
    )
