"""Numerical IK with branches for any serial arm: damped least squares in lockstep over many problems.

Branches are the distinct IK solutions at t = 0 found from reproducible seeded starts (the same
:attr:`NumericalIK.seeds` configurations, uniform within the joint limits, for every candidate).
A redundant arm's solution is first slid along its self-motion to the nearest local minimum of
the joint-centring cost, so that branches are isolated postures; the branch then holds still the
joints that QR pivoting of its task Jacobian ranks last at that posture (its redundancy
parameters) and moves the others as a square arm (docs/method.md#redundant-arms).

Every problem of a batch (all candidates x seeds at t = 0, all branches along the path) advances
in lockstep: one Python loop makes the Pinocchio calls, the damped least-squares algebra runs
stacked in numpy. The seeded starts take their errors from ``pin.log6`` problem by problem (which
solution a random start reaches depends on the last bit of that arithmetic, so it is kept as it
always was); everything else uses the stacked ``log6`` of :mod:`mag.physics.ik.se3_log`. Poses provably
out of reach (:mod:`mag.physics.ik.reach`) get no starts. Tracking is a predictor (``q + dt J_f^+ v`` for
the first two steps, then the quadratic extrapolation ``3 q_k - 3 q_k-1 + q_k-2`` of uniform
samples) and a Newton corrector on the free joints, started from the cubic extrapolation of the
last four samples; a corrector that does not converge, or whose solution is more than
:attr:`NumericalIK.jump_tolerance` from the predictor, sends the branch across the interval in
sub-steps (:meth:`NumericalIK._substeps`), and it is lost when they cannot carry it. The rates the
evaluator reports come from differential kinematics at the tracked configurations, not from the
predictor. Nothing passes between candidates, and the work units are fixed: results do not depend on --jobs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag._arrays import max_abs_last
from mag.inputs.robot import Robot
from mag.inputs.task import TaskSpace
from mag.physics.angles import into_limits, wrap_to_pi
from mag.physics.ik.base import MAX_SUBSTEPS, BranchPath, StartScreen, Targets, screened_start
from mag.physics.ik.labels import name_branches
from mag.physics.ik.reach import out_of_reach
from mag.physics.ik.se3_log import log6_world, poses_between
from mag.physics.kinematics import LWA, EETrajectory
from mag.reasons import Reason, ReasonKind


def _uniform(steps: list[float], k: int, n: int) -> bool:
    """True when the n time steps up to step k (samples k - n + 1 .. k + 1) are equal to step k's
    within ``np.allclose``'s tolerances (rtol 1e-9, atol 1e-8 s)."""
    return k >= n - 1 and all(abs(steps[j] - steps[k]) <= 1e-8 + 1e-9 * abs(steps[k]) for j in range(k - n + 1, k))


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


def null_basis(J: NDArray[np.float64]) -> NDArray[np.float64]:
    """(A, n, n - m) orthonormal bases of the null spaces of (A, m, n) full-row-rank matrices.

    One-dimensional null spaces (n = m + 1) solve ``J[:, :m] x = J[:, m]`` (``n = (x, -1) / |(x, -1)|``);
    the matrices whose first m columns are ill-conditioned for that, and wider ones, take the last
    columns of a complete QR of ``J^T``. The sign of a basis vector is arbitrary.
    """
    A, m, n = J.shape
    if n != m + 1:
        return np.linalg.qr(np.swapaxes(J, 1, 2), mode="complete")[0][:, :, m:]
    out = np.empty((A, n, 1))
    with np.errstate(all="ignore"):
        try:
            x = np.linalg.solve(J[:, :, :m], J[:, :, m:])[:, :, 0]
        except np.linalg.LinAlgError:  # an exactly singular block in the batch
            x = np.full((A, m), np.inf)
        good = np.all(np.abs(x) < 1e6, axis=1)
        out[:, :m, 0] = x
        out[:, m, 0] = -1.0
        out /= np.sqrt(np.einsum("aij,aij->a", out, out))[:, None, None]
    if not good.all():
        bad = ~good
        out[bad] = np.linalg.qr(np.swapaxes(J[bad], 1, 2), mode="complete")[0][:, :, m:]
    return out


SLIDE_PASSES = 3
"""Slides of a redundant start from its canonical angles after the first, where the first ended with an angle a
turn away from them (:meth:`NumericalIK._slid_canonical`)."""


@dataclass
class _Slide:
    """State of the lockstep posture slide (:meth:`NumericalIK.posture_optimal_many`) over M problems.

    ``q`` (M, nq) current points; ``done`` converged; ``alive`` not dropped; ``shrink`` step factor;
    ``W`` (nv,) cost weights [1/rad^2]; ``posture`` (nq,) mid-range posture; ``secant``: the self-motion
    is one-dimensional, and ``n_prev``, ``g_prev``, ``s_prev``, ``history`` hold the last step's
    direction, directional derivative, length along it and whether it was accepted. ``J`` (M, m, nv):
    the task Jacobians at ``q``.
    """

    q: NDArray[np.float64]
    J: NDArray[np.float64]
    W: NDArray[np.float64]
    posture: NDArray[np.float64]
    secant: bool
    done: NDArray[np.bool_]
    alive: NDArray[np.bool_]
    shrink: NDArray[np.float64]
    n_prev: NDArray[np.float64]
    g_prev: NDArray[np.float64]
    s_prev: NDArray[np.float64]
    history: NDArray[np.bool_]

    @classmethod
    def start(cls, q: NDArray[np.float64], J: NDArray[np.float64], W: NDArray[np.float64],
              posture: NDArray[np.float64], secant: bool) -> _Slide:
        """The state before the first step."""
        M = len(q)
        return cls(q, J, W, posture, secant, np.zeros(M, dtype=bool), np.ones(M, dtype=bool), np.ones(M),
                   np.zeros((M, len(W))), np.zeros(M), np.zeros(M), np.zeros(M, dtype=bool))

    def remember(self, active: NDArray[np.int64], s: NDArray[np.float64], n: NDArray[np.float64],
                 better: NDArray[np.bool_]) -> None:
        """Keep the secant history of the ``active`` problems' last step (their ``g_prev`` is already set)."""
        self.s_prev[active] = s
        self.n_prev[active] = n
        self.history[active] = better

    def accept(self, active: NDArray[np.int64], trial: NDArray[np.float64], J: NDArray[np.float64],
               better: NDArray[np.bool_], size: NDArray[np.float64]) -> None:
        """Move to the trial points that lower the cost; halve the others' steps, dropping a problem whose
        step no longer lowers c at 1/256 of its size (a minimum up to that resolution when the step is tiny)."""
        self.q[active[better]] = trial[better]
        self.J[active[better]] = J[better]
        self.shrink[active[better]] = 1.0
        self.shrink[active[~better]] *= 0.5
        small = ~better & (self.shrink[active] < 2.0**-8)
        self.alive[active[small]] = False
        self.done[active[small & (size < 1e-6)]] = True


@dataclass
class NumericalIK:
    """Seeded damped-least-squares IK with branch tracking (works for any serial arm).

    Attributes:
        seeds: Number of seeded starts at t = 0 (the same configurations for every candidate).
        seed: Random seed of the starts.
        tolerance: Convergence threshold on the task-space error norm [m, rad].
        max_iterations: Newton iterations of a solve from a seed.
        damping: Levenberg-Marquardt damping lambda^2 of the DLS step.
        branch_tolerance: Two solutions closer than this (max joint distance, revolute angles
            compared modulo 2 pi) [rad or m] are one branch.
        jump_tolerance: Largest Newton correction after the predictor before a branch counts as lost [rad].
        max_branches: Keep at most this many branches (the ones found most often, then in order).
        posture_steps: Newton steps along the self-motion of a redundant start.
        stall_iterations: A solve whose error has not halved over this many iterations is abandoned.
    """

    seeds: int = 48
    seed: int = 0
    tolerance: float = 1e-11
    max_iterations: int = 100
    damping: float = 1e-8
    branch_tolerance: float = 1e-3
    jump_tolerance: float = 1e-2
    max_branches: int = 16
    posture_steps: int = 300
    stall_iterations: int = 40
    _masks: tuple[int, JointMasks] | None = field(default=None, init=False, repr=False, compare=False)

    def masks(self, robot: Robot) -> JointMasks:
        """Joint masks of ``robot`` (computed once per model)."""
        if self._masks is None or self._masks[0] != id(robot.model):
            self._masks = (id(robot.model), joint_masks(robot.model))
        return self._masks[1]

    # ------------------------------------------------------------------ lockstep solving
    def _errors(self, robot: Robot, q: NDArray[np.float64], targets: Targets, rows: list[int]
                ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(M, m) world-aligned SE(3) errors ``blkdiag(R, R) log6(M^-1 T)`` and (M, m, nv) task Jacobians.

        One Pinocchio call per problem (Jacobian and frame pose); the ``log6`` runs stacked
        (:func:`mag.physics.ik.se3_log.log6_world`, Pinocchio's formulas).
        """
        model, data, fid = robot.model, robot.data, robot.ee_frame_id
        M = len(q)
        J = np.empty((M, 6, robot.nv))
        H = np.empty((M, 4, 4))
        oMf, jacobian = data.oMf, pin.computeFrameJacobian
        for i in range(M):
            J[i] = jacobian(model, data, q[i], fid, LWA)
            H[i] = oMf[fid].homogeneous
        err = log6_world(H, targets.R, targets.p)
        if len(rows) == 6:
            return err, J
        return err[:, rows], J[:, rows]

    def _errors_exact(self, robot: Robot, q: NDArray[np.float64], targets: Targets, rows: list[int]
                      ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """:meth:`_errors` by ``pin.log6`` problem by problem (bit for bit what the seeded starts always used)."""
        model, data, fid = robot.model, robot.data, robot.ee_frame_id
        M = len(q)
        J = np.empty((M, 6, robot.nv))
        err = np.empty((M, 6))
        for i in range(M):
            J[i] = pin.computeFrameJacobian(model, data, q[i], fid, LWA)
            oMf = data.oMf[fid]
            nu = pin.log6(oMf.actInv(targets.pose(i))).vector
            R = oMf.rotation
            err[i, :3] = R @ nu[:3]
            err[i, 3:] = R @ nu[3:]
        return err[:, rows], J[:, rows]

    def _jacobians(self, robot: Robot, q: NDArray[np.float64], rows: list[int]) -> NDArray[np.float64]:
        """(M, m, nv) world-aligned task Jacobians at (M, nq) configurations."""
        model, data, fid = robot.model, robot.data, robot.ee_frame_id
        J = np.empty((len(q), 6, robot.nv))
        for i in range(len(q)):
            J[i] = pin.computeFrameJacobian(model, data, q[i], fid, LWA)
        return J[:, rows]

    def _integrate(self, robot: Robot, q: NDArray[np.float64], dq: NDArray[np.float64]) -> NDArray[np.float64]:
        """``pin.integrate`` over a stack (plain addition when every joint is 1-DoF)."""
        if robot.nq == robot.nv:
            return q + dq
        return np.array([pin.integrate(robot.model, a, b) for a, b in zip(q, dq, strict=True)])

    def solve_many(self, robot: Robot, q0: NDArray[np.float64], targets: Sequence[pin.SE3] | Targets, rows: list[int],
                   free: NDArray[np.bool_] | None = None, max_iterations: int | None = None,
                   exact: bool = False, jacobians: NDArray[np.float64] | None = None
                   ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Damped least squares from (M, nq) starts to M targets, in lockstep.

        Minimum-norm steps ``dq = J^T (J J^T + lambda^2 I)^-1 e`` on the joints of ``free`` ((M, nv)
        masks; all joints when None). A problem stops when its error norm is below
        :attr:`tolerance`, or when its error has not halved over :attr:`stall_iterations` iterations.
        ``exact``: the errors by ``pin.log6`` problem by problem (:meth:`_errors_exact`), as the seeded
        starts use them; otherwise stacked (:meth:`_errors`). ``jacobians``: an (M, m, nv) array that
        receives the task Jacobian (all joints) at each converged solution.

        Returns:
            ``(q, converged)``: (M, nq) and (M,) booleans.
        """
        q = np.array(q0, dtype=float)
        targets = Targets.of(targets)
        M = len(q)
        done = np.zeros(M, dtype=bool)
        idx = np.arange(M)
        best = np.full(M, np.inf)
        stale = np.zeros(M, dtype=int)
        iterations = max_iterations or self.max_iterations
        stalls = iterations >= self.stall_iterations  # fewer iterations than that: no problem can stall
        errors = self._errors_exact if exact else self._errors
        eye = self.damping * np.eye(len(rows))
        qa, ta = q, targets
        fa = None if free is None else free[:, None, :]
        for _ in range(iterations + 1):
            err, J = errors(robot, qa, ta, rows)
            norm = np.linalg.norm(err, axis=1)
            ok = norm < self.tolerance
            done[idx[ok]] = True
            if jacobians is not None:
                jacobians[idx[ok]] = J[ok]
            keep = ~ok
            if stalls:
                improving = norm < 0.5 * best[idx]
                best[idx] = np.where(improving, norm, best[idx])
                stale[idx] = np.where(improving, 0, stale[idx] + 1)
                keep &= stale[idx] < self.stall_iterations
            if not keep.all():
                q[idx] = qa
                idx, qa, ta, err, J = idx[keep], qa[keep], ta.take(keep), err[keep], J[keep]
                fa = None if fa is None else fa[keep]
                if not idx.size:
                    break
            if fa is not None:
                J = J * fa
            JT = np.swapaxes(J, 1, 2)
            qa = self._integrate(robot, qa, (JT @ np.linalg.solve(J @ JT + eye, err[..., None]))[..., 0])
        q[idx] = qa
        return q, done

    def _wrapped(self, robot: Robot, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Revolute angles wrapped into (-pi, pi] ((..., nq) stacks)."""
        mask = self.masks(robot).revolute_q
        q = np.array(q, dtype=float)
        q[..., mask] = wrap_to_pi(q[..., mask])
        return q

    # ------------------------------------------------------------------ redundant starts
    def _centring(self, robot: Robot) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Posture (nq,) at mid-range and per-velocity scale (nv,) of the joint-centring cost."""
        model = robot.model
        lo, hi = model.lowerPositionLimit, model.upperPositionLimit
        bounded = np.isfinite(lo) & np.isfinite(hi) & (hi - lo < 1e3)
        posture = np.where(bounded, 0.5 * (lo + hi), pin.neutral(model))
        scale_q = np.where(bounded, 0.5 * (hi - lo), np.pi)
        scale = np.full(robot.nv, np.pi)
        for j in range(1, model.njoints):
            if model.nqs[j] == 1:
                scale[model.idx_vs[j]] = scale_q[model.idx_qs[j]]
        return posture, scale

    def _difference(self, robot: Robot, a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
        """(M, nv) ``pin.difference(a, b)`` over stacks (plain subtraction for 1-DoF joints)."""
        if robot.nq == robot.nv:
            return b - a
        return np.array([pin.difference(robot.model, x, y) for x, y in zip(a, b, strict=True)])

    def posture_optimal_many(self, robot: Robot, q: NDArray[np.float64], targets: Targets, rows: list[int]
                             ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Slide redundant solutions along their self-motion to the nearest local minimum of the
        joint-centring cost ``c(q) = sum(((q - q_mid) / half_range)^2)``, in lockstep.

        Newton steps on the self-motion: with ``N`` an orthonormal basis of the null space of J and
        ``W = diag(1 / half_range^2)``, ``dq = -N (N^T W N)^-1 N^T W (q - q_mid)``; for a one-dimensional
        self-motion the curvature ``N^T W N`` is replaced, after the first step, by the secant estimate
        from the last two directional derivatives (superlinear where the curve bends). Each step is at
        most 0.2 rad, halved until the DLS-corrected point lowers c; converged when the step is below
        1e-9 rad. A start that does not converge within :attr:`posture_steps` steps is dropped, so that
        branches do not depend on where a start stopped.
        """
        posture, scale = self._centring(robot)
        q = np.array(q, dtype=float)
        slide = _Slide.start(q, self._jacobians(robot, q, rows), 1.0 / scale**2, posture, robot.nv - len(rows) == 1)
        for _ in range(self.posture_steps):
            active = np.flatnonzero(slide.alive & ~slide.done)
            if not active.size:
                break
            dq, d, n = self._self_motion_step(robot, slide, active, rows)
            size = max_abs_last(dq)
            converged = size < 1e-9
            slide.done[active[converged]] = True
            keep = ~converged
            active, dq, size, d = active[keep], dq[keep], size[keep], d[keep]
            if not active.size:
                break
            dq = dq * (np.minimum(1.0, 0.2 / size) * slide.shrink[active])[:, None]
            Jt = np.empty((len(active), len(rows), robot.nv))
            trial, ok = self.solve_many(robot, self._integrate(robot, slide.q[active], dq), targets.take(active),
                                        rows, max_iterations=20, jacobians=Jt)
            dt = self._difference(robot, np.broadcast_to(posture, trial.shape), trial)
            better = ok & (np.sum(slide.W * dt**2, axis=1) < np.sum(slide.W * d**2, axis=1))
            if slide.secant:
                moved = self._difference(robot, slide.q[active], trial)
                slide.remember(active, np.sum(moved * n[keep], axis=1), n[keep], better)
            slide.accept(active, trial, Jt, better, size)
        return slide.q, slide.done

    def _self_motion_step(self, robot: Robot, slide: _Slide, active: NDArray[np.int64], rows: list[int]
                          ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Newton step ``dq`` (A, nv) along the self-motion of the ``active`` problems, their offsets
        ``d = q - q_mid`` (A, nv) and, for a one-dimensional self-motion, its oriented direction (A, nv)
        (whose directional derivative it records in ``slide.g_prev`` for the next secant estimate)."""
        q = slide.q[active]
        W = slide.W
        N = null_basis(slide.J[active])  # (A, nv, nv - m): orthonormal basis of the null space of J
        d = self._difference(robot, np.broadcast_to(slide.posture, q.shape), q)
        if not slide.secant:
            g_k = np.einsum("aik,ai->ak", N, W * d)
            H = np.einsum("aik,i,ail->akl", N, W, N)
            return -np.einsum("aik,ak->ai", N, np.linalg.solve(H, g_k[..., None])[..., 0]), d, N[:, :, 0]
        n = N[:, :, 0]
        n = n * np.where(np.sum(n * slide.n_prev[active], axis=1) < 0, -1.0, 1.0)[:, None]
        g = np.sum(n * W * d, axis=1)
        h = np.sum(n * W * n, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            h_sec = (g - slide.g_prev[active]) / slide.s_prev[active]
        use = slide.history[active] & np.isfinite(h_sec) & (h_sec > 1e-3 * h)
        h = np.where(use, h_sec, h)
        slide.g_prev[active] = g
        return -(g / h)[:, None] * n, d, n

    # ------------------------------------------------------------------ branches at t = 0
    def _seeds(self, robot: Robot) -> NDArray[np.float64]:
        """(seeds, nq) starts uniform within the joint limits (continuous joints: an angle in [-pi, pi])."""
        model = robot.model
        rng = np.random.default_rng(self.seed)
        lo = np.where(np.isfinite(model.lowerPositionLimit), model.lowerPositionLimit, -np.pi)
        hi = np.where(np.isfinite(model.upperPositionLimit), model.upperPositionLimit, np.pi)
        lo, hi = np.maximum(lo, -np.pi), np.minimum(hi, np.pi)
        starts = []
        for _ in range(self.seeds):
            v = np.zeros(model.nv)
            q = pin.neutral(model)
            for j in range(1, model.njoints):
                iq, nq_j, iv = model.idx_qs[j], model.nqs[j], model.idx_vs[j]
                if nq_j == 1:
                    q[iq] = rng.uniform(lo[iq], hi[iq])
                else:
                    v[iv] = rng.uniform(-np.pi, np.pi)
            starts.append(pin.integrate(model, q, v))
        return np.array(starts)

    def _canonical(self, robot: Robot, q: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """(S, nq) revolute angles shifted by 2 pi multiples into (-pi, pi] (or into the limits), and (S,)
        False where that is impossible (a 1-DoF joint outside its limits)."""
        model = robot.model
        masks = self.masks(robot)
        lo, hi = model.lowerPositionLimit, model.upperPositionLimit
        q = np.array(q, dtype=float)
        rev = masks.revolute_q
        q[:, rev] = into_limits(q[:, rev], lo[rev], hi[rev])
        return q, ~np.any(masks.one_dof_q & ((q < lo - 1e-12) | (q > hi + 1e-12)), axis=1)

    def _distance(self, robot: Robot, a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
        d = pin.difference(robot.model, a, b)
        mask_v = self.masks(robot).revolute_v
        d[mask_v] = wrap_to_pi(d[mask_v])
        return float(np.max(np.abs(d)))

    def start_branches_many(self, robot: Robot, targets: Sequence[pin.SE3] | Targets, space: TaskSpace
                            ) -> list[list[NDArray[np.float64]]]:
        """Distinct IK solutions at each of C poses, deduplicated (:attr:`branch_tolerance`), in a stable order.

        In a spatial task, poses provably out of reach (:func:`mag.physics.ik.reach.out_of_reach`) get no starts:
        none could converge. The test bounds the whole 6D pose, so a planar task (rows x, y, rz: height
        and tilt free) is not tested.
        """
        rows = list(space.rows)
        seeds = self._seeds(robot)
        poses = Targets.of(targets)
        S, C = len(seeds), len(poses.p)
        far = out_of_reach(robot, poses.R, poses.p) if len(rows) == 6 else np.zeros(C, dtype=bool)
        reach = np.flatnonzero(~far)
        q0 = np.tile(seeds, (len(reach), 1))
        owner_targets = poses.take(np.repeat(reach, S))
        q, ok = self.solve_many(robot, q0, owner_targets, rows, exact=True)
        if robot.nv > len(rows) and ok.any():
            idx = np.flatnonzero(ok)
            q[idx], ok[idx] = self._slid_canonical(robot, self._wrapped(robot, q[idx]), owner_targets.take(idx), rows)
        out: list[list[NDArray[np.float64]]] = [[] for _ in range(C)]
        for r, c in enumerate(reach.tolist()):
            out[c] = self._distinct(robot, q[r * S:(r + 1) * S], ok[r * S:(r + 1) * S])
        return out

    def _slid_canonical(self, robot: Robot, q: NDArray[np.float64], targets: Targets, rows: list[int]
                        ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """:meth:`posture_optimal_many` of (M, nq) solutions, each ending at a minimum of the cost as its branch
        reports it: the slide measures the cost on the angles it walks, and where it ends with an angle past
        pi the branch's canonical angle (:meth:`_canonical`, shifted a turn) is no minimum (the cost is not
        periodic: the Panda's joint 1 slid to 4.76 rad is -1.52 rad, mid-slope). Such a point slides again from
        its canonical angles, up to :data:`SLIDE_PASSES` times; one still past pi then is dropped."""
        slid, good = self.posture_optimal_many(robot, q, targets, rows)
        for n in range(SLIDE_PASSES + 1):
            canon, valid = self._canonical(robot, slid)
            again = np.flatnonzero(good & valid & (max_abs_last(canon - slid) > 0.0))
            if not again.size:
                break
            if n == SLIDE_PASSES:
                good[again] = False
                break
            slid[again], good[again] = self.posture_optimal_many(robot, canon[again], targets.take(again), rows)
        return slid, good

    def _distinct(self, robot: Robot, q: NDArray[np.float64], ok: NDArray[np.bool_]) -> list[NDArray[np.float64]]:
        """The distinct canonical solutions among the converged rows of ``q``: at most :attr:`max_branches`
        (the ones found most often), in lexicographic order. A row joins the first earlier distinct
        solution within :attr:`branch_tolerance` of it (:meth:`_distance`)."""
        qc, valid = self._canonical(robot, q[ok])
        qc = qc[valid]
        if not len(qc):
            return []
        if robot.nq == robot.nv:  # every pairwise _distance at once (the same arithmetic)
            D = qc[None, :, :] - qc[:, None, :]
            rev = self.masks(robot).revolute_v
            D[..., rev] = wrap_to_pi(D[..., rev])
            near = max_abs_last(D) < self.branch_tolerance
        else:
            near = np.array([[self._distance(robot, a, b) < self.branch_tolerance for b in qc] for a in qc])
        found: list[int] = []
        hits: list[int] = []
        for s in range(len(qc)):
            match = np.flatnonzero(near[s, found]) if found else np.zeros(0, dtype=np.int64)
            if match.size:
                hits[int(match[0])] += 1
            else:
                found.append(s)
                hits.append(1)
        order = sorted(range(len(found)), key=lambda i: tuple(np.round(qc[found[i]], 6)))
        order = sorted(order, key=lambda i: -hits[i])[: self.max_branches]
        order = sorted(order, key=lambda i: tuple(np.round(qc[found[i]], 6)))
        return [qc[found[i]] for i in order]

    def start_branches(self, robot: Robot, target: pin.SE3, space: TaskSpace) -> list[NDArray[np.float64]]:
        """Distinct IK solutions at one pose (see :meth:`start_branches_many`)."""
        return self.start_branches_many(robot, [target], space)[0]

    def held_joints(self, robot: Robot, q: NDArray[np.float64], space: TaskSpace) -> tuple[int, ...]:
        """Velocity indices a redundant branch holds still: the columns QR pivoting of J(q) ranks last."""
        rows = list(space.rows)
        if robot.nv <= len(rows):
            return ()
        J = pin.computeFrameJacobian(robot.model, robot.data, q, robot.ee_frame_id, LWA)[rows]
        import scipy.linalg  # ~0.3 s to import: only when a redundant arm's pivots are needed

        _, _, pivots = scipy.linalg.qr(J, pivoting=True)
        return tuple(sorted(int(i) for i in pivots[len(rows):]))

    # ------------------------------------------------------------------ tracking
    def track_many(self, robot: Robot, q_start: NDArray[np.float64], held: list[tuple[int, ...]],
                   ees: EETrajectory, owner: NDArray[np.int64], space: TaskSpace
                   ) -> tuple[NDArray[np.float64], list[Reason | None]]:
        """Follow B branches along their EE paths in lockstep.

        Args:
            robot: The arm.
            q_start: (B, nq) branch starts at t = 0.
            held: Per branch, the velocity indices held still.
            ees: The batch of EE paths.
            owner: (B,) candidate index of each branch into ``ees``.
            space: Task space.

        Returns:
            ``(q, reasons)``: (B, K, nq) paths (NaN after a loss) and per branch None or why it was lost.
        """
        rows = list(space.rows)
        B, K = len(q_start), len(ees.t)
        free = np.ones((B, robot.nv), dtype=bool)
        for b, h in enumerate(held):
            free[b, list(h)] = False
        q = np.full((B, K, robot.nq), np.nan)
        reasons: list[Reason | None] = [None] * B
        targets0 = Targets(ees.R[owner, 0], ees.p[owner, 0])
        q[:, 0], ok = self.solve_many(robot, q_start, targets0, rows, free)
        for b in np.flatnonzero(~ok).tolist():
            reasons[b] = Reason(ReasonKind.UNREACHABLE, t=float(ees.t[0]), detail="IK did not converge")
        alive = ok.copy()
        v = ees.twist[owner][:, :, rows]
        steps = np.diff(ees.t).tolist()
        for k in range(K - 1):
            idx = np.flatnonzero(alive)
            if not idx.size:
                break
            tk = Targets(ees.R[owner[idx], k + 1], ees.p[owner[idx], k + 1])
            qn, jump, lost = self._track_step(robot, q, idx, k, steps, free[idx], v[idx, k], tk, rows)
            if lost.any():  # follow those across the interval in sub-steps before calling them lost
                again = np.flatnonzero(lost)
                start = Targets(ees.R[owner[idx[again]], k], ees.p[owner[idx[again]], k])
                qs, kept = self._substeps(robot, q[idx[again], k], free[idx[again]], start, tk.take(again), rows)
                qn[again[kept]], lost[again[kept]] = qs[kept], False
            for row in np.flatnonzero(lost):
                b = idx[row]
                alive[b] = False
                tol = self.jump_tolerance
                what = f"IK correction {jump[row]:.3g} rad > {tol:g}" if jump[row] > tol else "IK did not converge"
                reasons[b] = Reason(ReasonKind.BRANCH_LOST, t=float(ees.t[k + 1]), value=float(jump[row]),
                                    limit=self.jump_tolerance,
                                    detail=f"{what}: a singularity or the workspace boundary, or samples too far "
                                           "apart for numerical IK to follow (more samples may)")
            q[idx[~lost], k + 1] = qn[~lost]
        return q, reasons

    def _track_step(self, robot: Robot, q: NDArray[np.float64], idx: NDArray[np.int64], k: int, steps: list[float],
                    free: NDArray[np.bool_], v: NDArray[np.float64], targets: Targets, rows: list[int]
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
        """Branches ``idx`` of the (B, K, nq) paths ``q`` from sample k to k + 1: predictor, corrector, jump test.

        Returns:
            ``(q_next, jump, lost)``: (A, nq) corrected configurations, (A,) corrections from the
            predictor [rad] and (A,) True where the branch is lost.
        """
        if robot.nq == robot.nv and _uniform(steps, k, 3):
            # quadratic extrapolation of the last three samples (uniform times): an O(dt^3) predictor
            qp = 3.0 * q[idx, k] - 3.0 * q[idx, k - 1] + q[idx, k - 2]
        else:
            Jf = self._jacobians(robot, q[idx, k], rows) * free[:, None, :]
            # the predictor's minimum-norm rates on the free joints (pinv: safe at a singular sample)
            qd = np.linalg.pinv(Jf) @ v[..., None]
            qp = self._integrate(robot, q[idx, k], steps[k] * qd[..., 0])
        past = q[idx, k - 3:k + 1] if _uniform(steps, k, 4) else q[idx, :0]
        qn, conv = self._correct(robot, past, qp, targets, rows, free)
        jump = max_abs_last(self._difference(robot, qp, qn))
        return qn, jump, ~conv | (jump > self.jump_tolerance)

    def _substeps(self, robot: Robot, q: NDArray[np.float64], free: NDArray[np.bool_], start: Targets, end: Targets,
                  rows: list[int]) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Follow M branches from (M, nq) ``q`` at poses ``start`` to poses ``end`` in 2, 4, ... up to
        :data:`MAX_SUBSTEPS` equal sub-steps between the two poses (position along the segment, orientation along
        the geodesic), each predicted to first order from the pose left to go (``q + J_f^+ e``) and corrected, and
        passed when the correction is within :attr:`jump_tolerance`: a branch that moves smoothly but too far
        between two samples for the interval's predictor. The first split is always tried (the interval's
        predictor, a quadratic extrapolation of the last samples, may do better than a first-order sub-step: its
        correction is no yardstick); a branch goes on to twice the sub-steps only while its largest correction at
        least halves from one split to the next (a first-order predictor's error shrinks fourfold; at a
        singularity or a jump to another branch it does not). Returns the (M, nq)
        configurations at ``end`` and (M,) True where the branch got there."""
        out, kept = np.array(q, dtype=float), np.zeros(len(q), dtype=bool)
        # the first split is always tried: the interval's predictor may be of higher order than a sub-step's
        worst, n = np.full(len(q), np.inf), 2
        todo = np.arange(len(q))
        while n <= MAX_SUBSTEPS and todo.size:
            qa, ok, largest = out[todo], np.ones(todo.size, dtype=bool), np.zeros(todo.size)
            Rs, ps = poses_between(start.R[todo], start.p[todo], end.R[todo], end.p[todo], np.arange(1, n + 1) / n)
            for j in range(n):
                go = np.flatnonzero(ok)
                if not go.size:
                    break
                rows_at = todo[go]
                target = Targets(Rs[go, j], ps[go, j])
                err, J = self._errors(robot, qa[go], target, rows)
                step = (np.linalg.pinv(J * free[rows_at][:, None, :]) @ err[..., None])[..., 0]
                qp = self._integrate(robot, qa[go], step)
                qa[go], conv = self.solve_many(robot, qp, target, rows, free[rows_at], max_iterations=20)
                moved = np.where(conv, max_abs_last(self._difference(robot, qp, qa[go])), np.inf)
                largest[go] = np.maximum(largest[go], moved)
                ok[go] = moved <= self.jump_tolerance
            out[todo[ok]], kept[todo[ok]] = qa[ok], True
            better = ~ok & (largest <= 0.5 * worst[todo])
            worst[todo] = largest
            todo, n = todo[better], 2 * n
        return out, kept

    def _correct(self, robot: Robot, past: NDArray[np.float64], qp: NDArray[np.float64], targets: Targets,
                 rows: list[int], free: NDArray[np.bool_]) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Newton corrector of a tracking step from the predictor ``qp`` (M, nq), in lockstep.

        With four past samples ``past`` (M, 4, nq; uniform times, 1-DoF joints) the corrector starts
        from their cubic extrapolation, an O(dt^4) guess that usually converges in one step; a problem
        that does not converge from there starts again from ``qp``. The jump test still measures the
        solution's distance from ``qp``.
        """
        if past.shape[1] < 4 or robot.nq != robot.nv:
            return self.solve_many(robot, qp, targets, rows, free, max_iterations=20)
        guess = 4.0 * past[:, 3] - 6.0 * past[:, 2] + 4.0 * past[:, 1] - past[:, 0]
        qn, conv = self.solve_many(robot, guess, targets, rows, free, max_iterations=20)
        again = np.flatnonzero(~conv)
        if again.size:
            qn[again], conv[again] = self.solve_many(robot, qp[again], targets.take(again), rows, free[again],
                                                     max_iterations=20)
        return qn, conv

    # ------------------------------------------------------------------ the solver interface
    def branches_many(self, robot: Robot, ees: EETrajectory, space: TaskSpace, screen: StartScreen | None = None
                      ) -> list[list[BranchPath]]:
        """Branches at t = 0 of every candidate of a batch, the ``screen`` on them, and those it passes tracked
        along the paths in lockstep."""
        C, K = len(ees), len(ees.t)
        starts = self.start_branches_many(robot, [pin.SE3(ees.R[c, 0], ees.p[c, 0]) for c in range(C)], space)
        owner = np.array([c for c in range(C) for _ in starts[c]], dtype=np.int64)
        out: list[list[BranchPath]] = [[] for _ in range(C)]
        if owner.size:
            q0 = np.array([a for c in range(C) for a in starts[c]])
            held = [self.held_joints(robot, a, space) for a in q0]
            stopped = [None] * len(q0) if screen is None else screen(owner, q0)
            go = np.array([b for b, why in enumerate(stopped) if why is None], dtype=np.int64)
            paths, reasons = np.full((len(q0), K, robot.nq), np.nan), list(stopped)
            if go.size:
                paths[go], found = self.track_many(robot, q0[go], [held[b] for b in go.tolist()], ees, owner[go], space)
                for b, why in zip(go.tolist(), found, strict=True):
                    reasons[b] = why
            # posture labels on spatial tasks (mag.physics.ik.labels); a planar task's branches are numbered
            names = name_branches(robot.model, owner.tolist(), q0, held) if space is TaskSpace.SPATIAL else None
            for b, c in enumerate(owner):
                name = names[b] if names is not None else f"b{len(out[c]) + 1}"
                path = paths[b] if reasons[b] is None else screened_start(q0[b], K) if stopped[b] else None
                out[c].append(BranchPath(name, path, reasons[b], held_joints=held[b]))
        for c in range(C):
            if not out[c]:
                out[c] = [BranchPath("b1", None, Reason(ReasonKind.UNREACHABLE, t=float(ees.t[0]),
                                                         detail=f"no IK solution from {self.seeds} starts"))]
        return out

    def branches(self, robot: Robot, ee: EETrajectory, space: TaskSpace) -> list[BranchPath]:
        """Branches along one EE path."""
        return self.branches_many(robot, ee.batched(), space)[0]
