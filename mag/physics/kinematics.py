"""EE trajectories of a grasp, task Jacobians and joint rates by differential kinematics."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag._arrays import cross_rows, skew
from mag.inputs.candidates import Candidate
from mag.inputs.robot import Robot
from mag.inputs.task import ObjectTrajectory, TaskSpace
from mag.physics.chain_rates import chain_bias, chain_jacobian_rate, is_one_dof_chain

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

SINGULAR_RATIO = 1e-9
"""A task Jacobian with sigma_min / sigma_max below this is singular (docs/method.md#feasibility)."""


@dataclass(frozen=True)
class EETrajectory:
    """Tool-frame paths of grasp candidates, world frame (docs/method.md#end-effector-path).

    Arrays carry an optional leading candidate axis C: (C, K, ...) for a batch, (K, ...) for one.

    Attributes:
        t: (K,) times [s].
        p: ([C,] K, 3) EE position [m].
        R: ([C,] K, 3, 3) EE orientation.
        twist: ([C,] K, 6) world-aligned EE twist [v; omega] in [m/s; rad/s].
        accel: ([C,] K, 6) classical EE acceleration [a; alpha] in [m/s^2; rad/s^2].
        r_world: ([C,] K, 3) grasp point seen from the COM, world axes (``R r_p``) [m].
    """

    t: NDArray[np.float64]
    p: NDArray[np.float64]
    R: NDArray[np.float64]
    twist: NDArray[np.float64]
    accel: NDArray[np.float64]
    r_world: NDArray[np.float64]

    def __len__(self) -> int:
        """Number of candidates of a batch."""
        return 0 if self.p.ndim == 2 else int(self.p.shape[0])

    def batched(self) -> EETrajectory:
        """This unbatched path as a batch of one candidate."""
        return EETrajectory(t=self.t, p=self.p[None], R=self.R[None], twist=self.twist[None],
                            accel=self.accel[None], r_world=self.r_world[None])

    def at(self, i: int) -> EETrajectory:
        """Candidate ``i`` of a batch, unbatched."""
        return EETrajectory(t=self.t, p=self.p[i], R=self.R[i], twist=self.twist[i], accel=self.accel[i],
                            r_world=self.r_world[i])


def ee_trajectories(obj_path: ObjectTrajectory, candidates: Sequence[Candidate]) -> EETrajectory:
    """Rigid-grasp EE paths of all candidates at once (batched over C candidates).

    ``p_ee = p + R r_p``, ``R_ee = R R_g``, ``v_ee = v + omega x R r_p``,
    ``a_ee = a + alpha x R r_p + omega x (omega x R r_p)`` (docs/method.md#end-effector-path).
    """
    r_p = np.array([c.r_p for c in candidates]).reshape(len(candidates), 3)
    R_g = np.array([c.R_g for c in candidates]).reshape(len(candidates), 3, 3)
    r = np.einsum("kij,cj->cki", obj_path.R, r_p)
    w, al = obj_path.omega[None], obj_path.alpha[None]
    v = obj_path.v[None] + cross_rows(w, r)
    a = obj_path.a[None] + cross_rows(al, r) + cross_rows(w, cross_rows(w, r))
    C, K = r.shape[:2]
    return EETrajectory(
        t=obj_path.t,
        p=obj_path.p[None] + r,
        R=np.einsum("kij,cjl->ckil", obj_path.R, R_g),
        twist=np.concatenate([v, np.broadcast_to(w, (C, K, 3))], axis=-1),
        accel=np.concatenate([a, np.broadcast_to(al, (C, K, 3))], axis=-1),
        r_world=r,
    )


def ee_trajectory(obj_path: ObjectTrajectory, candidate: Candidate) -> EETrajectory:
    """The EE path of one candidate (unbatched :func:`ee_trajectories`)."""
    return ee_trajectories(obj_path, [candidate]).at(0)


@dataclass(frozen=True)
class JointMotion:
    """Joint path and rates at M stacked samples (any mix of pairs and times).

    Attributes:
        q: (M, nq) configurations.
        qd: (M, nv) joint velocities [rad/s] (NaN where J is singular).
        qdd: (M, nv) joint accelerations [rad/s^2] (NaN where J is singular).
        J: (M, m, nv) task Jacobians (rows of the world-aligned frame Jacobian).
        jacobian_ratio: (M,) sigma_min / sigma_max of J where it is near or below
            :data:`SINGULAR_RATIO`, a certified lower bound of it elsewhere.
    """

    q: NDArray[np.float64]
    qd: NDArray[np.float64]
    qdd: NDArray[np.float64]
    J: NDArray[np.float64]
    jacobian_ratio: NDArray[np.float64]


def frame_jacobians(robot: Robot, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """(M, 6, nv) world-aligned tool-frame Jacobians at (M, nq) configurations, all six rows."""
    model, data, fid = robot.model, robot.data, robot.ee_frame_id
    out = np.empty((len(q), 6, robot.nv))
    jacobian = pin.computeFrameJacobian  # bound once: the loop is Python-call bound
    for k, qk in enumerate(q):
        out[k] = jacobian(model, data, qk, fid, LWA)
    return out


def _task_rows(x: NDArray[np.float64], space: TaskSpace) -> NDArray[np.float64]:
    """The task space's rows (axis 1) of a stack of six-row quantities."""
    return x if space is TaskSpace.SPATIAL else x[:, list(space.rows)]


def singular_value_ratio(J: NDArray[np.float64]) -> NDArray[np.float64]:
    """sigma_min / sigma_max of each (m, n) matrix of a stack, in one batched SVD (0 for a zero matrix)."""
    sv = np.linalg.svd(J, compute_uv=False)
    top = sv[..., 0]
    return np.where(top > 0, sv[..., -1] / np.where(top > 0, top, 1.0), 0.0)


def checked_pseudo_inverse(J: NDArray[np.float64], tol: float = SINGULAR_RATIO
                           ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Batched ``J^#`` with a singularity test, decomposing only the matrices that need it.

    ``J^#`` is the inverse of a square J or the right inverse ``J^T (J J^T)^-1`` of a wide J.
    With ``A = J`` (square) or ``A = J J^T`` (wide), ``1 / (|A|_F |A^-1|_F)`` is a lower bound of
    cond(A)^-1 (within a factor m), and cond(A) = cond(J) or cond(J)^2. Where that bound clears
    ``tol`` the matrix is certainly regular; elsewhere sigma_min / sigma_max is computed exactly by SVD.

    Args:
        J: (M, m, n) task Jacobians, m <= n.
        tol: Singularity threshold on sigma_min / sigma_max.

    Returns:
        ``(J_sharp, ratio, regular)``: (M, n, m) right inverses (garbage where singular),
        (M,) sigma_min / sigma_max where below the certified band and a lower bound of it
        elsewhere, and the (M,) mask ``ratio >= tol``.
    """
    m, n = J.shape[1:]
    A = J if m == n else J @ np.swapaxes(J, 1, 2)
    try:
        with np.errstate(all="ignore"):
            A_inv = np.linalg.inv(A)
            bound = 1.0 / np.sqrt(np.einsum("kij,kij->k", A, A) * np.einsum("kij,kij->k", A_inv, A_inv))
    except np.linalg.LinAlgError:  # an exactly singular matrix in the batch
        A_inv = np.full_like(A, np.nan)
        bound = np.zeros(len(J))
    if m != n:
        bound = np.sqrt(bound)
    ratio = np.where(np.isfinite(bound), bound, 0.0)
    unsure = ~(ratio >= tol)
    if unsure.any():
        ratio[unsure] = singular_value_ratio(J[unsure])
    regular = ratio >= tol
    if np.isnan(A_inv).any() and regular.any():
        A_inv[regular] = np.linalg.inv(A[regular])
    J_sharp = A_inv if m == n else np.swapaxes(J, 1, 2) @ A_inv
    return np.asarray(J_sharp, dtype=np.float64), ratio, regular


def apply(A: NDArray[np.float64], x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Batched matrix-vector product ``A[k] @ x[k]``: (M, n, m) x (M, m) -> (M, n)."""
    return np.einsum("kij,kj->ki", A, x)


def classical_bias(robot: Robot, q: NDArray[np.float64], qd: NDArray[np.float64],
                   space: TaskSpace, J6: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """(M, m) ``Jdot qd``: the tool frame's classical acceleration at (q, qd, qdd = 0), world-aligned.

    On a chain of 1-DoF joints, given its (M, 6, nv) six-row Jacobians ``J6`` at ``q``, the bias
    comes from J6's columns (:func:`mag.physics.chain_rates.chain_bias`, an exact identity). Otherwise
    :func:`pinocchio_classical_bias`.
    """
    if J6 is not None and is_one_dof_chain(robot.model):
        return _task_rows(chain_bias(J6, qd), space)
    return pinocchio_classical_bias(robot, q, qd, space)


def pinocchio_classical_bias(robot: Robot, q: NDArray[np.float64], qd: NDArray[np.float64],
                             space: TaskSpace) -> NDArray[np.float64]:
    """(M, m) ``Jdot qd`` by ``forwardKinematics(q, qd, 0)`` then ``getFrameClassicalAcceleration``.

    (Not ``getFrameJacobianTimeVariation @ qd``, which misses the classical term.)
    """
    model, data, fid = robot.model, robot.data, robot.ee_frame_id
    zero = np.zeros(robot.nv)
    out = np.empty((len(q), 6))
    kinematics, acceleration = pin.forwardKinematics, pin.getFrameClassicalAcceleration
    for k, (qk, vk) in enumerate(zip(q, qd, strict=True)):
        kinematics(model, data, qk, vk, zero)
        out[k] = acceleration(model, data, fid, LWA).vector
    return _task_rows(out, space)


def jacobian_time_derivatives(robot: Robot, q: NDArray[np.float64], qd: NDArray[np.float64],
                              space: TaskSpace, J6: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """(M, m, nv) exact time derivatives of the world-aligned task Jacobian at (q, qd).

    On a chain of 1-DoF joints, given its (M, 6, nv) six-row Jacobians ``J6`` at ``q``, from J6's
    columns (:func:`mag.physics.chain_rates.chain_jacobian_rate`). Otherwise
    :func:`pinocchio_jacobian_time_derivatives`.
    """
    if J6 is not None and is_one_dof_chain(robot.model):
        return _task_rows(chain_jacobian_rate(J6, qd), space)
    return pinocchio_jacobian_time_derivatives(robot, q, qd, space)


def pinocchio_jacobian_time_derivatives(robot: Robot, q: NDArray[np.float64], qd: NDArray[np.float64],
                                        space: TaskSpace) -> NDArray[np.float64]:
    """(M, m, nv) time derivatives of the world-aligned task Jacobian, from Pinocchio's LOCAL ones.

    Built from Pinocchio's LOCAL Jacobian J_l and its time variation dJ_l (the true derivative
    of the body Jacobian): ``d/dt J_lwa = blkdiag(R, R) dJ_l + blkdiag([w]x R, [w]x R) J_l``,
    with w the world angular velocity of the frame. ``Jdot qd`` is then the classical bias.
    """
    model, data, fid = robot.model, robot.data, robot.ee_frame_id
    LOCAL = pin.ReferenceFrame.LOCAL
    M, nv = len(q), robot.nv
    J_l = np.empty((M, 6, nv))
    dJ_l = np.empty((M, 6, nv))
    R = np.empty((M, 3, 3))
    for k in range(M):
        pin.computeJointJacobiansTimeVariation(model, data, q[k], qd[k])
        R[k] = pin.updateFramePlacement(model, data, fid).rotation
        J_l[k] = pin.getFrameJacobian(model, data, fid, LOCAL)
        dJ_l[k] = pin.getFrameJacobianTimeVariation(model, data, fid, LOCAL)
    w = np.einsum("kij,kj->ki", R, np.einsum("kij,kj->ki", J_l[:, 3:], qd))
    WR = skew(w) @ R  # [w]x R
    out = np.empty((M, 6, nv))
    out[:, :3] = R @ dJ_l[:, :3] + WR @ J_l[:, :3]
    out[:, 3:] = R @ dJ_l[:, 3:] + WR @ J_l[:, 3:]
    return _task_rows(out, space)


NULL_SPACE_GAIN = 1.0
"""Gain k [1/s] of the redundant arms' null-space pull ``z = -k (q - q_posture)`` towards a posture."""


def null_space_velocity(robot: Robot, q: NDArray[np.float64], posture: NDArray[np.float64]) -> NDArray[np.float64]:
    """(M, nv) ``z = -k (q - q_posture)`` (Pinocchio difference, so continuous joints work) [rad/s]."""
    return np.array([-NULL_SPACE_GAIN * pin.difference(robot.model, p, x) for x, p in zip(q, posture, strict=True)])


def redundant_rates(J: NDArray[np.float64], J_sharp: NDArray[np.float64], v: NDArray[np.float64],
                    z: NDArray[np.float64] | None) -> NDArray[np.float64]:
    """``qd = J^+ v + (I - J^+ J) z`` for stacked wide Jacobians (``z = None``: minimum norm)."""
    qd = apply(J_sharp, v)
    if z is not None:
        qd = qd + z - apply(J_sharp, apply(J, z))
    return qd


def joint_motion_held(robot: Robot, q: NDArray[np.float64], twist: NDArray[np.float64],
                      accel: NDArray[np.float64], space: TaskSpace, held: NDArray[np.bool_]) -> JointMotion:
    """Joint rates of a redundant arm that holds the joints of ``held`` still (docs/method.md#redundant-arms).

    With the free columns ``J_f`` of the task Jacobian square: ``qd_f = J_f^-1 v``,
    ``qdd_f = J_f^-1 (a - Jdot qd)``, and ``qd = qdd = 0`` on the held joints. The singularity
    test is on ``J_f`` (the matrix the rates invert); the returned ``J`` is the whole arm's.

    Args:
        robot: The arm.
        q: (M, nq) configurations.
        twist: (M, 6) EE twists [v; omega], world-aligned [m/s, rad/s].
        accel: (M, 6) classical EE accelerations, world-aligned [m/s^2, rad/s^2].
        space: Task space selecting the rows.
        held: (nv,) True on the held joints; the others must be as many as the task rows.
    """
    rows = list(space.rows)
    free = np.flatnonzero(~held)
    J6 = frame_jacobians(robot, q)
    J = _task_rows(J6, space)
    Jf = J[:, :, free]
    Jf_inv, ratio, ok = checked_pseudo_inverse(Jf)
    qd = np.full((len(q), robot.nv), np.nan)
    qdd = np.full((len(q), robot.nv), np.nan)
    if ok.any():
        pick = slice(None) if bool(ok.all()) else ok
        qd_ok = np.zeros((len(q[pick]), robot.nv))
        qd_ok[:, free] = apply(Jf_inv[pick], twist[pick][:, rows])
        qdd_ok = np.zeros_like(qd_ok)
        bias = classical_bias(robot, q[pick], qd_ok, space, J6[pick])
        qdd_ok[:, free] = apply(Jf_inv[pick], accel[pick][:, rows] - bias)
        qd[pick] = qd_ok
        qdd[pick] = qdd_ok
    return JointMotion(q=q, qd=qd, qdd=qdd, J=J, jacobian_ratio=ratio)


def joint_motion_stacked(robot: Robot, q: NDArray[np.float64], twist: NDArray[np.float64],
                         accel: NDArray[np.float64], space: TaskSpace,
                         posture: NDArray[np.float64] | None = None) -> JointMotion:
    """Joint rates by differential kinematics at M stacked samples (docs/method.md#joint-rates), never by differences.

    Square J: ``qd = J^-1 v``, ``qdd = J^-1 (a - Jdot qd)``. Redundant (wide) J, with the
    null-space pull ``z = -k (q - q_posture)`` (:data:`NULL_SPACE_GAIN`; none without ``posture``)::

        qd  = J^+ v + N z,                                   N = I - J^+ J,  W = (J J^T)^-1
        qdd = J^+ (a - Jdot qd) + N [Jdot^T W (v - J z) - k qd]

    which is the exact time derivative of that qd along the path (so q, qd and qdd are mutually
    consistent when q follows qd, as the numerical IK tracker makes it). Rates are NaN at samples
    whose task Jacobian is singular (ratio below :data:`SINGULAR_RATIO`).

    Args:
        robot: The arm.
        q: (M, nq) configurations.
        twist: (M, 6) EE twists [v; omega], world-aligned.
        accel: (M, 6) classical EE accelerations [a; alpha], world-aligned.
        space: Task space selecting the rows.
        posture: (M, nq) posture each sample's null-space term pulls towards (redundant arms only).
    """
    rows = list(space.rows)
    J6 = frame_jacobians(robot, q)
    J = _task_rows(J6, space)
    J_sharp, ratio, ok = checked_pseudo_inverse(J)
    qd = np.full((len(q), robot.nv), np.nan)
    qdd = np.full((len(q), robot.nv), np.nan)
    if ok.any():
        every = bool(ok.all())
        pick = slice(None) if every else ok
        Js, v, a, qk, J6k = J_sharp[pick], twist[pick][:, rows], accel[pick][:, rows], q[pick], J6[pick]
        if J.shape[1] == J.shape[2]:
            qd_ok = apply(Js, v)
            qdd_ok = apply(Js, a - classical_bias(robot, qk, qd_ok, space, J6k))
        else:
            Jk = J[pick]
            z = None if posture is None else null_space_velocity(robot, qk, posture[pick])
            qd_ok = redundant_rates(Jk, Js, v, z)
            Jdot = jacobian_time_derivatives(robot, qk, qd_ok, space, J6k)
            bias = np.einsum("kij,kj->ki", Jdot, qd_ok)
            rhs = v if z is None else v - apply(Jk, z)
            y = np.linalg.solve(Jk @ np.swapaxes(Jk, 1, 2), rhs[..., None])[..., 0]
            u = np.einsum("kji,kj->ki", Jdot, y)
            if z is not None:
                u = u - NULL_SPACE_GAIN * qd_ok
            qdd_ok = apply(Js, a - bias) + u - apply(Js, apply(Jk, u))
        qd[pick] = qd_ok
        qdd[pick] = qdd_ok
    return JointMotion(q=q, qd=qd, qdd=qdd, J=J, jacobian_ratio=ratio)


def joint_motion(robot: Robot, q: NDArray[np.float64], ee: EETrajectory, space: TaskSpace,
                 posture: NDArray[np.float64] | None = None) -> JointMotion:
    """Joint rates along one EE path: :func:`joint_motion_stacked` with (K, nq) q, the path's twists and,
    for a redundant arm, the branch's (nq,) null-space posture."""
    stacked = None if posture is None else np.broadcast_to(posture, q.shape)
    return joint_motion_stacked(robot, q, ee.twist, ee.accel, space, stacked)
