"""Per-(candidate, branch) time series of one arm: IK, rates, torques, CN, D, P (docs/method.md#overview).

Stacks every pair's samples so that decompositions run once, batched. Each work unit takes its own
copy of the arm's Pinocchio Model (payload and gravity are written there, never into the shared
model), so evaluations can run from several threads or processes at once.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import functools
import gc
import inspect
import multiprocessing
import os
import signal
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag import budget
from mag._atomic import SIGNALS, die_with_parent, stop_pool
from mag.allocator import release_free_memory, tune_allocator
from mag.blas import one_blas_thread
from mag.exceptions import UsageError
from mag.feasibility.approach import approach_check
from mag.feasibility.grasp_fit import GraspFit, grasp_fit
from mag.feasibility.path_check import PathCollisions, PathVerdict, path_collisions
from mag.inputs.candidates import Candidate
from mag.inputs.environment import Obstacle
from mag.inputs.objects import GraspObject
from mag.inputs.robot import Robot
from mag.inputs.task import ObjectTrajectory, TaskSpace
from mag.physics.dynamics import BatchedRNEA, batched_rnea, payload_torques
from mag.physics.ik.base import (
    BranchPath,
    IKSolver,
    ScreeningSolver,
    StartScreen,
    check_limits,
    joint_of_coordinate,
    screened_after,
)
from mag.physics.ik.eaik_ik import EAIKSolver
from mag.physics.kinematics import (
    SINGULAR_RATIO,
    EETrajectory,
    ee_trajectories,
    joint_motion_held,
    joint_motion_stacked,
)
from mag.physics.peaks import PeakCheck, check_peaks
from mag.reasons import Reason, ReasonKind
from mag.scoring.indices import (
    LcOption,
    actuator_power,
    grasp_matrix,
    inverse_condition_number,
    manipulability,
)
from mag.scoring.measures import (
    MEASURE_COLUMNS,
    MEASURES,
    dynamics_chain,
    measures,
    pair_statistics,
    state_dynamics,
)
from mag.tolerances import PATH_JUMP


@dataclass(frozen=True)
class PairSeries:
    """Series of N (candidate, branch) pairs of one arm at K samples; NaN where a pair is infeasible.

    Attributes:
        candidate_index: (N,) index into the candidate list.
        branches: (N,) branch names.
        why: (N,) None for feasible pairs, else the :class:`~mag.reasons.Reason` against them.
        q: (N, K, nq) [rad]; qd, qdd, tau: (N, K, nv) [rad/s], [rad/s^2], [N m].
        J: (N, K, m, nv) task Jacobians (world-aligned rows of the task space); (N, 0, m, nv) when
            not kept.
        CN: (N, K) inverse condition number of the normalised grasp matrix.
        D: (N, K) manipulability sqrt(det(J* J*^T)).
        P: (N, K) actuator power [W].
        tau_peak: (N, nv) max over time of |tau_k| / effort_k, samples and refined points between them
            (NaN for joints without a limit or infeasible pairs; docs/method.md#peaks-between-samples).
        qd_peak: (N, nv) the same for |qd_k| / velocity_k.
        clearance: (N,) least distance [m] along the path to the environment and to the arm itself
            (docs/method.md#clearance); NaN where not checked (no geometry, collisions off, infeasible earlier) or
            where the path collides.
        measures: (N, K, len(MEASURES)) the manipulability measures of :mod:`mag.scoring.measures` per sample
            (NaN for infeasible pairs; (N, K, 0) when the job skips them or streams: :meth:`measure_rows`).
        measure_stats: (N, len(MEASURE_COLUMNS)) their time averages and minima per pair (NaN: not computed).
        source: The job that made the series, to recompute the joint arrays of chosen pairs when
            they were not kept (:meth:`joint_rows`); None for series built by hand.

    When the job keeps no joint series (``keep_joint_series=False``, large problems:
    docs/method.md#bounded-memory), ``q``, ``qd``, ``qdd`` and ``tau`` are (N, 0, n) and
    :meth:`joint_rows` recomputes them, unit by unit, bit for bit.
    """

    candidate_index: NDArray[np.int64]
    branches: NDArray[np.str_]
    why: tuple[Reason | None, ...]
    q: NDArray[np.float64]
    qd: NDArray[np.float64]
    qdd: NDArray[np.float64]
    tau: NDArray[np.float64]
    J: NDArray[np.float64]
    CN: NDArray[np.float64]
    D: NDArray[np.float64]
    P: NDArray[np.float64]
    tau_peak: NDArray[np.float64]
    qd_peak: NDArray[np.float64]
    clearance: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    measures: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0, 0)))
    measure_stats: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0)))
    source: SeriesJob | None = field(default=None, compare=False, repr=False)
    _units: dict[int, PairSeries] = field(default_factory=dict, compare=False, repr=False)

    @property
    def kept(self) -> bool:
        """True when the joint arrays q, qd, qdd, tau of every pair are held (not recomputed)."""
        return self.q.shape[1] == self.D.shape[1]

    def joint_rows(self, pairs: Sequence[int] | NDArray[np.int64]) -> JointRows:
        """q, qd, qdd, tau of the pairs ``pairs`` (indices into this series), held or recomputed.

        Recomputation runs the work units (:data:`CHUNK` candidates) of the pairs asked for again,
        each once per call (the last :data:`CACHED_UNITS` are kept for the next call), on the model
        copy taken when the series was made, so the values are the first pass's bit for bit.

        Raises:
            UsageError: the joint arrays were not kept and the series has no ``source``.
        """
        idx = np.asarray(pairs, dtype=np.int64).reshape(-1)
        if self.kept:
            return JointRows(self.q[idx], self.qd[idx], self.qdd[idx], self.tau[idx])
        if self.source is None:
            raise UsageError("this series keeps no joint arrays and no job to recompute them; expected a series "
                             "made by mag.scoring.series.pair_series", field="series")
        K, nq, nv = self.D.shape[1], self.q.shape[2], self.qd.shape[2]
        out = JointRows(np.empty((len(idx), K, nq)), np.empty((len(idx), K, nv)), np.empty((len(idx), K, nv)),
                        np.empty((len(idx), K, nv)))
        cand = self.candidate_index[idx]
        for start in np.unique(cand // CHUNK * CHUNK).tolist():
            unit = self._unit(int(start))
            for row in np.flatnonzero(cand // CHUNK * CHUNK == start).tolist():
                p = int(idx[row])
                j = int(np.flatnonzero((unit.candidate_index == self.candidate_index[p])
                                       & (unit.branches == self.branches[p]))[0])
                out.q[row], out.qd[row], out.qdd[row], out.tau[row] = unit.q[j], unit.qd[j], unit.qdd[j], unit.tau[j]
        return out

    def measure_rows(self, pairs: Sequence[int] | NDArray[np.int64]) -> NDArray[np.float64]:
        """(n, K, len(MEASURES)) the measures of the pairs ``pairs``, held or recomputed as :meth:`joint_rows`
        recomputes the joint arrays (NaN when the series has none)."""
        idx = np.asarray(pairs, dtype=np.int64).reshape(-1)
        K = self.D.shape[1]
        if self.measures.shape[1:] == (K, len(MEASURES)):
            return self.measures[idx]
        out = np.full((len(idx), K, len(MEASURES)), np.nan)
        if self.source is None or not self.source.measures:
            return out
        for row, p in enumerate(idx.tolist()):
            unit = self._unit(int(self.candidate_index[p] // CHUNK * CHUNK))
            j = int(np.flatnonzero((unit.candidate_index == self.candidate_index[p])
                                   & (unit.branches == self.branches[p]))[0])
            out[row] = unit.measures[j]
        return out

    def _unit(self, start: int) -> PairSeries:
        """The work unit starting at candidate ``start`` with its joint arrays, recomputed or cached."""
        assert self.source is not None
        with _RECOMPUTE_LOCK:
            unit = self._units.pop(start, None)
            if unit is None:
                job = dataclasses.replace(self.source, keep_joint_series=True)
                with one_blas_thread():
                    unit = unit_series(job, start, min(len(job.candidates), start + CHUNK))
            self._units[start] = unit  # most recent last
            while len(self._units) > CACHED_UNITS:
                self._units.pop(next(iter(self._units)))
            return unit

    @functools.cached_property
    def feasible(self) -> NDArray[np.bool_]:
        """(N,) pairs with no reason against them (derived from ``why`` once; read-only)."""
        out = np.array([w is None for w in self.why], dtype=bool)
        out.setflags(write=False)
        return out

    @property
    def reasons(self) -> NDArray[np.str_]:
        """(N,) reasons as text ("" for feasible pairs)."""
        return np.array(["" if w is None else w.text for w in self.why], dtype=object).astype(str)


@dataclass(frozen=True)
class JointRows:
    """Joint arrays of chosen pairs: q (n, K, nq) [rad], qd (n, K, nv) [rad/s], qdd [rad/s^2], tau [N m]."""

    q: NDArray[np.float64]
    qd: NDArray[np.float64]
    qdd: NDArray[np.float64]
    tau: NDArray[np.float64]


CHUNK = budget.UNIT_CANDIDATES
"""Candidates per work unit. Fixed, so that results do not depend on how many processes run them."""
CACHED_UNITS = 4
"""Recomputed work units a streamed series keeps for the next :meth:`PairSeries.joint_rows` call."""
_RECOMPUTE_LOCK = threading.Lock()
"""One recomputation at a time (threads sharing a streamed result share its unit cache)."""
_POOL_LOCK = threading.Lock()
"""One process pool at a time: forked workers read the job from the module global :data:`_JOB`."""


@dataclass(frozen=True)
class SeriesJob:
    """Everything one arm's series needs, shared read-only by the work units.

    Attributes:
        robot: The arm (never mutated: each unit works on its own copy of the model).
        obj: The object (mass [kg], inertia about the COM [kg m^2]).
        path: Sampled object COM path, world frame.
        candidates: Grasp candidates.
        solver: IK solver giving the arm's branches.
        space: Task space (rows of the Jacobian).
        gravity: (3,) world gravity [m/s^2].
        lc: Grasp-matrix normalisation (Lc in [m] or ``"unit"``).
        load_fraction: Share of the object's mass and inertia this arm carries (1/n for n arms).
        at_times: The task's path at any times (``Task.at_times``), to check peaks between samples;
            None checks the samples only.
        keep_jacobians: Keep the (N, K, m, nv) task Jacobians in the result (cooperative min-norm
            load sharing needs them); False returns an empty (N, 0, m, nv) array, which saves the memory
            and the transfer from worker processes.
        collisions: Check each pair's path against the arm itself, the held object and ``obstacles``
            (docs/method.md#collisions); arms without collision geometry are never checked.
        obstacles: The world's obstacles (the task's environment and the caller's).
        approach: Pre-grasp distance [m]: the straight approach from it with the fingers open must be free
            (docs/method.md#the-approach); None: not checked.
        min_clearance: Least clearance [m] a feasible pair keeps along its path (a CLEARANCE reason below it);
            None: not required.
        keep_joint_series: Keep the (N, K, n) joint arrays q, qd, qdd, tau; False keeps (N, 0, n)
            arrays and the D, P, CN series only (bounded memory: docs/method.md#bounded-memory).
        measures: Compute the manipulability measures per sample (:func:`measure_stage`); False leaves
            (N, K, 0) arrays (to time MAG alone).
    """

    robot: Robot
    obj: GraspObject
    path: ObjectTrajectory
    candidates: tuple[Candidate, ...]
    solver: IKSolver
    space: TaskSpace
    gravity: NDArray[np.float64]
    lc: LcOption = 1.0
    load_fraction: float = 1.0
    at_times: Callable[[NDArray[np.float64]], ObjectTrajectory] | None = None
    keep_jacobians: bool = True
    keep_joint_series: bool = True
    collisions: bool = True
    obstacles: tuple[Obstacle, ...] = ()
    approach: float | None = None
    min_clearance: float | None = None
    measures: bool = True


def pair_series(job: SeriesJob, *, jobs: int = 1, progress: Callable[[int, int], None] | None = None) -> PairSeries:
    """Every (candidate, branch) pair's series for one arm carrying ``job.load_fraction`` of the object.

    Candidates are processed in units of :data:`CHUNK`, on ``jobs`` processes; the units are the
    same whatever ``jobs`` is, so the result is bit for bit the same.

    Args:
        job: The arm, object, path, candidates, solver and options (see :class:`SeriesJob`).
        jobs: Worker processes (1: in this process).
        progress: Called as ``progress(done, total)`` with candidates done so far.
    """
    n = len(job.candidates)
    units = [(start, min(n, start + CHUNK)) for start in range(0, n, CHUNK)]
    series = concatenate(run_units(job, units, jobs, progress))
    # Recomputation (streamed series) works on a copy of the model as it was: later edits of the
    # caller's robot cannot change the recomputed arrays.
    return dataclasses.replace(series, source=dataclasses.replace(job, robot=isolated(job.robot)))


def run_units(job: SeriesJob, units: list[tuple[int, int]], jobs: int,
              progress: Callable[[int, int], None] | None) -> list[PairSeries]:
    """The series of each unit ``(start, stop)`` of candidates, in order (on ``jobs`` processes).

    Workers are forked (they inherit the job without pickling the Pinocchio model); where the
    platform cannot fork (Windows), the units run in this process, with the same result.
    """
    total = len(job.candidates)
    parts: list[PairSeries] = []
    if jobs <= 1 or len(units) <= 1 or "fork" not in multiprocessing.get_all_start_methods():
        for start, stop in units:
            with one_blas_thread():
                parts.append(unit_series(job, start, stop))
            if progress is not None:
                progress(stop, total)
        return parts
    global _JOB
    with _POOL_LOCK:
        _JOB = job
        try:
            release_free_memory()  # else parent and workers share the free pages, and each copies those it reuses
            gc.freeze()  # the workers' collections then leave the inherited objects (and their pages) alone
            ctx = multiprocessing.get_context("fork")
            pool = concurrent.futures.ProcessPoolExecutor(max_workers=min(jobs, len(units)), mp_context=ctx,
                                                          initializer=_default_signals, initargs=(os.getpid(),))
            try:  # submitted one by one (pool.map cancels the rest when interrupted, which the pool's thread trips on)
                for (_, stop), future in zip(units, [pool.submit(_unit_in_worker, u) for u in units], strict=True):
                    parts.append(future.result())
                    if progress is not None:
                        progress(stop, total)
            except BaseException:  # interrupted (a signal to this process alone) or failed: the rest is not wanted
                stop_pool(pool)
                raise
            pool.shutdown()
        finally:
            gc.unfreeze()
            _JOB = None
    return parts


_JOB: SeriesJob | None = None
"""The job a forked worker inherits (set only while a pool runs)."""

WORKER_SIGNALS = SIGNALS
"""Signals whose handlers a forked worker resets to the default (mag.cli.guard.run installs its own)."""


def _default_signals(parent_pid: int | None = None) -> None:
    """Worker initializer: default handling of the signals :func:`mag._atomic.install_signal_cleanup`
    catches, so that a forked worker ends on Ctrl-C or SIGTERM instead of raising the parent's
    ``Interrupted`` (the parent alone cleans up its temporary files and reports the interruption);
    the allocator settings of :func:`mag.allocator.tune_allocator`; and death with ``parent_pid``
    (:func:`mag._atomic.die_with_parent`), so that no worker outlives a killed run."""
    if parent_pid is not None:
        die_with_parent(parent_pid)
    tune_allocator()
    for name in WORKER_SIGNALS:
        sig = getattr(signal, name, None)
        if sig is not None:
            signal.signal(sig, signal.SIG_DFL)


def _unit_in_worker(unit: tuple[int, int]) -> PairSeries:
    assert _JOB is not None
    with one_blas_thread():
        return unit_series(_JOB, *unit)


def concatenate(parts: Sequence[PairSeries]) -> PairSeries:
    """One series from units computed on consecutive candidate ranges (candidate indices already global)."""
    if len(parts) == 1:
        return parts[0]
    cat: dict[str, Any] = {name: np.concatenate([getattr(p, name) for p in parts])
           for name in ("candidate_index", "branches", "q", "qd", "qdd", "tau", "J", "D", "P", "tau_peak",
                        "qd_peak", "clearance", "measures", "measure_stats")}
    # CN is constant along the path (see unit_series): one column, broadcast to (N, K) without copies.
    cn = np.concatenate([p.CN[:, :1] for p in parts])
    cat["CN"] = np.broadcast_to(cn, (len(cn), parts[0].CN.shape[1]))
    return PairSeries(why=tuple(w for p in parts for w in p.why), **cat)


def isolated(robot: Robot) -> Robot:
    """A copy of ``robot`` with its own Pinocchio Model and Data, free to take a payload and gravity."""
    model = pin.Model(robot.model)
    return dataclasses.replace(robot, model=model, data=model.createData())


def unit_series(job: SeriesJob, start: int, stop: int) -> PairSeries:
    """The series of candidates ``start:stop``: the named stages in order.

    solve IK branches -> joint motion -> singularity check -> dynamics -> per-sample indices.
    """
    arm = isolated(job.robot)
    cands = job.candidates[start:stop]
    ees = ee_trajectories(job.path, cands)
    fit = grasp_fit(arm.gripper, job.obj, cands) if job.collisions else None
    branches = solve_branches(job.solver, arm, ees, job.space, start_screen(job, arm, fit))
    pairs = flatten_branches(arm, branches, job.path.t)
    K, N = len(job.path.t), len(pairs.index)
    m, nv = len(job.space.rows), arm.nv
    qd, qdd = np.full((N, K, nv), np.nan), np.full((N, K, nv), np.nan)
    J = np.full((N, K, m, nv), np.nan)
    tau = np.full((N, K, nv), np.nan)
    D, P = np.full((N, K), np.nan), np.full((N, K), np.nan)
    why = list(pairs.why)
    ratio = np.full((N, K), np.inf)
    joint_rates(arm, ees, pairs, job.space, why, qd, qdd, J, ratio)
    mark_path_jumps(arm, job.path.t, pairs.q, qd, qdd, why)
    clearance = mark_executable(job, arm, pairs, qd, why, fit)
    good = np.array([w is None for w in why], dtype=bool)
    gi = np.flatnonzero(good)
    rnea = batched_rnea(arm, job.gravity)
    if gi.size:
        torques(rnea, job, cands, pairs.index, good, pairs.q, qd, qdd, tau)
    peaks = check_peaks(arm, job.space, job.path.t, job.at_times, [cands[i] for i in pairs.index], pairs.q, qd,
                        tau, ratio, list(pairs.held), good, rnea, job.load_fraction * job.obj.mass,
                        job.load_fraction * job.obj.inertia,
                        corrector=exact_corrector(job))
    mark_between(arm, peaks, good, why)
    good = np.array([w is None for w in why], dtype=bool)
    gi = np.flatnonzero(good)
    if gi.size:
        # det G = 1 for the raw grasp matrix, so det(J* J*^T) = det(J J^T): D needs no J* (docs/method.md#dexterity-d)
        D[gi] = manipulability(J[gi])
        P[gi] = actuator_power(tau[gi], qd[gi])
    tau_peak = np.where(good[:, None], peaks.tau_ratio, np.nan)
    qd_peak = np.where(good[:, None], peaks.qd_ratio, np.nan)
    # Singular values of G_hat(R r_p) equal those of G_hat(r_p): G(R r) = diag(R, R) G(r) diag(R, R)^T
    # (planar: R about z), so CN is constant along the path; one decomposition per candidate.
    r_object = np.array([c.r_p for c in cands]).reshape(len(cands), 3)
    CN_c = inverse_condition_number(grasp_matrix(r_object, job.space, job.lc))
    CN = np.broadcast_to(np.where(good, CN_c[pairs.index], np.nan)[:, None], (N, K))
    values = measure_stage(job, arm, rnea, cands, pairs, good, J)
    stats = pair_statistics(values, job.path.t) if values.shape[-1] else np.full((N, len(MEASURE_COLUMNS)), np.nan)
    q = pairs.q
    # Fresh empty arrays, not views: a view would keep the unit's whole array alive.
    if not job.keep_jacobians:
        J = np.empty((N, 0, m, nv))
    if not job.keep_joint_series:
        q = np.empty((N, 0, q.shape[-1]))
        qd, qdd, tau = (np.empty((N, 0, nv)) for _ in range(3))
        values = np.empty((N, 0, len(MEASURES)))
    return PairSeries(candidate_index=pairs.index + start, branches=pairs.names, why=tuple(why), q=q,
                      qd=qd, qdd=qdd, tau=tau, J=J, CN=CN, D=D, P=P, tau_peak=tau_peak, qd_peak=qd_peak,
                      clearance=_free_clearance(clearance, why), measures=values, measure_stats=stats)


def _free_clearance(clearance: NDArray[np.float64], why: Sequence[Reason | None]) -> NDArray[np.float64]:
    """(N,) the clearance [m] of the pairs whose paths were checked free of collisions (feasible ones, and those
    refused for their clearance, their approach or a later limit); NaN for the others (a colliding path is checked
    up to its first contact only)."""
    colliding = np.array([w is not None and w.kind is ReasonKind.COLLISION for w in why], dtype=bool)
    return np.where(colliding, np.nan, clearance)


def measure_stage(job: SeriesJob, arm: Robot, rnea: BatchedRNEA, cands: Sequence[Candidate], pairs: FlatBranches,
                  good: NDArray[np.bool_], J: NDArray[np.float64]) -> NDArray[np.float64]:
    """Stage "measures" (docs/method.md#manipulability-measures): (N, K, len(MEASURES)) the measures of
    :mod:`mag.scoring.measures` at every sample of the ``good`` pairs (NaN elsewhere), M and g from the
    unit's model ``arm`` alone and with the arm's share of the object fused; (N, K, 0) when turned off."""
    N, K, m, nv = J.shape
    if not job.measures:
        return np.empty((N, K, 0))
    out = np.full((N, K, len(MEASURES)), np.nan)
    gi = np.flatnonzero(good)
    share, block = job.load_fraction, max(1, MEASURE_STATES // max(K, 1))
    chain = dynamics_chain(arm, rnea)
    for rows in (gi[s:s + block] for s in range(0, gi.size, block)):  # pairs a block at a time: bounded memory
        dyn = state_dynamics(arm, rnea, share * job.obj.mass, share * job.obj.inertia, cands,
                             np.repeat(pairs.index[rows], K), pairs.q[rows].reshape(-1, pairs.q.shape[-1]), chain)
        values = measures(J[rows].reshape(-1, m, nv), dyn.M, dyn.g, dyn.M_fused, dyn.g_fused, arm.model.effortLimit)
        out[rows] = values.reshape(len(rows), K, len(MEASURES))
    return out


MEASURE_STATES = 2048
"""States whose inertia matrices :func:`measure_stage` holds at once."""


_COLLISION_MODELS = threading.local()
"""This thread's collision models (``.models``: by arm, object and obstacles), built once per thread: meshes
load in ~30 ms, and a model's Pinocchio and coal data are written by every query (not shared between threads)."""


def collision_model(arm: Robot, obj: GraspObject, obstacles: tuple[Obstacle, ...]) -> PathCollisions:
    """The collision model of ``arm`` holding ``obj`` among ``obstacles``, built once per thread (by value: two
    robots of one URDF with other locks, mount, gripper, SRDF or mesh folders get models of their own)."""
    key = (*_robot_key(arm), repr(obj),
           tuple((o.name, o.shape, o.size, o.pose.homogeneous.tobytes(), str(o.mesh), o.origin) for o in obstacles))
    models: dict[tuple[object, ...], PathCollisions] = _COLLISION_MODELS.__dict__.setdefault("models", {})
    model = models.get(key)
    if model is None:
        model = models[key] = path_collisions(arm, obj, obstacles)
    return model


def _robot_key(arm: Robot) -> tuple[object, ...]:
    """What the collision model of ``arm`` depends on, as a key: its URDF, chain and tool frame, its base, the
    placements of its model's joints and frames (a locked joint's value is folded into them), its mount, gripper,
    SRDF and mesh folders."""
    model = arm.model
    joints = np.array([model.jointPlacements[j].homogeneous for j in range(model.njoints)]).tobytes()
    frames = np.array([f.placement.homogeneous for f in model.frames]).tobytes()
    return (arm.name, str(arm.source), tuple(arm.joint_names), arm.ee_frame, arm.base_in_world.homogeneous.tobytes(),
            joints, frames, arm.mount, repr(arm.gripper), str(arm.srdf),
            tuple(str(d) for d in arm.package_dirs) if arm.package_dirs is not None else None)


def solve_branches(solver: IKSolver, arm: Robot, ees: EETrajectory, space: TaskSpace, screen: StartScreen | None
                   ) -> list[list[BranchPath]]:
    """Stage "IK branches": ``solver``'s branches of every candidate, with ``screen`` on their starts (a solver
    whose ``branches_many`` takes no screen, one written for an older mag: applied to its starts afterwards)."""
    if screen is None:
        return solver.branches_many(arm, ees, space)
    if takes_screen(solver):
        return cast(ScreeningSolver, solver).branches_many(arm, ees, space, screen=screen)
    return screened_after(solver.branches_many(arm, ees, space), screen)


def takes_screen(solver: IKSolver) -> bool:
    """Whether ``solver.branches_many`` takes a ``screen`` keyword (mag's solvers do; one written for an older mag,
    or one whose signature Python cannot read, is screened after it has tracked)."""
    try:
        parameters = inspect.signature(solver.branches_many).parameters
    except (TypeError, ValueError):
        return False
    screen = parameters.get("screen")
    return screen is not None and screen.kind in (inspect.Parameter.POSITIONAL_OR_KEYWORD,
                                                  inspect.Parameter.KEYWORD_ONLY)


def start_screen(job: SeriesJob, arm: Robot, fit: GraspFit | None) -> StartScreen | None:
    """Stage "start screen" (docs/method.md#the-start-screen), with collisions on (``fit``: the candidates' grasp
    fit): a branch whose candidate's chord along the closing axis does not fit the gripper's opening gets a
    GRIPPER reason, one whose start collides at the first sample a COLLISION reason, before it is tracked."""
    if fit is None:
        return None
    model, path = collision_model(arm, job.obj, job.obstacles), job.path

    def screen(owner: NDArray[np.int64], q0: NDArray[np.float64]) -> list[Reason | None]:
        why = [fit.why[c] for c in owner.tolist()]
        todo = [i for i, w in enumerate(why) if w is None]
        if todo and model.checked:
            widths = fit.opening[owner[todo]].tolist()
            openings = [None if not np.isfinite(width) else float(width) for width in widths]
            for i, reason in zip(todo, model.start_collisions(q0[todo], path.t, path.p, path.R, openings), strict=True):
                why[i] = reason
        return why

    return screen


def mark_executable(job: SeriesJob, arm: Robot, pairs: FlatBranches, qd: NDArray[np.float64],
                    why: list[Reason | None], fit: GraspFit | None) -> NDArray[np.float64]:
    """Stages "collisions", "clearance" and "approach" on the pairs still feasible (their starts passed
    :func:`start_screen`): a path touching the arm
    itself, the held object, an obstacle or the mount plane (samples and between them) gets a COLLISION reason,
    one closer than ``job.min_clearance`` a CLEARANCE reason, one whose approach from ``job.approach`` back
    collides or is out of reach an APPROACH reason. Returns (N,) each pair's clearance [m] (NaN: unchecked)."""
    N = len(pairs.index)
    clearance = np.full(N, np.nan)
    if not job.collisions or fit is None:
        return clearance
    model, path = collision_model(arm, job.obj, job.obstacles), job.path
    if not model.checked:  # no collision geometry: the approach's reach only
        if job.approach is not None:
            for i in [i for i, w in enumerate(why) if w is None]:
                why[i] = approach_check(arm, model, pairs.q[i, 0], path.p[0], path.R[0], job.approach,
                                        float(path.t[0]))
        return clearance
    todo = [i for i, w in enumerate(why) if w is None]
    widths = fit.opening[pairs.index[todo]] if todo else np.zeros(0)
    openings = [None if not np.isfinite(width) else float(width) for width in widths.tolist()]
    verdicts = model.check_paths(pairs.q[todo], qd[todo], path.t, path.p, path.R, openings, starts_checked=True)
    for i, verdict in zip(todo, verdicts, strict=True):
        clearance[i] = verdict.clearance
        why[i] = verdict.reason
        if why[i] is None and job.min_clearance is not None and verdict.clearance < job.min_clearance:
            why[i] = clearance_reason(verdict, job.min_clearance)
        if why[i] is None and job.approach is not None:
            why[i] = approach_check(arm, model, pairs.q[i, 0], path.p[0], path.R[0], job.approach, float(path.t[0]))
    return clearance


def clearance_reason(verdict: PathVerdict, limit: float) -> Reason:
    """The CLEARANCE reason of a path free of collisions whose clearance (``verdict``) is below ``limit`` [m]: the
    clearance, the limit, the two bodies and the time of the least distance (the pair to move apart: a link that
    keeps its distance to the mount plane by construction, the UR5's upper arm at its shoulder, says so)."""
    where = f" between {verdict.bodies[0]} and {verdict.bodies[1]}" if verdict.bodies else ""
    return Reason(ReasonKind.CLEARANCE, t=verdict.t, value=float(verdict.clearance), limit=float(limit),
                  detail=f"clearance {verdict.clearance * 1000:.3g} mm < {limit * 1000:.3g} mm{where}")


@dataclass(frozen=True)
class FlatBranches:
    """The branches of a unit as pairs: candidate index, name, reason, path, self-motion."""

    index: NDArray[np.int64]
    names: NDArray[np.str_]
    why: tuple[Reason | None, ...]
    q: NDArray[np.float64]
    postures: tuple[NDArray[np.float64] | None, ...]
    held: tuple[tuple[int, ...], ...]


def flatten_branches(robot: Robot, branches: list[list[BranchPath]], t: NDArray[np.float64]) -> FlatBranches:
    """Pairs of a unit, with the joint-limit check applied to every tracked path."""
    index, names, why, paths, postures, held = [], [], [], [], [], []
    for ci, per_candidate in enumerate(branches):
        for branch in per_candidate:
            reason = branch.reason
            if branch.q is not None and reason is None:
                reason = check_limits(robot, branch.q, t)
            index.append(ci)
            names.append(branch.name)
            why.append(reason)
            paths.append(branch.q)
            postures.append(branch.posture)
            held.append(branch.held_joints)
    q = np.full((len(index), len(t), robot.nq), np.nan)
    for i, qi in enumerate(paths):
        if qi is not None:
            q[i] = qi
    return FlatBranches(np.array(index, dtype=np.int64), np.array(names, dtype=str), tuple(why), q,
                        tuple(postures), tuple(held))


def joint_rates(robot: Robot, ees: EETrajectory, pairs: FlatBranches, space: TaskSpace, why: list[Reason | None],
                qd: NDArray[np.float64], qdd: NDArray[np.float64], J: NDArray[np.float64],
                ratio_out: NDArray[np.float64]) -> None:
    """Fill ``qd``, ``qdd``, ``J`` and the (N, K) Jacobian ratios of the feasible pairs by differential
    kinematics; mark singular pairs.

    Pairs are grouped by self-motion (square arm, held joints, null-space posture) so that each
    group's Pinocchio passes and decompositions run once, stacked.
    """
    K, nq, nv = pairs.q.shape[1], robot.nq, robot.nv
    m = len(space.rows)
    groups: dict[tuple[int, ...] | None, list[int]] = {}
    for i, w in enumerate(why):
        if w is None:
            key = pairs.held[i] if pairs.held[i] else (None if pairs.postures[i] is None else (-1,))
            groups.setdefault(key, []).append(i)
    t = ees.t
    for key, members in groups.items():
        gi = np.array(members)
        twist = ees.twist[pairs.index[gi]].reshape(-1, 6)
        accel = ees.accel[pairs.index[gi]].reshape(-1, 6)
        qs = pairs.q[gi].reshape(-1, nq)
        if key is None:
            motion = joint_motion_stacked(robot, qs, twist, accel, space)
        elif key == (-1,):
            posture = np.repeat(np.array([pairs.postures[i] for i in gi]), K, axis=0)
            motion = joint_motion_stacked(robot, qs, twist, accel, space, posture)
        else:
            mask = np.zeros(nv, dtype=bool)
            mask[list(key)] = True
            motion = joint_motion_held(robot, qs, twist, accel, space, mask)
        ratio = motion.jacobian_ratio.reshape(gi.size, K)
        ratio_out[gi] = ratio
        J[gi] = motion.J.reshape(gi.size, K, m, nv)
        qd[gi] = motion.qd.reshape(gi.size, K, nv)
        qdd[gi] = motion.qdd.reshape(gi.size, K, nv)
        for row, i in enumerate(gi.tolist()):
            bad = ratio[row] < SINGULAR_RATIO
            if bad.any():
                k = int(np.argmax(bad))
                why[i] = Reason(ReasonKind.SINGULAR, t=float(t[k]), value=float(ratio[row, k]), limit=SINGULAR_RATIO)


def mark_between(robot: Robot, peaks: PeakCheck, good: NDArray[np.bool_], why: list[Reason | None]) -> None:
    """Mark the ``good`` pairs that the refined points of :func:`mag.physics.peaks.check_peaks` find singular
    (``singular``, between samples), or outside a joint's position limits (``joint limit`` at that time)."""
    for i in np.flatnonzero(good & (peaks.jacobian_ratio < SINGULAR_RATIO)).tolist():
        why[i] = Reason(ReasonKind.SINGULAR, t=float(peaks.t_jacobian[i]), value=float(peaks.jacobian_ratio[i]),
                        limit=SINGULAR_RATIO, detail="between samples")
    if peaks.t_limit is None or peaks.limit_coordinate is None or peaks.limit_value is None:
        return
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    for i in np.flatnonzero(good & np.isfinite(peaks.t_limit)).tolist():
        if why[i] is None:
            j = int(peaks.limit_coordinate[i])
            name, unit = joint_of_coordinate(robot.model, j)
            why[i] = Reason(ReasonKind.JOINT_LIMIT, t=float(peaks.t_limit[i]), joint=name,
                            value=float(peaks.limit_value[i]), limit=(float(lo[j]), float(hi[j])), unit=unit)


def exact_corrector(job: SeriesJob) -> EAIKSolver | None:
    """The IK of the points refined between samples: the arm's EAIK solver on a spatial task (exact
    solutions of the whole pose, as its branches were found); else None (damped least squares on the
    task rows, :class:`mag.physics.ik.NumericalIK`)."""
    if isinstance(job.solver, EAIKSolver) and job.space is TaskSpace.SPATIAL:
        return job.solver
    return None


def mark_path_jumps(robot: Robot, t: NDArray[np.float64], q: NDArray[np.float64], qd: NDArray[np.float64],
                    qdd: NDArray[np.float64], why: list[Reason | None]) -> None:
    """Mark the feasible pairs whose joint path jumps between two samples (docs/method.md#peaks-between-samples).

    Over each interval the step of q must be what its rates give: by the Hermite rule
    ``q[k+1] - q[k] = dt/2 (qd[k] + qd[k+1]) + dt^2/12 (qdd[k] - qdd[k+1]) + O(dt^5)``. A gap above
    :data:`mag.tolerances.PATH_JUMP` means the branch passes a singularity between the samples (the
    3R's joint 1 turning by pi as its wrist crosses the base, say), which the samples alone miss.
    Arms with continuous joints (nq != nv) are not checked.
    """
    if robot.nq != robot.nv or len(t) < 2 or not len(q):
        return
    dt = np.diff(t)[None, :, None]
    with np.errstate(invalid="ignore"):
        gap = np.abs(q[:, 1:] - q[:, :-1] - 0.5 * dt * (qd[:, 1:] + qd[:, :-1])
                     - dt**2 / 12.0 * (qdd[:, :-1] - qdd[:, 1:]))
    flat = gap.reshape(len(gap), -1)
    jumps = np.all(np.isfinite(flat), axis=1) & (np.max(flat, axis=1, initial=0.0) > PATH_JUMP)
    for i in np.flatnonzero(jumps).tolist():  # pairs with a NaN (infeasible) are skipped
        k, j = np.unravel_index(int(np.argmax(gap[i])), gap[i].shape)
        if why[i] is None:
            why[i] = Reason(ReasonKind.BRANCH_LOST, t=float(t[k]), joint=robot.joint_names[j],
                            value=float(gap[i, k, j]), limit=PATH_JUMP,
                            detail=f"joint {robot.joint_names[j]} jumps by {gap[i, k, j]:.3g} rad more than its "
                                   f"rates give before t = {t[k + 1]:.4g} s: a singularity between samples, "
                                   "samples too far apart to follow it, or given task twists that do not match "
                                   "its poses")


def torques(rnea: BatchedRNEA, job: SeriesJob, candidates: Sequence[Candidate], ci: NDArray[np.int64],
            good: NDArray[np.bool_], q: NDArray[np.float64], qd: NDArray[np.float64], qdd: NDArray[np.float64],
            tau: NDArray[np.float64]) -> None:
    """Fill ``tau`` of the ``good`` pairs by RNEA with the object fused to the last link, under the task's
    gravity (docs/method.md#actuator-power-p; :func:`mag.physics.dynamics.payload_torques`)."""
    rows = np.flatnonzero(good)
    K, nq, nv = q.shape[1], q.shape[-1], qd.shape[-1]
    out = payload_torques(rnea, job.obj.mass, job.obj.inertia, candidates, np.repeat(ci[rows], K),
                          q[rows].reshape(-1, nq), qd[rows].reshape(-1, nv), qdd[rows].reshape(-1, nv),
                          share=job.load_fraction)
    tau[rows] = out.reshape(len(rows), K, nv)


@dataclass(frozen=True)
class ActuatorLimits:
    """Peak actuator use of each pair against the URDF limits.

    Attributes:
        max_tau_ratio: (N,) max over the path and joints of |tau_k| / effort_k (NaN if no joint has an effort limit).
        max_qd_ratio: (N,) max of |qd_k| / velocity_k (NaN if no joint has a velocity limit).
        saturated: (N,) True where either ratio exceeds 1.
        reasons: (N,) why a pair is saturated ("" otherwise).
    """

    max_tau_ratio: NDArray[np.float64]
    max_qd_ratio: NDArray[np.float64]
    saturated: NDArray[np.bool_]
    reasons: NDArray[np.str_]


def actuator_limits(robot: Robot, tau: NDArray[np.float64], qd: NDArray[np.float64],
                    feasible: NDArray[np.bool_], peaks: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
                    ) -> ActuatorLimits:
    """Peak |tau| / effort and |qd| / velocity per pair (joints with a zero limit are skipped).

    ``peaks``: per-joint (N, nv) ratios already maximised over the samples and the refined points
    between them (:attr:`PairSeries.tau_peak`, :attr:`PairSeries.qd_peak`); without them, the
    samples of ``tau`` and ``qd`` only.
    """
    names = robot.joint_names
    N = len(tau)
    out = {}
    which = {}
    for key, values, limit in (("tau", tau, robot.model.effortLimit), ("qd", qd, robot.model.velocityLimit)):
        limit = np.asarray(limit, dtype=float)
        use = np.isfinite(limit) & (limit > 0)
        ratio = np.full(N, np.nan)
        joint = np.zeros(N, dtype=int)
        if use.any():
            with np.errstate(invalid="ignore"):
                if peaks is not None:
                    r = (peaks[0] if key == "tau" else peaks[1])[:, None, use]
                else:
                    r = np.abs(values[:, :, use]) / limit[use]
                per_joint = np.nanmax(np.where(np.isnan(r), -np.inf, r), axis=1)
            ratio = np.where(feasible, per_joint.max(axis=1), np.nan)
            joint = np.flatnonzero(use)[per_joint.argmax(axis=1)]
        out[key] = ratio
        which[key] = joint
    saturated = (np.nan_to_num(out["tau"]) > 1.0) | (np.nan_to_num(out["qd"]) > 1.0)
    reasons = np.array([""] * N, dtype=object)
    for i in np.flatnonzero(saturated):
        parts = []
        if np.nan_to_num(out["tau"][i]) > 1.0:
            parts.append(f"joint {names[which['tau'][i]]} peak |tau| = {out['tau'][i]:.3g} x effort limit")
        if np.nan_to_num(out["qd"][i]) > 1.0:
            parts.append(f"joint {names[which['qd'][i]]} peak |qd| = {out['qd'][i]:.3g} x velocity limit")
        reasons[i] = "saturated: " + "; ".join(parts)
    return ActuatorLimits(out["tau"], out["qd"], saturated, reasons.astype(str))
