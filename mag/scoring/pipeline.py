"""The one evaluation pipeline: n arms holding an object along a task; a single arm is n = 1.

Stages, in order (docs/method.md#overview), each a function a test can call on its own:

1. sample task          :func:`sample_task` (the object COM path at the K samples)
2. IK branches          :meth:`mag.physics.ik.base.IKSolver.branches_many` (in :func:`mag.scoring.series.unit_series`)
3. joint motion         :func:`mag.scoring.series.joint_rates` and :func:`mag.scoring.series.mark_path_jumps`
4. dynamics             :func:`mag.scoring.series.torques` (RNEA, object fused to the last link)
5. per-sample indices   CN, D, P in :func:`mag.scoring.series.unit_series`; peaks between samples
6. limits               :func:`apply_limits` (effort and velocity limits, optionally rejecting)
7. normalise            :func:`mag.scoring.tuples.normalisers` (D_max(t), P_max(t) over the pairs in use)
8. average              :func:`mag.scoring.tuples.averaged_term` (time average of the normalised terms)
9. combine and score    :func:`mag.scoring.tuples.score_tuples` (C of the stacked grasp matrix, MAG)
10. rank                :meth:`mag.results.evaluation.RankedResult.ranking_indices`

:func:`mag.evaluate` and :func:`mag.evaluate_scene` both call :func:`run`; they differ only in how
they package the result.
"""

from __future__ import annotations

import dataclasses
import re
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mag import budget
from mag.exceptions import TaskError
from mag.feasibility.grasp_fit import off_object_notes
from mag.inputs.candidates import Candidate
from mag.inputs.environment import Obstacle
from mag.inputs.robot import Robot
from mag.inputs.scene import Arm, LoadSharing, Scene
from mag.inputs.space import TaskSpace
from mag.inputs.task import ObjectTrajectory, Task
from mag.inputs.weights import Weights
from mag.physics.ik import IKSolver, solver_for
from mag.physics.kinematics import ee_trajectories
from mag.physics.start_state import start_distances
from mag.reasons import Reason, ReasonKind
from mag.scoring.load_sharing import object_wrench
from mag.scoring.series import ActuatorLimits, PairSeries, SeriesJob, actuator_limits, collision_model, pair_series
from mag.scoring.tuples import Combination, Scored, TupleCheck, score_tuples

STAGES = ("sample task", "IK branches", "joint motion", "dynamics", "per-sample indices", "limits", "normalise",
          "average", "combine and score", "rank")
"""The stage names, in order."""


@dataclass(frozen=True)
class RunOptions:
    """How a scene is evaluated.

    Attributes:
        weights: MAG weights. sharing: load sharing between the arms.
        min_distance: least distance between two arms' grasp points [m]. cap: keep the best ``cap``
            feasible tuples (None: all). prefilter: form tuples from feasible pairs only.
        reject_saturated: saturated pairs are infeasible. jobs: worker processes per arm.
        solvers: per arm, the IK solver (None: :func:`mag.physics.ik.solver_for`).
        collisions: check the arms against themselves, the held object and the obstacles
            (docs/method.md#collisions). obstacles: the world's obstacles besides the task's environment.
        approach: pre-grasp distance [m] whose straight approach must be free (None: not checked).
        min_clearance: least clearance [m] a feasible pair keeps (None: not required).
        progress: ``progress(done, total)`` over the candidates of all arms.
        scene_messages: Name the arm (and its base) in errors, as for a scene; False words them for
            a single arm (:func:`mag.evaluate`).
        starts: per arm, its current (nq,) joint state or None (:mod:`mag.physics.start_state`): each pair's
            start distance is reported. nearest_branch: keep per candidate only the feasible branch
            that starts nearest it (the others get a NOT_NEAREST reason before normalisation).
        measures: compute the manipulability measures per sample (docs/method.md#manipulability-measures).
        require_feasible: no feasible pair (tuple) is an error naming the most common reasons; False: the
            result, every pair infeasible with its reason (to look at why, as `mag view --id` does).
    """

    weights: Weights
    sharing: LoadSharing = LoadSharing.EQUAL
    min_distance: float = 0.0
    cap: int | None = None
    prefilter: bool = False
    reject_saturated: bool = False
    jobs: int = 1
    solvers: tuple[IKSolver | None, ...] | None = None
    collisions: bool = True
    obstacles: tuple[Obstacle, ...] = ()
    approach: float | None = None
    min_clearance: float | None = None
    progress: Callable[[int, int], None] | None = None
    scene_messages: bool = True
    starts: tuple[NDArray[np.float64] | None, ...] | None = None
    nearest_branch: bool = False
    measures: bool = False
    require_feasible: bool = True


@dataclass(frozen=True)
class Run:
    """Everything a scene evaluation made.

    Attributes:
        path: The sampled object path. series: per arm, its pair series (saturation applied when
        rejected). limits: per arm, the actuator limits of its pairs. scored: the tuples.
        r_world: (C, K, 3) grasp points from the COM [m] (min-norm sharing; else (C, 0, 3)).
        wrench: (K, 6) object wrench [N; N m]. notes: what was dropped or capped.
        start_distance: per arm, (N_a,) each pair's distance from the arm's ``starts`` entry (NaN: none).
    """

    path: ObjectTrajectory
    series: tuple[PairSeries, ...]
    limits: tuple[ActuatorLimits, ...]
    scored: Scored
    r_world: NDArray[np.float64]
    wrench: NDArray[np.float64]
    notes: tuple[str, ...]
    start_distance: tuple[NDArray[np.float64], ...] = ()


def sample_task(task: Task) -> ObjectTrajectory:
    """Stage "sample task": the object COM path (world) at the task's K samples."""
    return task.sample()


def check_arm(arm: Arm, task: Task, where: str | Path, single: bool) -> None:
    """Raise :class:`TaskError` when the arm cannot follow a task of this kind at all."""
    space, robot = task.space, arm.robot
    m = len(space.rows)
    label = robot.name if single else f"arm {arm.name!r} ({robot.name})"
    if robot.nv < m:
        raise TaskError(f"a {space.value} task constrains {m} task-space rows but {label} has {robot.nv} "
                        f"joints; expected an arm with at least {m}", source=where, field=None if single else "arms")
    if robot.task_space is TaskSpace.PLANAR and space is TaskSpace.SPATIAL:
        raise TaskError(f"{label} works in the x-y plane (its sidecar says task_space: planar); expected a "
                        "planar task", source=where, field="space")


def branch_bound(robot: Robot, solver: object) -> int:
    """Most IK branches ``solver`` returns per candidate, for the memory estimate: its ``max_branches``
    (analytic 3R: 2, EAIK: 16, numerical: its cap), else the number of its branch names, else 8."""
    bound = getattr(solver, "max_branches", None)
    if isinstance(bound, int) and bound > 0:
        return bound
    names = getattr(solver, "names", None)
    return len(names) if isinstance(names, (tuple, list)) and names else 8


def keeps_joint_series(scene: Scene, solvers: list[IKSolver], K: int, min_norm: bool, name_arm: bool = True
                       ) -> list[bool]:
    """Per arm, whether its joint arrays are kept: all arms' whole series fit the memory budget together,
    else they are streamed (docs/method.md#bounded-memory; min-norm sharing always keeps them). Raise
    :class:`BudgetError` when even that does not fit, naming the largest arm's problem."""
    C, where = len(scene.candidates), scene.source or scene.name
    sizes = []
    for arm, solver in zip(scene.arms, solvers, strict=True):
        B, robot = branch_bound(arm.robot, solver), arm.robot
        what = f"{C} candidates x {B} IK branches x {K} samples"
        sizes.append((f"arm {arm.name!r}: {what}" if name_arm else what,
                      budget.pair_series_bytes(C, B, K, robot.nq, robot.nv),
                      budget.streamed_series_bytes(C, B, K, robot.nq, robot.nv)))
    full = sum(s[1] for s in sizes)
    if full <= budget.max_memory() or min_norm:
        budget.check(full, _largest(sizes, 1), source=where)
        return [True] * len(sizes)
    budget.check(sum(s[2] for s in sizes), _largest(sizes, 2), source=where)
    return [False] * len(sizes)


def _largest(sizes: list[tuple[str, float, float]], k: int) -> str:
    """The description of the largest estimate (column ``k``), and how many arms share the budget."""
    text = max(sizes, key=lambda s: s[k])[0]
    return text if len(sizes) == 1 else f"{len(sizes)} arms ({text}, ...)"


def sample_count(task: Task) -> int:
    """K of a task without sampling it (a LineTask and a SampledTask say; any other task is sampled)."""
    k = getattr(task, "samples", None)
    return int(k) if isinstance(k, (int, np.integer)) and not isinstance(k, bool) else len(task.sample().t)


def arm_candidates(scene: Scene, a: int) -> tuple[Candidate, ...]:
    """The scene's candidates as arm ``a`` grasps them: each grasp frame turned by the arm's ``grasp_rpy``
    (``R_g = c.R_g @ arm.R_g``; the scene's own when that is the identity)."""
    arm = scene.arms[a]
    if np.array_equal(arm.R_g, np.eye(3)):
        return tuple(scene.candidates)
    return tuple(dataclasses.replace(c, R_g=c.R_g @ arm.R_g) for c in scene.candidates)


def arm_series(scene: Scene, a: int, path: ObjectTrajectory, solver: IKSolver, keep: bool,
               opts: RunOptions) -> PairSeries:
    """Stages "IK branches" to "per-sample indices" for arm ``a``: every (candidate, branch) pair's series
    (``keep``: hold the joint arrays, see :func:`keeps_joint_series`)."""
    arm, task, n = scene.arms[a], scene.task, len(scene.arms)
    min_norm = opts.sharing is LoadSharing.MIN_NORM
    cands = arm_candidates(scene, a)
    job = SeriesJob(arm.robot, scene.object, path, cands, solver, task.space, np.asarray(task.gravity, dtype=float),
                    scene.lc, 0.0 if min_norm else 1.0 / n, at_times=task.at_times, keep_jacobians=min_norm,
                    keep_joint_series=keep, collisions=opts.collisions, obstacles=obstacles_of(scene, opts),
                    approach=opts.approach, min_clearance=opts.min_clearance, measures=opts.measures)
    return pair_series(job, jobs=opts.jobs, progress=_arm_progress(opts.progress, a, n, len(cands)))


def obstacles_of(scene: Scene, opts: RunOptions) -> tuple[Obstacle, ...]:
    """The obstacles of a run: the task's environment, then the caller's."""
    return tuple(getattr(scene.task, "environment", ())) + tuple(getattr(scene, "environment", ())) + opts.obstacles


def collision_notes(scene: Scene, opts: RunOptions) -> list[str]:
    """One line per arm whose collisions are not checked, and the held object's shape remarks."""
    if not opts.collisions:
        return ["collisions and the gripper's opening are not checked (turned off)"]
    out = []
    for arm in scene.arms:
        out += collision_model(arm.robot, scene.object, obstacles_of(scene, opts)).notes
    return list(dict.fromkeys(out))


def _arm_progress(progress: Callable[[int, int], None] | None, a: int, n: int, C: int
                  ) -> Callable[[int, int], None] | None:
    """Arm ``a``'s candidate progress as progress over the candidates of all ``n`` arms."""
    if progress is None:
        return None
    report = progress
    return lambda done, _total: report(a * C + done, n * C)


def apply_limits(robot: Robot, series: PairSeries, reject_saturated: bool) -> tuple[PairSeries, ActuatorLimits]:
    """Stage "limits": peak |tau| / effort and |qd| / velocity of each pair; saturated pairs become
    infeasible (a SATURATED reason) when ``reject_saturated``."""
    limits = actuator_limits(robot, series.tau, series.qd, series.feasible, (series.tau_peak, series.qd_peak))
    if not reject_saturated or not (limits.saturated & series.feasible).any():
        return series, limits
    why = list(series.why)
    for i in np.flatnonzero(limits.saturated & series.feasible):
        why[i] = Reason(ReasonKind.SATURATED, detail=str(limits.reasons[i]).removeprefix("saturated: "))
    return dataclasses.replace(series, why=tuple(why)), limits


def start_configurations(series: PairSeries) -> NDArray[np.float64]:
    """(N, nq) each pair's q at the first sample (recomputed a block of pairs at a time when streamed)."""
    if series.kept:
        return np.asarray(series.q[:, 0])
    N, block = len(series.why), 256
    return np.concatenate([series.joint_rows(np.arange(i, min(N, i + block))).q[:, 0]
                           for i in range(0, N, block)]) if N else np.empty((0, series.q.shape[2]))


def apply_start(robot: Robot, series: PairSeries, q_start: NDArray[np.float64] | None, nearest: bool
                ) -> tuple[PairSeries, NDArray[np.float64]]:
    """Stage "start state": each pair's distance from ``q_start`` (NaN without one or for infeasible
    pairs); with ``nearest``, only the feasible branch of each candidate nearest ``q_start`` stays feasible."""
    N = len(series.why)
    if q_start is None:
        return series, np.full(N, np.nan)
    feasible = series.feasible
    dist = np.where(feasible, start_distances(robot, q_start, start_configurations(series)), np.nan)
    if not nearest:
        return series, dist
    why = list(series.why)
    for c in np.unique(series.candidate_index).tolist():
        rows = np.flatnonzero((series.candidate_index == c) & feasible)
        if rows.size < 2:
            continue
        best = int(rows[np.argmin(dist[rows])])
        for i in rows.tolist():
            if i != best:
                why[i] = Reason(ReasonKind.NOT_NEAREST, value=float(dist[i]),
                                detail=f"start distance {dist[i]:.4g} > {dist[best]:.4g} of {series.branches[best]}")
    return dataclasses.replace(series, why=tuple(why)), dist


def _held_joint_hint(series: PairSeries, counts: list[tuple[str, int]], scene_arm: bool) -> str:
    """The hint of :func:`check_reachable` when losing the branch is the most common reason and the branches were
    lost with a redundancy joint held (a 7R arm's EAIK holds it still): the numerical IK holds another joint
    (``scene_arm``: an arm of a scene, whose robot's sidecar says so; a single arm's ``--ik`` too)."""
    if not counts or counts[0][0] != ReasonKind.BRANCH_LOST.value:
        return ""
    held = [m.group(1) for w in series.why if w is not None and w.kind is ReasonKind.BRANCH_LOST
            if (m := re.search(r" with (\S+) held", w.detail or ""))]
    if not held:
        return ""
    joint = Counter(held).most_common(1)[0][0]
    how = "ik: numerical in the arm's entry of the scene" if scene_arm else \
        "ik: numerical in the robot's sidecar, CLI --ik numerical"
    return (f"; the branches lost were lost with {joint} held still along the task (EAIK's redundancy parameter): "
            f"a task that turns the object about the tool axis may need it to move; the numerical IK ({how}) holds "
            "the joint its start posture's Jacobian ranks last instead, another at most starts")


def _example(why: Sequence[Reason | None], kind: str) -> str:
    """One reason of ``kind`` among ``why``, as text: the pair nearest to passing for a clearance (the largest
    clearance the arm keeps), else the first."""
    of_kind = [w for w in why if w is not None and w.kind.value == kind]
    if kind == ReasonKind.CLEARANCE.value:
        return max(of_kind, key=lambda w: float(w.value if w.value is not None else -np.inf)).text
    return of_kind[0].text


def check_reachable(scene: Scene, a: int, series: PairSeries, name_arm: bool = True, notes: Sequence[str] = ()
                    ) -> None:
    """Raise :class:`TaskError` when arm ``a`` has no feasible pair, naming its reasons, most common first (all of
    them: the last check, a clearance or the approach, may be the one that refused the pairs left), and, after
    them, ``notes`` (obstacles overlapping its base) and the task's notes (given twists that do not match)."""
    if series.feasible.any():
        return
    counts = Counter(w.kind.value for w in series.why if w is not None).most_common()
    kinds = ", ".join(f"{kind} {n}" for kind, n in counts)
    where = scene.source or scene.name
    hint = "".join(f"; {note}" for note in (*notes, *getattr(scene.task, "notes", ())))
    if counts and counts[0][0] == ReasonKind.GRIPPER.value:  # the candidates, not the base or the task
        bare = {arm.robot.gripper is None for arm in scene.arms} == {True, False}  # scene.py's default candidates
        n, total = counts[0][1], len(series.why)
        most = "most candidates" if 2 * n > total else f"the candidates of {n} of {total} pairs"
        hint = (f"; {most} do not fit the gripper's opening along its closing axis: other rolls about "
                "the approach axis or candidates of your own may, or the object is too large for the gripper"
                + (" (an arm has no gripper: a scene's default candidates then take one roll, on the surface)"
                   if bare else "") + hint)
    if counts:
        kinds += f"; the most common: {_example(series.why, counts[0][0])}"
    hint += _held_joint_hint(series, counts, scene_arm=name_arm)
    if not name_arm:
        raise TaskError(f"no (candidate, branch) pair is feasible along the task ({len(series.why)} pairs; reasons: "
                        f"{kinds}); expected grasp candidates the arm can hold along a task inside its workspace{hint}",
                        source=where)
    arm = scene.arms[a]
    base = arm.robot.base_in_world
    raise TaskError(f"arm {arm.name!r}: no candidate is reachable from its base at "
                    f"{np.round(base.translation, 4).tolist()} m ({len(series.why)} pairs; reasons: {kinds}); "
                    f"expected a base from which the arm reaches and holds the scene's candidates along the task{hint}",
                    source=where, field="arms")


def run(scene: Scene, opts: RunOptions,
        apart: Callable[[Sequence[PairSeries], NDArray[np.float64]], TupleCheck] | None = None) -> Run:
    """Evaluate ``scene`` through every stage (see the module docstring); ``apart``: given the arms' series and
    the sample times, the check of tuples for arms touching each other, applied while capping (the best
    ``opts.cap`` kept are then those whose arms stay apart)."""
    where = scene.source or scene.name
    for arm in scene.arms:
        check_arm(arm, scene.task, where, not opts.scene_messages)
    min_norm = opts.sharing is LoadSharing.MIN_NORM
    solvers = [(opts.solvers[a] if opts.solvers is not None else None) or solver_for(arm.robot)
               for a, arm in enumerate(scene.arms)]
    K = sample_count(scene.task)
    keeps = keeps_joint_series(scene, solvers, K, min_norm, opts.scene_messages)
    path = sample_task(scene.task)
    series, limits, starts = [], [], []
    notes = [*getattr(scene.task, "notes", ()), *off_object_notes(scene.object, scene.candidates),
             *collision_notes(scene, opts)]
    for a, arm in enumerate(scene.arms):
        s = arm_series(scene, a, path, solvers[a], keeps[a], opts)
        s, lim = apply_limits(arm.robot, s, opts.reject_saturated)
        s, dist = apply_start(arm.robot, s, opts.starts[a] if opts.starts else None, opts.nearest_branch)
        starts.append(dist)
        if opts.require_feasible:
            model = collision_model(arm.robot, scene.object, obstacles_of(scene, opts)) if opts.collisions else None
            overlaps = [] if model is None else [*model.overlap_notes, *model.inside_at_ends(path.t, path.p, path.R)]
            check_reachable(scene, a, s, opts.scene_messages, overlaps)
        if opts.prefilter:
            notes.append(f"arm {a + 1} ({arm.name}): pre-filter dropped the {int((~s.feasible).sum())} infeasible "
                         f"of its {len(s.why)} (candidate, branch) pairs")
        series.append(s)
        limits.append(lim)
    r_world = ee_trajectories(path, scene.candidates).r_world if min_norm else np.empty((len(scene.candidates), 0, 3))
    wrench = object_wrench(scene.object.mass, scene.object.inertia, path, scene.task.gravity)
    pools = tuple(np.flatnonzero(s.feasible) if opts.prefilter else np.arange(len(s.why)) for s in series)
    comb = Combination(tuple(series), np.array([c.r_p for c in scene.candidates]).reshape(-1, 3), scene.task.space,
                       scene.lc, path.t, pools, opts.min_distance, min_norm, r_world if min_norm else None, wrench)
    scored = score_tuples(comb, opts.weights, opts.cap, where, opts.require_feasible,
                          None if apart is None or opts.cap is None else apart(series, path.t))
    return Run(path, tuple(series), tuple(limits), scored, r_world, wrench, tuple(notes) + scored.notes,
               tuple(starts))
