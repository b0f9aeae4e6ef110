"""Numerical IK with branches: seeded damped least squares on SE(3), dedup, tracking along a path.

Branches are the distinct IK solutions at t = 0 found from reproducible seeded starts
(uniform within the joint limits); for a redundant arm each start is first slid along its
self-motion to the nearest minimum of a joint-centring cost, so that the branches are isolated
postures. Each branch is tracked sample by sample: a predictor (for a redundant arm an RK4
integration of ``qd = J^+ v_ee``, the minimum-norm rates, so that its path is consistent with
the rates :func:`mag.kinematics.joint_motion_stacked` reports; for a square arm a first-order
step), then a damped Newton corrector with minimum-norm steps removes the drift. A corrector
that does not converge, or that moves the joints by more than :attr:`NumericalIK.jump_tolerance`,
means the branch is lost.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag.ik import BranchPath, PerPathSolver
from mag.kinematics import LWA, EETrajectory, null_space_velocity, redundant_rates
from mag.robot import Robot
from mag.task import TaskSpace


class JointMasks(NamedTuple):
    """Coordinate masks of a model: bounded revolute angles (2 pi periodic) and 1-DoF joints."""

    revolute_q: NDArray[np.bool_]
    revolute_v: NDArray[np.bool_]
    one_dof_q: NDArray[np.bool_]


def joint_masks(model: pin.Model) -> JointMasks:
    """The :class:`JointMasks` of ``model``."""
    rev = [j for j in range(1, model.njoints)
           if model.nqs[j] == 1 and model.joints[j].shortname().startswith("JointModelR")]
    one = [j for j in range(1, model.njoints) if model.nqs[j] == 1]
    masks = []
    for size, index, joints in ((model.nq, model.idx_qs, rev), (model.nv, model.idx_vs, rev),
                                (model.nq, model.idx_qs, one)):
        m = np.zeros(size, dtype=bool)
        m[[index[j] for j in joints]] = True
        masks.append(m)
    return JointMasks(*masks)


@dataclass
class NumericalIK(PerPathSolver):
    """Seeded damped-least-squares IK with branch tracking (works for any serial arm).

    Attributes:
        seeds: Number of random starts at t = 0.
        seed: Random seed (reproducible starts).
        tolerance: Convergence threshold on the task-space error norm [m, rad].
        max_iterations: Newton iterations per solve.
        damping: Levenberg-Marquardt damping lambda^2 of the DLS step.
        branch_tolerance: Two solutions closer than this (max joint distance, revolute angles
            compared modulo 2 pi) [rad or m] are one branch.
        jump_tolerance: Largest Newton correction after the predictor before a branch counts as lost [rad].
        substeps: RK4 substeps between samples (redundant arms).
        max_branches: Keep at most this many branches (the ones found most often, then in order).
    """

    seeds: int = 48
    seed: int = 0
    tolerance: float = 1e-11
    max_iterations: int = 100
    damping: float = 1e-8
    branch_tolerance: float = 1e-3
    jump_tolerance: float = 1e-2
    substeps: int = 1
    max_branches: int = 16
    _masks: tuple[int, JointMasks] | None = field(default=None, init=False, repr=False, compare=False)

    def masks(self, robot: Robot) -> JointMasks:
        """Joint masks of ``robot`` (computed once per model)."""
        if self._masks is None or self._masks[0] != id(robot.model):
            self._masks = (id(robot.model), joint_masks(robot.model))
        return self._masks[1]

    # ------------------------------------------------------------------ solving
    def _error(self, robot: Robot, q: NDArray[np.float64], target: pin.SE3, rows: list[int]
               ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World-aligned SE(3) error ``blkdiag(R, R) log6(M^-1 T)`` on the task rows, and the task Jacobian."""
        model, data, fid = robot.model, robot.data, robot.ee_frame_id
        J = pin.computeFrameJacobian(model, data, q, fid, LWA)
        M = data.oMf[fid]
        nu = pin.log6(M.actInv(target)).vector
        R = M.rotation
        err = np.concatenate([R @ nu[:3], R @ nu[3:]])
        return err[rows], J[rows]

    def solve(self, robot: Robot, q0: NDArray[np.float64], target: pin.SE3, rows: list[int]
              ) -> tuple[NDArray[np.float64], bool]:
        """Damped least squares (minimum-norm steps) from ``q0`` to ``target``.

        Returns:
            ``(q, converged)``: converged when the task-space error norm is below :attr:`tolerance`.
        """
        model = robot.model
        q = q0.copy()
        eye = self.damping * np.eye(len(rows))
        for _ in range(self.max_iterations):
            err, J = self._error(robot, q, target, rows)
            if float(np.linalg.norm(err)) < self.tolerance:
                return q, True
            q = pin.integrate(model, q, J.T @ np.linalg.solve(J @ J.T + eye, err))
        err, _ = self._error(robot, q, target, rows)
        return q, bool(np.linalg.norm(err) < self.tolerance)

    def posture_optimal(self, robot: Robot, q: NDArray[np.float64], target: pin.SE3, rows: list[int],
                        posture: NDArray[np.float64], scale: NDArray[np.float64]
                        ) -> tuple[NDArray[np.float64], bool]:
        """Slide a redundant arm's solution along its self-motion to the nearest local minimum of
        ``c(q) = sum(((q - posture) / scale)^2)`` while reaching ``target``.

        Projected gradient in the metric ``W = diag(1 / scale^2)``: ``dq = -0.5 N_W (q - posture)``
        with ``N_W = I - W^-1 J^T (J W^-1 J^T)^-1 J``, each step (at most 0.1 rad, halved until the
        corrected point lowers c) followed by a DLS correction back onto the target. Converged when
        the step is below 1e-9 rad; a start that does not converge within 300 steps is dropped (so
        branches do not depend on where a start stopped).
        """
        model = robot.model
        W_inv = scale**2

        def cost(x: NDArray[np.float64]) -> float:
            return float(np.sum((pin.difference(model, posture, x) / scale) ** 2))

        q, ok = self.solve(robot, self._wrapped(robot, q), target, rows)
        if not ok:
            return q, False
        for _ in range(300):
            J = pin.computeFrameJacobian(model, robot.data, q, robot.ee_frame_id, LWA)[rows]
            JW = J * W_inv
            d = pin.difference(model, posture, q)
            dq = -0.5 * (d - JW.T @ np.linalg.solve(JW @ J.T, J @ d))
            size = float(np.max(np.abs(dq)))
            if size < 1e-9:
                return q, True
            step = dq * min(1.0, 0.1 / size)
            c0 = cost(q)
            for _attempt in range(8):
                q_try, ok = self.solve(robot, pin.integrate(model, q, step), target, rows)
                if ok and cost(q_try) < c0:
                    q = q_try
                    break
                step = 0.5 * step
            else:
                return q, size < 1e-6
        return q, False

    def _wrapped(self, robot: Robot, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Revolute angles wrapped into (-pi, pi]."""
        mask = self.masks(robot).revolute_q
        q = q.copy()
        q[mask] = np.pi - np.mod(np.pi - q[mask], 2 * np.pi)
        return q

    # ------------------------------------------------------------------ branches at t = 0
    def _seeds(self, robot: Robot) -> list[NDArray[np.float64]]:
        model = robot.model
        rng = np.random.default_rng(self.seed)
        lo = np.where(np.isfinite(model.lowerPositionLimit), model.lowerPositionLimit, -np.pi)
        hi = np.where(np.isfinite(model.upperPositionLimit), model.upperPositionLimit, np.pi)
        lo, hi = np.maximum(lo, -np.pi), np.minimum(hi, np.pi)
        starts = []
        for _ in range(self.seeds):
            v = np.zeros(model.nv)
            q = pin.neutral(model)
            # sample each joint uniformly within its limits (continuous joints: an angle in [-pi, pi])
            for j in range(1, model.njoints):
                iq, nq_j, iv = model.idx_qs[j], model.nqs[j], model.idx_vs[j]
                if nq_j == 1:
                    q[iq] = rng.uniform(lo[iq], hi[iq])
                else:
                    v[iv] = rng.uniform(-np.pi, np.pi)
            starts.append(pin.integrate(model, q, v))
        return starts

    def _canonical(self, robot: Robot, q: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """Revolute angles shifted by 2 pi multiples into (-pi, pi] (or into the limits); None if impossible."""
        model = robot.model
        masks = self.masks(robot)
        mask = masks.revolute_q
        q = self._wrapped(robot, q)
        lo, hi = model.lowerPositionLimit, model.upperPositionLimit
        for i in np.flatnonzero(mask):
            if q[i] < lo[i]:
                q[i] += 2 * np.pi * np.ceil((lo[i] - q[i]) / (2 * np.pi))
            elif q[i] > hi[i]:
                q[i] -= 2 * np.pi * np.ceil((q[i] - hi[i]) / (2 * np.pi))
        if np.any(masks.one_dof_q & ((q < lo - 1e-12) | (q > hi + 1e-12))):
            return None
        return q

    def _distance(self, robot: Robot, a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
        d = pin.difference(robot.model, a, b)
        mask_v = self.masks(robot).revolute_v
        d[mask_v] = np.pi - np.mod(np.pi - d[mask_v], 2 * np.pi)
        return float(np.max(np.abs(d)))

    def start_branches(self, robot: Robot, target: pin.SE3, space: TaskSpace) -> list[NDArray[np.float64]]:
        """Distinct IK solutions at one pose, deduplicated (see :attr:`branch_tolerance`), in a stable order."""
        rows = list(space.rows)
        model = robot.model
        redundant = robot.nv > len(rows)
        lo, hi = model.lowerPositionLimit, model.upperPositionLimit
        bounded = np.isfinite(lo) & np.isfinite(hi) & (hi - lo < 1e3)
        posture = np.where(bounded, 0.5 * (lo + hi), pin.neutral(model))
        scale_q = np.where(bounded, 0.5 * (hi - lo), np.pi)
        scale = np.ones(robot.nv)
        for j in range(1, model.njoints):
            if model.nqs[j] == 1:
                scale[model.idx_vs[j]] = scale_q[model.idx_qs[j]]
            else:
                scale[model.idx_vs[j]:model.idx_vs[j] + model.nvs[j]] = np.pi
        found: list[NDArray[np.float64]] = []
        hits: list[int] = []
        for q0 in self._seeds(robot):
            q, ok = self.solve(robot, q0, target, rows)
            if ok and redundant:
                q, ok = self.posture_optimal(robot, q, target, rows, posture, scale)
            if not ok:
                continue
            qc = self._canonical(robot, q)
            if qc is None:
                continue
            for i, other in enumerate(found):
                if self._distance(robot, qc, other) < self.branch_tolerance:
                    hits[i] += 1
                    break
            else:
                found.append(qc)
                hits.append(1)
        order = sorted(range(len(found)), key=lambda i: tuple(np.round(found[i], 6)))
        order = sorted(order, key=lambda i: -hits[i])[: self.max_branches]
        order = sorted(order, key=lambda i: tuple(np.round(found[i], 6)))
        return [found[i] for i in order]

    # ------------------------------------------------------------------ tracking
    def _rates(self, robot: Robot, q: NDArray[np.float64], v: NDArray[np.float64], rows: list[int],
               posture: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """``J^+ v`` plus, with a posture, the null-space pull of :func:`mag.kinematics.joint_motion_stacked`."""
        J = pin.computeFrameJacobian(robot.model, robot.data, q, robot.ee_frame_id, LWA)[rows]
        J_sharp = J.T @ np.linalg.inv(J @ J.T)
        z = None if posture is None else null_space_velocity(robot, q[None], posture[None])
        return redundant_rates(J[None], J_sharp[None], v[None], z)[0]

    def _predict(self, robot: Robot, q0: NDArray[np.float64], v: NDArray[np.float64], a: NDArray[np.float64],
                 k: int, dt: float, rows: list[int], posture: NDArray[np.float64] | None) -> NDArray[np.float64]:
        """Joint configuration at sample k + 1 predicted from sample k.

        Redundant arms (``posture`` given) integrate ``qd = J^+ v(t) + N z(q)`` with RK4
        (``substeps`` per interval, v(t) a cubic Hermite of the sampled task velocity and acceleration),
        so that the tracked path is the one whose rates the evaluator reports. Square arms have a unique
        local solution: a first-order step is enough for the corrector.
        """
        model = robot.model
        if posture is None:
            qd = self._rates(robot, q0, v[k], rows)
            return pin.integrate(model, q0, dt * qd)
        h = dt / self.substeps
        qp = q0
        for s in range(self.substeps):
            t0 = s * h

            def vel(tau: float) -> NDArray[np.float64]:
                u = tau / dt
                h00, h10 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u
                h01, h11 = -2 * u**3 + 3 * u**2, u**3 - u**2
                return h00 * v[k] + h10 * dt * a[k] + h01 * v[k + 1] + h11 * dt * a[k + 1]

            k1 = self._rates(robot, qp, vel(t0), rows, posture)
            k2 = self._rates(robot, pin.integrate(model, qp, 0.5 * h * k1), vel(t0 + 0.5 * h), rows, posture)
            k3 = self._rates(robot, pin.integrate(model, qp, 0.5 * h * k2), vel(t0 + 0.5 * h), rows, posture)
            k4 = self._rates(robot, pin.integrate(model, qp, h * k3), vel(t0 + h), rows, posture)
            qp = pin.integrate(model, qp, h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4))
        return qp

    def track(self, robot: Robot, q_start: NDArray[np.float64], ee: EETrajectory, space: TaskSpace
              ) -> tuple[NDArray[np.float64] | None, str]:
        """Follow one branch along the EE path; ``(q path, "")`` or ``(None, reason)``."""
        rows = list(space.rows)
        model = robot.model
        K = len(ee.t)
        q = np.empty((K, model.nq))
        targets = [pin.SE3(ee.R[k], ee.p[k]) for k in range(K)]
        qk, ok = self.solve(robot, q_start, targets[0], rows)
        if not ok:
            return None, "IK did not converge at t = 0 s"
        q[0] = qk
        v, a = ee.twist[:, rows], ee.accel[:, rows]
        posture = q[0].copy() if robot.nv > len(rows) else None
        for k in range(K - 1):
            dt = ee.t[k + 1] - ee.t[k]
            try:
                qp = self._predict(robot, q[k], v, a, k, dt, rows, posture)
            except np.linalg.LinAlgError:
                return None, f"branch lost at t = {ee.t[k + 1]:.4g} s (singular Jacobian)"
            qn, ok = self.solve(robot, qp, targets[k + 1], rows)
            jump = float(np.max(np.abs(pin.difference(model, qp, qn))))
            if not ok or jump > self.jump_tolerance:
                return None, (f"branch lost at t = {ee.t[k + 1]:.4g} s (IK correction {jump:.3g} rad > "
                              f"{self.jump_tolerance:g} or no convergence)")
            q[k + 1] = qn
        return q, ""

    def branches(self, robot: Robot, ee: EETrajectory, space: TaskSpace) -> list[BranchPath]:
        """Branches at t = 0, each tracked along the path (named b1, b2, ... in a stable order)."""
        starts = self.start_branches(robot, pin.SE3(ee.R[0], ee.p[0]), space)
        if not starts:
            return [BranchPath("b1", None, f"unreachable at t = {ee.t[0]:.4g} s (no IK solution from "
                                          f"{self.seeds} starts)")]
        out = []
        redundant = robot.nv > len(space.rows)
        for i, q0 in enumerate(starts, start=1):
            q, reason = self.track(robot, q0, ee, space)
            out.append(BranchPath(f"b{i}", q, reason, posture=q[0].copy() if redundant and q is not None else None))
        return out
