"""The floor the benchmarks compare mag against: Pinocchio's and EAIK's batched C++ at the evaluated states.

What mag cannot avoid at every state it reports (a feasible pair's K samples) is timed here, each part
as one batched call into compiled code, with every preparation (arrays laid out, the Jacobians, the
EAIK poses and robots, Pinocchio's ModelPool) made before the clock starts:

- the inverse dynamics: one ``pin.rneaInParallel`` over all M states (one thread at ``--jobs 1``);
- the Jacobian's decomposition: one ``numpy.linalg.svd`` (singular values only) of the stacked
  (M, m, nv) task-row Jacobians;
- the IK, where EAIK applies: one ``calculate_IK_batched`` over the poses mag has to solve for those
  states (6R arm: each feasible candidate's K tool poses once, its branches share them; 7R arm with
  an end joint held: each feasible pair's K poses, reduced to the six-joint chain at that pair's held
  value, as mag does; another held joint: one call per distinct held value).

Left out, so the floor stays below what mag must spend: the Jacobians themselves (a Pinocchio call
per state), the bias term ``Jdot qd`` (the classical acceleration of the tool frame), the rates
``qd`` and ``qdd`` from it, the IK at t = 0 (start postures, a 7R arm's scan of its held joint), the
states of pairs found infeasible on the way, the collision checks, the indices and the scoring, and
all of mag's Python overhead (every call here is one call from Python). mag itself takes the
Jacobian's singular values only where its cheaper regularity test cannot decide (``J^#`` and
``det(J J^T)`` elsewhere); the SVD stands for that per-state decomposition and is far cheaper than
the Jacobians it needs, which the floor omits.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits

import mag
from mag.openmp import threads_kept
from mag.physics.ik import EAIKSolver
from mag.physics.ik.eaik_ik import base_frame, q_to_angles

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class Floor(NamedTuple):
    """The floor's parts in [s] and what they covered.

    Attributes:
        rnea: Seconds of the batched RNEA. svd: Seconds of the batched SVD. eaik: Seconds of the batched
            EAIK call(s), 0 where EAIK does not apply.
        states: M, the states timed (feasible pairs x samples). poses: Poses EAIK solved.
        tau: (M, nv) the batched RNEA's torques [N m] (the arm without its payload).
    """

    rnea: float
    svd: float
    eaik: float
    states: int
    poses: int
    tau: NDArray[np.float64]

    @property
    def total(self) -> float:
        """The floor in [s]: the sum of its parts."""
        return self.rnea + self.svd + self.eaik


def rnea_seconds(model: pin.Model, q: NDArray[np.float64], qd: NDArray[np.float64], qdd: NDArray[np.float64],
                 threads: int = 1) -> tuple[float, NDArray[np.float64]]:
    """Seconds of one ``pin.rneaInParallel`` on ``threads`` threads at (M, nq) q, (M, nv) qd, qdd, and its
    (M, nv) torques [N m]. The ModelPool and the (nq, M) column-major inputs are made before timing."""
    pool = pin.ModelPool(model, max(1, threads))
    qT, vT, aT = (np.asfortranarray(x.T, dtype=np.float64) for x in (q, qd, qdd))
    with threads_kept():  # rneaInParallel leaves this thread's OpenMP default at its thread count
        pin.rneaInParallel(max(1, threads), pool, qT[:, :1], vT[:, :1], aT[:, :1])  # warm-up, untimed
        t0 = time.perf_counter()
        tau = pin.rneaInParallel(max(1, threads), pool, qT, vT, aT)
        elapsed = time.perf_counter() - t0
    return elapsed, np.asarray(tau).T.copy()


def task_jacobians(model: pin.Model, data: pin.Data, frame_id: int, q: NDArray[np.float64],
                   rows: Sequence[int]) -> NDArray[np.float64]:
    """(M, len(rows), nv) world-aligned frame Jacobians at (M, nq) q, task rows only (not part of the floor)."""
    out = np.empty((len(q), 6, model.nv))
    for k in range(len(q)):
        out[k] = pin.computeFrameJacobian(model, data, q[k], frame_id, LWA)
    return np.ascontiguousarray(out[:, list(rows)])


def svd_seconds(jacobians: NDArray[np.float64]) -> float:
    """Seconds of one batched SVD (singular values only) of (M, m, nv) Jacobians (after an untimed warm-up)."""
    np.linalg.svd(jacobians[:2], compute_uv=False)
    t0 = time.perf_counter()
    np.linalg.svd(jacobians, compute_uv=False)
    return time.perf_counter() - t0


def bare_pinocchio_seconds(model: pin.Model, data: pin.Data, frame_id: int, q: NDArray[np.float64],
                           qd: NDArray[np.float64], qdd: NDArray[np.float64], rows: Sequence[int],
                           threads: int = 1) -> float:
    """Seconds of the floor's Pinocchio part at M states: one batched RNEA plus one batched SVD of the
    task-row Jacobians (computed untimed). (M, nq) q, (M, nv) qd and qdd [rad, rad/s, rad/s^2]."""
    rnea, _ = rnea_seconds(model, q, qd, qdd, threads)
    J = task_jacobians(model, data, frame_id, q, rows)
    with threadpool_limits(limits=threads, user_api="blas"):  # as mag's work units (mag/blas.py)
        return rnea + svd_seconds(J)


def tool_poses(robot: mag.Robot, ev: mag.Evaluation, rows: NDArray[np.int64]) -> NDArray[np.float64]:
    """(len(rows), K, 4, 4) tool poses in the arm's base frame of pairs ``rows`` of ``ev`` (its object path)."""
    path = ev.object_path
    if path is None:
        raise ValueError("the evaluation has no object path")
    R = np.einsum("kij,cjl->ckil", path.R, ev.R_g[rows])
    p = path.p[None] + np.einsum("kij,cj->cki", path.R, ev.r_p[rows])
    return base_frame(robot, R, p)


def eaik_work(robot: mag.Robot, solver: EAIKSolver, ev: mag.Evaluation) -> list[tuple[Any, list]]:
    """The batched EAIK calls mag has to make at least for ``ev``'s feasible pairs: (EAIK robot, poses) each."""
    chain, rows = solver.chain, np.flatnonzero(ev.feasible)
    if chain.locked is None:  # a candidate's branches share its solutions
        _, first = np.unique(ev.ids[rows], return_index=True)
        return [(chain.solver(0.0), list(tool_poses(robot, ev, rows[np.sort(first)]).reshape(-1, 4, 4)))]
    poses = tool_poses(robot, ev, rows).reshape(-1, 4, 4)
    held = q_to_angles(chain, ev.q[rows].reshape(-1, robot.nq))[:, chain.locked]
    if chain.end_locked:
        return [(chain.solver(0.0), list(chain.reduced_poses(poses, held)))]
    values, inverse = np.unique(held, return_inverse=True)
    return [(chain.solver(float(v)), list(poses[inverse == u])) for u, v in enumerate(values)]


def eaik_seconds(work: list[tuple[Any, list]]) -> tuple[float, list]:
    """Seconds of the ``calculate_IK_batched`` calls of :func:`eaik_work` (one thread), and their solutions."""
    solutions = []
    for eaik_robot, poses in work[:1]:  # warm-up, untimed
        eaik_robot.calculate_IK_batched(poses[:1], 1)
    t0 = time.perf_counter()
    for eaik_robot, poses in work:
        solutions.append(eaik_robot.calculate_IK_batched(poses, 1))
    return time.perf_counter() - t0, solutions


def evaluation_floor(robot: mag.Robot, ev: mag.Evaluation, rows: Sequence[int], solver: object = None,
                     threads: int = 1) -> Floor:
    """The :class:`Floor` of ``ev``: batched RNEA and SVD at its feasible pairs' states, plus the batched
    EAIK call(s) where ``solver`` is an :class:`EAIKSolver`. ``rows``: the task rows of the Jacobian."""
    f = ev.feasible
    q, qd, qdd = (x[f].reshape(-1, x.shape[-1]) for x in (ev.q, ev.qd, ev.qdd))
    rnea, tau = rnea_seconds(robot.model, q, qd, qdd, threads)
    J = task_jacobians(robot.model, robot.data, robot.ee_frame_id, q, rows)
    with threadpool_limits(limits=threads, user_api="blas"):  # as mag's work units (mag/blas.py)
        svd = svd_seconds(J)
    eaik, poses = 0.0, 0
    if isinstance(solver, EAIKSolver):
        work = eaik_work(robot, solver, ev)
        eaik, poses = eaik_seconds(work)[0], sum(len(p) for _, p in work)
    return Floor(rnea, svd, eaik, len(q), poses, tau)
