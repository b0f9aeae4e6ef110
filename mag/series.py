"""Per-(candidate, branch) time series of one arm: IK, rates, torques, CN, D, P (spec sections 5-6).

Stacks every pair's samples so that decompositions run once, batched; Pinocchio's Model and
Data are reused and the payload is swapped once per candidate.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag.candidates import Candidate
from mag.ik import IKSolver, check_limits
from mag.indices import (
    LcOption,
    actuator_power,
    grasp_matrix,
    inverse_condition_number,
    manipulability,
    object_jacobian,
)
from mag.kinematics import SINGULAR_RATIO, EETrajectory, ee_trajectories, joint_motion_stacked
from mag.objects import GraspObject
from mag.robot import Robot, clear_payload, set_payload
from mag.task import ObjectTrajectory, TaskSpace


@dataclass(frozen=True)
class PairSeries:
    """Series of N (candidate, branch) pairs of one arm at K samples; NaN where a pair is infeasible.

    Attributes:
        candidate_index: (N,) index into the candidate list.
        branches: (N,) branch names.
        reasons: (N,) "" for feasible pairs, else why not.
        q: (N, K, nq) [rad]; qd, qdd, tau: (N, K, nv) [rad/s], [rad/s^2], [N m].
        J: (N, K, m, nv) task Jacobians.
        CN: (N, K) inverse condition number of the normalised grasp matrix.
        D: (N, K) manipulability sqrt(det(J* J*^T)).
        P: (N, K) actuator power [W].
    """

    candidate_index: NDArray[np.int64]
    branches: NDArray[np.str_]
    reasons: NDArray[np.str_]
    q: NDArray[np.float64]
    qd: NDArray[np.float64]
    qdd: NDArray[np.float64]
    tau: NDArray[np.float64]
    J: NDArray[np.float64]
    CN: NDArray[np.float64]
    D: NDArray[np.float64]
    P: NDArray[np.float64]

    @property
    def feasible(self) -> NDArray[np.bool_]:
        """(N,) pairs with no reason against them."""
        return self.reasons == ""


def pair_series(
    robot: Robot,
    obj: GraspObject,
    path: ObjectTrajectory,
    candidates: Sequence[Candidate],
    solver: IKSolver,
    space: TaskSpace,
    gravity: NDArray[np.float64],
    *,
    lc: LcOption = 1.0,
    load_fraction: float = 1.0,
    progress: Callable[[int, int], None] | None = None,
) -> PairSeries:
    """Every (candidate, branch) pair's series for one arm carrying ``load_fraction`` of the object.

    Args:
        robot: The arm (its model's payload and gravity are restored on return).
        obj: The object (mass [kg], inertia about the COM [kg m^2]).
        path: Sampled object COM path, world frame.
        candidates: Grasp candidates.
        solver: IK solver giving the arm's branches.
        space: Task space (rows of the Jacobian).
        gravity: (3,) world gravity [m/s^2].
        lc: Grasp-matrix normalisation (Lc in [m] or ``"unit"``).
        load_fraction: Share of the object's mass and inertia this arm carries (1/n for n arms).
        progress: Called as ``progress(done, total)`` with candidates solved so far (IK is the slow part).
    """
    K, nq, nv, m = len(path.t), robot.nq, robot.nv, len(space.rows)
    ees = ee_trajectories(path, candidates)

    cand_idx: list[int] = []
    names: list[str] = []
    reasons: list[str] = []
    paths: list[NDArray[np.float64] | None] = []
    postures: list[NDArray[np.float64] | None] = []
    C = len(candidates)
    chunk = max(1, -(-C // 20))
    per_candidate: list[list] = []
    for start in range(0, C, chunk):
        stop = min(C, start + chunk)
        sub = EETrajectory(t=ees.t, p=ees.p[start:stop], R=ees.R[start:stop], twist=ees.twist[start:stop],
                           accel=ees.accel[start:stop], r_world=ees.r_world[start:stop])
        per_candidate += solver.branches_many(robot, sub, space)
        if progress is not None:
            progress(stop, C)
    for ci, branches in enumerate(per_candidate):
        for branch in branches:
            reason = branch.reason
            if branch.q is not None and not reason:
                reason = check_limits(robot, branch.q, path.t)
            cand_idx.append(ci)
            names.append(branch.name)
            reasons.append(reason)
            paths.append(branch.q)
            postures.append(branch.posture)
    N = len(cand_idx)
    ci_arr = np.array(cand_idx, dtype=np.int64)
    q = np.full((N, K, nq), np.nan)
    for i, qi in enumerate(paths):
        if qi is not None:
            q[i] = qi
    qd = np.full((N, K, nv), np.nan)
    qdd = np.full((N, K, nv), np.nan)
    tau = np.full((N, K, nv), np.nan)
    J = np.full((N, K, m, nv), np.nan)
    D = np.full((N, K), np.nan)
    P = np.full((N, K), np.nan)

    good = np.array([not r for r in reasons], dtype=bool)
    gi = np.flatnonzero(good)
    r_world = ees.r_world
    if gi.size:
        twist = ees.twist[ci_arr[gi]].reshape(-1, 6)
        accel = ees.accel[ci_arr[gi]].reshape(-1, 6)
        posture = None
        if any(postures[i] is not None for i in gi):
            posture = np.repeat(np.array([postures[i] if postures[i] is not None else q[i, 0] for i in gi]), K,
                                axis=0)
        motion = joint_motion_stacked(robot, q[gi].reshape(-1, nq), twist, accel, space, posture)
        ratio = motion.jacobian_ratio.reshape(gi.size, K)
        J[gi] = motion.J.reshape(gi.size, K, m, nv)
        qd[gi] = motion.qd.reshape(gi.size, K, nv)
        qdd[gi] = motion.qdd.reshape(gi.size, K, nv)
        for row, i in enumerate(gi.tolist()):
            bad = ratio[row] < SINGULAR_RATIO
            if bad.any():
                k = int(np.argmax(bad))
                reasons[i] = (f"singular task Jacobian at t = {path.t[k]:.4g} s "
                              f"(sigma_min/sigma_max = {ratio[row, k]:.3g})")
        good = np.array([not r for r in reasons], dtype=bool)
        _torques(robot, obj, candidates, ci_arr, good, q, qd, qdd, tau, gravity, load_fraction)
        gi = np.flatnonzero(good)
        D[gi] = manipulability(object_jacobian(r_world[ci_arr[gi]], J[gi], space))
        P[gi] = actuator_power(tau[gi], qd[gi])
    # Singular values of G_hat(R r_p) equal those of G_hat(r_p): G(R r) = diag(R, R) G(r) diag(R, R)^T
    # (planar: R about z), so CN is constant along the path; one decomposition per candidate.
    r_object = np.array([c.r_p for c in candidates]).reshape(len(candidates), 3)
    CN_c = inverse_condition_number(grasp_matrix(r_object, space, lc))
    CN = np.where(good[:, None], CN_c[ci_arr][:, None], np.nan) * np.ones((1, K))
    return PairSeries(
        candidate_index=ci_arr,
        branches=np.array(names, dtype=str),
        reasons=np.array(reasons, dtype=object).astype(str),
        q=q, qd=qd, qdd=qdd, tau=tau, J=J, CN=CN, D=D, P=P,
    )


def _torques(robot: Robot, obj: GraspObject, candidates: Sequence[Candidate], ci: NDArray[np.int64],
             good: NDArray[np.bool_], q: NDArray[np.float64], qd: NDArray[np.float64], qdd: NDArray[np.float64],
             tau: NDArray[np.float64], gravity: NDArray[np.float64], load_fraction: float) -> None:
    """Fill ``tau`` by RNEA with the object fused to the last link, swapping the payload once per candidate.

    Pairs are grouped by candidate, so one pass over the stacked samples changes the payload only
    when the candidate changes.
    """
    nq, nv = q.shape[-1], qd.shape[-1]
    rows = np.flatnonzero(good)
    order = rows[np.argsort(ci[rows], kind="stable")]
    K = q.shape[1]
    qs, vs, as_ = q[order].reshape(-1, nq), qd[order].reshape(-1, nv), qdd[order].reshape(-1, nv)
    owner = np.repeat(ci[order], K)
    switch = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]])
    bounds = np.r_[switch, len(owner)]
    out = np.empty((len(owner), nv))
    model, data = robot.model, robot.data
    gravity_before = model.gravity.linear.copy()
    model.gravity.linear = np.asarray(gravity, dtype=float)
    try:
        for start, stop in zip(bounds[:-1], bounds[1:], strict=True):
            cand = candidates[int(owner[start])]
            RgT = cand.R_g.T
            set_payload(robot, load_fraction * obj.mass, -RgT @ cand.r_p,
                        load_fraction * (RgT @ obj.inertia @ cand.R_g))
            for k in range(start, stop):
                out[k] = pin.rnea(model, data, qs[k], vs[k], as_[k])
    finally:
        clear_payload(robot)
        model.gravity.linear = gravity_before
    tau[order] = out.reshape(len(order), K, nv)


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
                    feasible: NDArray[np.bool_]) -> ActuatorLimits:
    """Peak |tau| / effort and |qd| / velocity per pair (joints with a zero limit are skipped)."""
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
