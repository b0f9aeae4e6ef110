"""Analytic IK of 6R chains, and of 7R arms with one joint as redundancy parameter, through EAIK.

EAIK (Ostermeier, Kulz, Althoff, "EAIK: A Toolbox for Efficient Analytical Inverse Kinematics by
Subproblem Decomposition", IEEE RA-L 2025) returns every IK solution of a chain whose joint axes
admit a known subproblem decomposition. The chain is described by its joint axes ``H`` and the
offsets ``P`` between points on consecutive axes, read here from the reduced Pinocchio model at
q = 0 in the arm's base frame (never from a second URDF parse), with the tool frame's rotation.

- 6R arms: all solutions at every sample; branches are the distinct solutions at t = 0, each
  followed by continuity (docs/method.md#branches-of-general-arms).
- 7R arms: the joint whose locking leaves an exact decomposition is the redundancy parameter.
  A branch holds it at the value that minimises the joint-centring cost along the self-motion
  of the start pose (found on a scan of that joint refined by Brent's method), and keeps it still
  along the path: the arm then moves as the 6R chain of the other joints, so it is at rest
  whenever its task is (docs/method.md#redundant-arms).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag._arrays import max_abs_last
from mag.inputs.robot import Robot
from mag.inputs.task import TaskSpace
from mag.physics.angles import into_limits, wrap_to_pi
from mag.physics.ik.axes import joint_axis
from mag.physics.ik.base import LIMIT_TOLERANCE, MAX_SUBSTEPS, BranchPath, StartScreen, Targets, screened_start
from mag.physics.ik.labels import name_branches
from mag.physics.ik.se3_log import log6_world, poses_between
from mag.physics.kinematics import EETrajectory, frame_jacobians
from mag.reasons import Reason, ReasonKind

try:  # EAIK is a declared dependency; a broken install only disables this solver.
    import eaik.pybindings.EAIK as _eaik
except ImportError:  # pragma: no cover - exercised only without the wheel
    _eaik = None


EXACT_CHECK_TOLERANCE = 1e-9
"""An EAIK solution counts as exact when it reproduces the pose to this SE(3) error [m, rad]."""


LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

BATCH_MIN = 256
"""Poses from which one batched EAIK call is cheaper than a loop of single calls."""

TRACK_BLOCK = 10
"""Samples a 7R branch's poses are solved at a time while it is tracked (a lost branch is solved no further)."""

TRACK_BLOCK_6R = 128
"""Samples a 6R arm's branches are checked at a time (their poses are solved at once; the block bounds the
tracker's temporaries on long tasks)."""

CURVE_STEP = 0.2
"""Largest joint step [rad] of one step along a 7R self-motion curve."""

STATIONARY_SLOPE = 1e-9
"""|dc/ds| (cost per rad of arc along a 7R self-motion curve) below which a start posture is a minimum."""

DESCENT_ITERATIONS = 100
"""Most steps of the walk to a 7R start posture."""

SMALLEST_STEP = 1e-9
"""Shortest step [rad] along a 7R self-motion curve tried before a walk stops."""

LIMIT_REACH = 1e-6
"""Arc [rad] to the joint limit a step heads for below which a walk along a 7R self-motion curve stops there
(a minimum of the curve's part inside the limits, on a limit)."""

LIMIT_APPROACH = 0.99
"""Part of the arc to the joint limit a step heads for that one step along a 7R self-motion curve may cover."""

COST_RESOLUTION = 1e-14
"""Relative change of the joint-centring cost below which a Newton step's predicted decrease is rounding: the
walk takes the step and stops."""

CORRECTIONS = 20
"""Most Newton corrections onto the pose of a step across a fold of a 7R self-motion curve."""

BlockSolve = Callable[[NDArray[np.int64], int, int], tuple[NDArray[np.float64], NDArray[np.bool_]]]
"""``solve(idx, k0, k1)``: branches ``idx``' exact IK solutions at samples ``k0:k1`` (see :meth:`EAIKSolver.track`)."""

BetweenSolve = Callable[[NDArray[np.int64], int, NDArray[np.float64]], tuple[NDArray[np.float64], NDArray[np.bool_]]]
"""``between(idx, k, fractions)``: for branches ``idx`` (A,), their exact IK solutions (A, F, S, n) (NaN-padded) and
(A, F) True where there is none, at the poses ``fractions`` (F,) of the way from sample k - 1 to sample k."""

MEET_COARSE = 0.5
"""Two solutions meeting where the nearest is this share of the jump tolerance or more from the branch's prediction
may be a prediction too coarse to tell them apart: the reason says so (more samples may follow the branch)."""

SUBSTEP_GAIN = 0.75
"""A branch's sub-steps double while its largest distance from a prediction falls to this share or less."""


@dataclass(frozen=True)
class EAIKChain:
    """A revolute chain in EAIK's H-P form, base frame, at q = 0.

    Attributes:
        H: (n, 3) unit joint axes.
        P: (n + 1, 3) offsets [m]: base origin to joint 1, joint i to joint i + 1, joint n to the tool.
        R_tool: (3, 3) tool-frame orientation at q = 0.
        continuous: (n,) True for continuous joints (Pinocchio nq = 2: cos, sin).
        locked: Joint index (0-based) of a 7R arm's redundancy parameter, or None for a 6R arm.
        family: EAIK's kinematic family of the (locked) chain.
    """

    H: NDArray[np.float64]
    P: NDArray[np.float64]
    R_tool: NDArray[np.float64]
    continuous: NDArray[np.bool_]
    locked: int | None
    family: str

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(len(self.H))

    def solver(self, locked_value: float = 0.0):  # noqa: ANN201 - EAIK's pybind type
        """An EAIK robot for this chain (a 7R arm's redundancy joint fixed at ``locked_value`` [rad])."""
        fixed = [] if self.locked is None else [(self.locked, float(locked_value))]
        return _eaik.Robot(self.H.T, self.P.T, self.R_tool, fixed, True)

    @property
    def end_locked(self) -> bool:
        """True when a 7R arm's redundancy joint is its first or last: its value then only moves the pose
        the other six must reach (:meth:`reduced_poses`), so one EAIK robot serves every value."""
        return self.locked is not None and self.locked in (0, self.n - 1)

    def reduced_poses(self, poses: NDArray[np.float64], values: NDArray[np.float64]) -> NDArray[np.float64]:
        """(M, 4, 4) poses that the chain with its end redundancy joint at 0 must reach so that, with that
        joint at ``values`` (M,) [rad], the tool reaches ``poses`` (M, 4, 4), base frame.

        In product-of-exponentials form ``T = X_1(q_1) ... X_n(q_n) T_0`` (X_i: rotation about joint i's
        axis at q = 0, T_0: tool pose at q = 0). Last joint at v: the others reach
        ``T T_0^-1 X_n(-v) T_0``; first joint at v: ``X_1(-v) T``.
        """
        L = self.locked
        assert L is not None and self.end_locked
        X = axis_rotations(self.H[L], self.P[: L + 1].sum(axis=0), -np.asarray(values, dtype=float))
        if L == 0:
            return X @ poses
        T0 = np.eye(4)
        T0[:3, :3], T0[:3, 3] = self.R_tool, self.P.sum(axis=0)
        return poses @ (np.linalg.inv(T0) @ X @ T0)


def axis_rotations(h: NDArray[np.float64], point: NDArray[np.float64], angles: NDArray[np.float64]
                   ) -> NDArray[np.float64]:
    """(M, 4, 4) rigid rotations by (M,) ``angles`` [rad] about the unit axis ``h`` through ``point`` [m]."""
    k = np.array([[0.0, -h[2], h[1]], [h[2], 0.0, -h[0]], [-h[1], h[0], 0.0]])
    a = np.asarray(angles, dtype=float)[:, None, None]
    R = np.eye(3) + np.sin(a) * k + (1.0 - np.cos(a)) * (k @ k)
    out = np.zeros((len(angles), 4, 4))
    out[:, :3, :3] = R
    out[:, :3, 3] = point - R @ point
    out[:, 3, 3] = 1.0
    return out


def chain_of(robot: Robot) -> tuple[EAIKChain | None, str]:
    """The EAIK chain of ``robot``, or None and why EAIK does not apply (one line)."""
    if _eaik is None:
        return None, "the eaik package is not installed"
    m = robot.model
    n = m.njoints - 1
    if n not in (6, 7):
        return None, f"{n} joints; EAIK needs 6 (or 7 with one locked as redundancy parameter)"
    if list(m.parents)[1:] != list(range(n)):
        return None, "the joints are not one serial chain"
    data = m.createData()

    pin.framesForwardKinematics(m, data, pin.neutral(m))
    base = robot.base_in_world
    H, P, continuous = [], [], []
    previous = np.zeros(3)
    for j in range(1, m.njoints):
        axis = joint_axis(m.joints[j])
        if axis is None:
            return None, f"joint {m.names[j]} is a {m.joints[j].shortname()[10:]} joint; EAIK needs revolute joints"
        M = base.actInv(data.oMi[j])
        H.append(M.rotation @ axis)
        P.append(M.translation - previous)
        previous = M.translation
        continuous.append(m.nqs[j] == 2)
    tool = base.actInv(data.oMf[robot.ee_frame_id])
    P.append(tool.translation - previous)
    args = (np.array(H), np.array(P), np.array(tool.rotation), np.array(continuous))
    if n == 6:
        chain = EAIKChain(*args, locked=None, family="")
        robot6 = chain.solver()
        if not robot6.has_known_decomposition():
            return None, f"EAIK knows no decomposition of this 6R chain ({robot6.get_kinematic_family()})"
        if not _exact_on_samples(robot, chain):
            return None, "EAIK's solutions of this chain are not exact (least-squares family)"
        return EAIKChain(*args, locked=None, family=str(robot6.get_kinematic_family())), ""
    tried = []
    for locked in reversed(range(n)):
        chain = EAIKChain(*args, locked=locked, family="")
        solver = chain.solver(0.0)
        if solver.has_known_decomposition() and _exact_on_samples(robot, chain):
            return EAIKChain(*args, locked=locked, family=str(solver.get_kinematic_family())), ""
        tried.append(str(m.names[locked + 1]))
    return None, f"locking any one joint ({', '.join(reversed(tried))}) leaves no exact EAIK decomposition"


def _exact_on_samples(robot: Robot, chain: EAIKChain, count: int = 8) -> bool:
    """True when EAIK recovers seeded random configurations exactly (its solution set holds each one)."""

    m = robot.model
    data = m.createData()
    rng = np.random.default_rng(12345)
    lo = np.maximum(np.where(np.isfinite(m.lowerPositionLimit), m.lowerPositionLimit, -np.pi), -np.pi)
    hi = np.minimum(np.where(np.isfinite(m.upperPositionLimit), m.upperPositionLimit, np.pi), np.pi)
    for _ in range(count):
        angles = np.array([rng.uniform(-np.pi, np.pi) if c else 0.0 for c in chain.continuous])
        q_idx = 0
        for i, c in enumerate(chain.continuous):
            if not c:
                angles[i] = rng.uniform(lo[q_idx], hi[q_idx])
            q_idx += 2 if c else 1
        solver = chain.solver(angles[chain.locked] if chain.locked is not None else 0.0)
        q = angles_to_q(chain, angles[None])[0]
        pin.framesForwardKinematics(m, data, q)
        T = robot.base_in_world.actInv(data.oMf[robot.ee_frame_id]).homogeneous
        sol = solver.calculate_IK(T)
        Q = np.asarray(sol.Q, dtype=float).reshape(-1, chain.n)
        exact = ~np.asarray(sol.is_LS, dtype=bool).reshape(-1)
        if not exact.any():
            return False
        gap = np.max(np.abs(wrap_to_pi(Q[exact] - angles)), axis=1)
        if gap.min() > 1e-6:
            return False
    return True


def _wrap_fast(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """Angles into [-pi, pi] [rad] (either end at exactly pi: for distances, not for canonical values)."""
    return angle - (2.0 * np.pi) * np.round(angle / (2.0 * np.pi))


def _principal(angles: NDArray[np.float64]) -> bool:
    """True when every (non-NaN) angle lies within [-pi, pi] [rad]."""
    top = np.fmax.reduce(angles, axis=None, initial=-np.inf)
    return not (top > np.pi or np.fmin.reduce(angles, axis=None, initial=np.inf) < -np.pi)


def step_ratios(t: NDArray[np.float64], k0: int, k1: int) -> NDArray[np.float64]:
    """(k1 - k0,) ``(t_k - t_k-1) / (t_k-1 - t_k-2)`` for the samples ``k0 <= k < k1`` of times ``t`` [s]: how far
    a branch's linear prediction carries its last step; 1 where the times are uniform to 1e-9 (and at k = 1,
    which has no step before it), so that uniform samples predict ``2 q_k-1 - q_k-2`` exactly."""
    k = np.arange(k0, k1)
    before = np.maximum(k - 2, 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = (t[k] - t[k - 1]) / (t[k - 1] - t[before])
    return np.where((k < 2) | ~np.isfinite(ratio) | (np.abs(ratio - 1.0) <= 1e-9), 1.0, ratio)


def _linear_prediction(last: NDArray[np.float64], before: NDArray[np.float64],
                       ratio: float | NDArray[np.float64]) -> NDArray[np.float64]:
    """A branch's next angles from its ``last`` two samples' (``before`` the earlier), the step carried by
    :func:`step_ratios`' ``ratio`` (broadcast; ``2 last - before`` exactly where it is 1 everywhere)."""
    if np.all(np.asarray(ratio) == 1.0):
        return 2.0 * last - before
    return last + ratio * (last - before)


def _angle_gap(solutions: NDArray[np.float64], pred: NDArray[np.float64], principal: bool) -> NDArray[np.float64]:
    """``max_j |wrap(solutions_j - pred_j)|`` over the last axis [rad] (NaN where a solution is missing).

    With ``principal`` (every solution angle within [-pi, pi], as EAIK returns them) and ``pred``
    wrapped into [-pi, pi], each difference lies in [-2 pi, 2 pi], where ``|wrap(x)| = pi - ||x| - pi|``:
    no rounding to whole turns over the large (..., S, n) array.
    """
    if not principal:
        return max_abs_last(_wrap_fast(solutions - pred))
    x = np.abs(solutions - _wrap_fast(pred))
    x -= np.pi
    np.abs(x, out=x)
    out = x[..., 0].copy()
    for j in range(1, x.shape[-1]):
        np.minimum(out, x[..., j], out=out)
    return np.pi - out


def _two_nearest(sols: NDArray[np.float64], pred: NDArray[np.float64]
                 ) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """Of (A, S, n) NaN-padded solutions and (A, n) predictions: the wrapped differences (A, S, n), the solutions
    ordered by distance (A, S), the nearest's distance and the second's (A,) [rad] (inf where there is none)."""
    diff = _wrap_fast(sols - pred[:, None, :])
    dist = max_abs_last(diff)
    dist[~np.isfinite(dist)] = np.inf
    order = np.argsort(dist, axis=1)
    r = np.arange(len(pred))
    second = dist[r, order[:, 1]] if dist.shape[1] > 1 else np.full(len(pred), np.inf)
    return diff, order, dist[r, order[:, 0]], second


def _solutions_meet(d1: NDArray[np.float64], d2: NDArray[np.float64]) -> NDArray[np.bool_]:
    """True where a branch's second nearest solution (``d2`` [rad]) is less than twice as far as its nearest
    (``d1``, beyond 1e-6 rad): two IK solutions meet (the tracking rule of :meth:`EAIKSolver.track`)."""
    return (d1 > 1e-6) & (d2 < 2.0 * d1)


def angles_to_q(chain: EAIKChain, angles: NDArray[np.float64]) -> NDArray[np.float64]:
    """(..., nq) Pinocchio configurations of (..., n) joint angles [rad] (continuous joints as cos, sin)."""
    if not chain.continuous.any():
        return np.array(angles, dtype=float)
    parts: list[NDArray[np.float64]] = []
    for i, c in enumerate(chain.continuous):
        a = angles[..., i]
        parts += [np.cos(a), np.sin(a)] if c else [a]
    return np.stack(parts, axis=-1)


def q_to_angles(chain: EAIKChain, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """(..., n) joint angles [rad] of (..., nq) Pinocchio configurations (inverse of :func:`angles_to_q`)."""
    if not chain.continuous.any():
        return np.array(q, dtype=float)
    parts, iq = [], 0
    for c in chain.continuous:
        parts.append(np.arctan2(q[..., iq + 1], q[..., iq]) if c else q[..., iq])
        iq += 2 if c else 1
    return np.stack(parts, axis=-1)


def _solve_batch(solver, poses: NDArray[np.float64], n: int) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:  # noqa: ANN001
    """Exact solutions of (M, 4, 4) poses: (M, S, n) angles, NaN-padded where a pose has fewer or none,
    and (M,) True where EAIK found only least-squares solutions (out of reach)."""
    if len(poses) >= BATCH_MIN:
        sols = solver.calculate_IK_batched(list(poses), 1)
    else:  # a batched call costs ~0.4 ms of set-up: solve few poses one by one
        sols = [solver.calculate_IK(p) for p in poses]
    ls = [s.is_LS for s in sols]  # each attribute read converts to numpy: read it once
    Q = np.concatenate([s.Q for s in sols]).reshape(-1, n)
    exact = ~np.concatenate(ls).astype(bool)
    sizes = np.fromiter((len(x) for x in ls), dtype=np.int64, count=len(ls))
    owner = np.repeat(np.arange(len(sols)), sizes)[exact]
    Q = Q[exact]
    counts = np.bincount(owner, minlength=len(sols))
    rank = np.arange(len(owner)) - np.repeat(np.cumsum(counts) - counts, counts)
    out = np.full((len(sols), max(1, int(counts.max(initial=0))), n), np.nan)
    out[owner, rank] = Q
    return out, counts == 0


def base_frame(robot: Robot, R: NDArray[np.float64], p: NDArray[np.float64]) -> NDArray[np.float64]:
    """(..., 4, 4) tool poses in the arm's base frame, of world-frame (..., 3, 3) rotations, (..., 3) positions [m]."""
    base = robot.base_in_world
    T = np.zeros(p.shape[:-1] + (4, 4))
    T[..., :3, :3] = np.einsum("ji,...jl->...il", base.rotation, R)
    T[..., :3, 3] = (p - base.translation) @ base.rotation
    T[..., 3, 3] = 1.0
    return T


def base_frame_poses(robot: Robot, ees: EETrajectory) -> NDArray[np.float64]:
    """(C, K, 4, 4) tool poses of a batch in the arm's base frame."""
    return base_frame(robot, ees.R, ees.p)


def _limit_reach(a: NDArray[np.float64], heading: NDArray[np.float64], lo: NDArray[np.float64],
                 hi: NDArray[np.float64]) -> NDArray[np.float64]:
    """(m,) arc [rad] from (m, n) angles ``a`` along (m, n) unit ``heading`` to the first joint limit it meets
    to first order (inf where it heads for none)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(heading > 0, (hi - a) / heading, np.where(heading < 0, (lo - a) / heading, np.inf))
    return np.min(np.where(np.isnan(room), np.inf, np.maximum(room, 0.0)), axis=1)


def _nearest(solutions: NDArray[np.float64], guesses: NDArray[np.float64], tolerance: float
             ) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Per row of (M, S, n) NaN-padded solutions, the one nearest (max joint distance modulo 2 pi) to the
    (M, n) guess: (M,) True where it is within ``tolerance`` [rad], and (M, n) that solution (NaN where not)."""
    d = max_abs_last(_wrap_fast(solutions - guesses[:, None, :]))
    d[~np.isfinite(d)] = np.inf
    r = np.arange(len(solutions))
    best = np.argmin(d, axis=1)
    found = d[r, best] < tolerance
    return found, np.where(found[:, None], solutions[r, best], np.nan)


@dataclass
class EAIKSolver:
    """Analytic IK with branches for 6R chains and 7R arms (one joint held), through EAIK.

    Attributes:
        chain: The arm's :class:`EAIKChain`.
        scan: Scan points of a 7R arm's redundancy joint at t = 0.
        branch_tolerance: Two start solutions closer than this (max joint distance modulo 2 pi)
            [rad] are one branch.
        jump_tolerance: Largest joint step [rad] between a branch's prediction (linear
            extrapolation of its last two samples in time: :func:`step_ratios`) and the nearest solution before
            the branch is lost.
    """

    max_branches: ClassVar[int] = 16
    """Most branches per candidate, for the memory estimate of mag.evaluate: a 6R chain has at most 16 IK
    solutions (EAIK returns all of them); a 7R arm's posture-optimal starts are estimated by the same 16."""

    chain: EAIKChain
    scan: int = 64
    branch_tolerance: float = 1e-3
    jump_tolerance: float = 0.2
    _robot_at_zero: object = field(default=None, init=False, repr=False)

    def __getstate__(self) -> dict:
        """Pickled without the cached EAIK robot (a pybind object, rebuilt on first use)."""
        return {**self.__dict__, "_robot_at_zero": None}

    def _robot(self):  # noqa: ANN202 - EAIK's pybind type
        """The chain's EAIK robot (a 7R arm's redundancy joint at 0), made once and reused."""
        if self._robot_at_zero is None:
            self._robot_at_zero = self.chain.solver(0.0)
        return self._robot_at_zero

    def solve_locked(self, poses: NDArray[np.float64], values: NDArray[np.float64]
                     ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Exact solutions of a 7R arm at (M, 4, 4) base-frame poses with its redundancy joint at (M,)
        ``values`` [rad]: (M, S, n) angles (NaN-padded) and (M,) True where there is none.

        An end redundancy joint takes one batched EAIK call over all poses (:meth:`EAIKChain.reduced_poses`);
        another takes one call per distinct value.
        """
        n, L = self.chain.n, self.chain.locked
        assert L is not None
        values = np.asarray(values, dtype=float)
        if not len(poses):
            return np.full((0, 1, n), np.nan), np.ones(0, dtype=bool)
        if self.chain.end_locked:
            sol, far = _solve_batch(self._robot(), self.chain.reduced_poses(poses, values), n)
            sol[..., L] = np.where(np.isfinite(sol[..., L]), values[:, None], np.nan)
            return sol, far
        return self.solve_per_value(poses, values)

    def solve_per_value(self, poses: NDArray[np.float64], values: NDArray[np.float64]
                        ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """:meth:`solve_locked` with one EAIK robot per distinct redundancy value (any locked joint)."""
        n = self.chain.n
        unique, inverse = np.unique(np.asarray(values, dtype=float), return_inverse=True)
        parts = [_solve_batch(self.chain.solver(v), poses[inverse == u], n) for u, v in enumerate(unique.tolist())]
        sol = np.full((len(poses), max((p[0].shape[1] for p in parts), default=1), n), np.nan)
        far = np.ones(len(poses), dtype=bool)
        for u, (s_u, f_u) in enumerate(parts):
            rows = np.flatnonzero(inverse == u)
            sol[rows, : s_u.shape[1]], far[rows] = s_u, f_u
        return sol, far

    def solve_many(self, robot: Robot, q0: NDArray[np.float64], targets: Targets, rows: list[int],
                   free: NDArray[np.bool_] | None = None, max_iterations: int | None = None
                   ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Exact IK nearest to (M, nq) guesses at M world-frame targets (the corrector of
        docs/method.md#peaks-between-samples, :class:`mag.physics.peaks.PointCorrector`).

        Each target takes the EAIK solution nearest to its guess (a 7R arm's redundancy joint held at
        its value in the guess), shifted by whole turns to it. ``rows``, ``free`` and ``max_iterations``
        are :meth:`NumericalIK.solve_many`'s: EAIK solves the whole pose, as the arm's branches were.

        Returns:
            ``(q, found)``: (M, nq) configurations (the guess where none is found) and (M,) True where an
            exact solution lies within :attr:`jump_tolerance` of the guess.
        """
        poses = base_frame(robot, targets.R, targets.p)
        guess = q_to_angles(self.chain, np.asarray(q0, dtype=float))
        L = self.chain.locked
        if L is None:
            sol = _solve_batch(self._robot(), poses, self.chain.n)[0]
        else:
            sol = self.solve_locked(poses, guess[:, L])[0]
        found, nearest = _nearest(sol, guess, self.jump_tolerance)
        angles = np.where(found[:, None], guess + _wrap_fast(nearest - guess), guess)
        return angles_to_q(self.chain, angles), found

    # ------------------------------------------------------------------ branches at t = 0
    def _canonical(self, robot: Robot, angles: NDArray[np.float64], lo: NDArray[np.float64] | None = None,
                   hi: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """Angles wrapped into (-pi, pi], then shifted by 2 pi multiples into the joint limits where possible."""
        if lo is None or hi is None:
            lo, hi = self._angle_limits(robot)
        return into_limits(angles, lo, hi)

    def _angle_limits(self, robot: Robot) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(n,) lower and upper angle limits [rad] (continuous joints: -inf, inf)."""
        m = robot.model
        lo, hi = np.full(self.chain.n, -np.inf), np.full(self.chain.n, np.inf)
        iq = 0
        for i, c in enumerate(self.chain.continuous):
            if not c:
                lo[i], hi[i] = m.lowerPositionLimit[iq], m.upperPositionLimit[iq]
            iq += 2 if c else 1
        return lo, hi

    def _distinct_many(self, robot: Robot, solutions: NDArray[np.float64]) -> list[list[NDArray[np.float64]]]:
        """Per set of (C, S, n) NaN-padded solutions: canonical angles, each solution kept unless it is within
        :attr:`branch_tolerance` of one kept before it, in lexicographic order of the angles rounded to 1e-6 rad."""
        lo, hi = self._angle_limits(robot)
        finite = np.isfinite(solutions[..., 0])  # (C, S)
        qc = self._canonical(robot, np.where(finite[..., None], solutions, 0.0), lo, hi)
        apart = max_abs_last(wrap_to_pi(qc[:, :, None, :] - qc[:, None, :, :])) >= self.branch_tolerance
        kept = np.zeros(finite.shape, dtype=bool)
        for i in range(finite.shape[1]):
            kept[:, i] = finite[:, i] & ~np.any(kept & ~apart[:, i, :], axis=1)
        out: list[list[NDArray[np.float64]]] = []
        for c in range(len(qc)):
            rows = qc[c, kept[c]]
            order = np.lexsort(np.round(rows, 6).T[::-1])  # stable, first column most significant
            out.append(list(rows[order]))
        return out

    def _centred(self, robot: Robot, angles: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(..., n) offsets of ``angles`` from their joints' mid-range (wrapped for unbounded joints) and the
        (n,) half ranges (pi for unbounded joints) of the joint-centring cost."""
        lo, hi = self._angle_limits(robot)
        bounded = np.isfinite(lo) & np.isfinite(hi) & (hi > lo)
        mid = np.where(bounded, 0.5 * (lo + hi), 0.0)
        half = np.where(bounded, 0.5 * (hi - lo), np.pi)
        return np.where(bounded, angles - mid, wrap_to_pi(angles)), half

    def _posture_cost(self, robot: Robot, angles: NDArray[np.float64]) -> NDArray[np.float64]:
        """Joint-centring cost ``sum(((q - q_mid) / half_range)^2)`` over bounded joints, (...,) from (..., n)."""
        d, half = self._centred(robot, angles)
        return np.sum((d / half) ** 2, axis=-1)

    def _scan_values(self, robot: Robot) -> NDArray[np.float64]:
        lo, hi = self._angle_limits(robot)
        L = self.chain.locked
        assert L is not None
        a, b = (lo[L], hi[L]) if np.isfinite(lo[L]) and np.isfinite(hi[L]) else (-np.pi, np.pi)
        return np.linspace(a, b, self.scan)

    def _redundant_starts(self, robot: Robot, poses: NDArray[np.float64]) -> list[list[NDArray[np.float64]]]:
        """Posture-optimal solutions of a 7R arm at C base-frame poses (docs/method.md#redundant-arms).

        The self-motion of each pose is sampled on :attr:`scan` values of the redundancy joint
        (all exact solutions at each); each solution is linked to its nearest neighbour at the next
        and previous values, which traces the self-motion curves. Each discrete local minimum of the
        joint-centring cost along a traced curve seeds a walk along its own curve to a minimum of the
        cost inside the joint limits (:meth:`_descend`); seeds that reach one minimum are one branch.
        """
        n = self.chain.n
        values = self._scan_values(robot)
        C, J = len(poses), len(values)
        scanned = self.solve_locked(np.broadcast_to(poses, (J, C, 4, 4)).reshape(-1, 4, 4), np.repeat(values, C))[0]
        S = scanned.shape[1]
        table = scanned.reshape(J, C, S, n).transpose(1, 0, 2, 3)  # (C, J, S, n)
        finite = np.isfinite(table[..., 0])
        cost = np.where(finite, self._posture_cost(robot, np.nan_to_num(table)), np.inf)
        # gap[c, j, a, b]: solution a at scan value j + 1 to solution b at j
        gap = _angle_gap(table[:, 1:, :, None, :], table[:, :-1, None, :, :], _principal(table))
        gap = np.where(np.isfinite(gap), gap, np.inf)
        link = 4 * self.jump_tolerance
        nxt = np.argmin(gap, axis=2)  # (C, J-1, S): for b at j, the nearest a at j+1
        nxt_ok = np.take_along_axis(gap, nxt[:, :, None, :], axis=2)[:, :, 0, :] < link
        prv = np.argmin(gap, axis=3)  # (C, J-1, S): for a at j+1, the nearest b at j
        prv_ok = np.take_along_axis(gap, prv[:, :, :, None], axis=3)[:, :, :, 0] < link
        cost_next = np.full((C, J, S), np.inf)
        cost_next[:, :-1] = np.where(nxt_ok, np.take_along_axis(cost[:, 1:], nxt, axis=2), np.inf)
        cost_prev = np.full((C, J, S), np.inf)
        cost_prev[:, 1:] = np.where(prv_ok, np.take_along_axis(cost[:, :-1], prv, axis=2), np.inf)
        minima = finite & (cost <= cost_next) & (cost <= cost_prev)
        lo, hi = self._angle_limits(robot)
        c, j, s = np.nonzero(minima)
        found, a = self._descend(robot, poses[c], table[c, j, s])
        a = self._canonical(robot, np.where(found[:, None], a, 0.0), lo, hi)
        found &= np.all((a >= lo - LIMIT_TOLERANCE) & (a <= hi + LIMIT_TOLERANCE), axis=1)
        starts: list[list[NDArray[np.float64]]] = [[] for _ in range(C)]
        for i in np.flatnonzero(found).tolist():
            starts[int(c[i])].append(a[i])
        padded = np.full((C, max(1, max((len(x) for x in starts), default=0)), n), np.nan)
        for row, x in enumerate(starts):
            if x:
                padded[row, : len(x)] = x
        return self._distinct_many(robot, padded)

    def _descend(self, robot: Robot, poses: NDArray[np.float64], a0: NDArray[np.float64]
                 ) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
        """M seeds (scan minima of the cost on traced curves, exact solutions at M base-frame poses) moved
        along their own self-motion curve to a stationary point of the joint-centring cost
        (docs/method.md#redundant-arms).

        The walk follows the curve by its unit tangent ``n``, the null vector of the arm's 6 x 7 Jacobian
        (Pinocchio), kept pointing the way it went: a one-dimensional Newton step ``ds = -(n . g) / k`` on
        the cost's slope ``n . g`` along the arc, ``k`` the secant of the slope over the last step (``n' H n``
        of the diagonal Hessian before there is one, or when the secant is not positive), at most
        :data:`CURVE_STEP` rad. The step lands on the exact EAIK solution at its redundancy value nearest
        its end; where that is not lower (the curve folds back in the redundancy value there) the step's
        end is moved onto the pose by Newton corrections on all joints and then made exact by EAIK at its
        redundancy value. A step heading for a joint limit is cut to :data:`LIMIT_APPROACH` of the arc to it
        (first order); a step that lowers nothing, or leaves the joint limits, is halved. A seed stops where
        ``|n . g|`` is below :data:`STATIONARY_SLOPE`, where the limit it heads for is within
        :data:`LIMIT_REACH` (a minimum of the curve's part inside the limits, on a limit), where the step's
        predicted decrease is rounding (:data:`COST_RESOLUTION`; the step is taken unless its cost rose), or
        where no step of :data:`SMALLEST_STEP` lowers the cost.

        Returns:
            (M,) True where the walk converged, and (M, n) the angles there.
        """
        L = self.chain.locked
        assert L is not None
        lo, hi = self._angle_limits(robot)
        hess = 2.0 / self._centred(robot, np.zeros(self.chain.n))[1] ** 2  # the cost's diagonal Hessian
        M = len(a0)
        ok = np.all(np.isfinite(a0), axis=1)
        a = self._canonical(robot, np.where(ok[:, None], a0, 0.0), lo, hi)
        ok &= np.all((a >= lo - LIMIT_TOLERANCE) & (a <= hi + LIMIT_TOLERANCE), axis=1)
        cost, scale, prev_n = self._posture_cost(robot, a), np.ones(M), np.zeros_like(a)
        prev_slope, prev_ds = np.full(M, np.nan), np.full(M, np.nan)
        active, done = ok.copy(), np.zeros(M, dtype=bool)
        for _ in range(DESCENT_ITERATIONS):
            idx = np.flatnonzero(active)
            if not idx.size:
                break
            n, slope, ds = self._tangent_step(robot, a[idx], prev_n[idx], prev_slope[idx], prev_ds[idx], hess)
            flat, ds, x, c, last = self._landing(robot, poses[idx], a[idx], n, slope, ds * scale[idx], cost[idx],
                                                 (lo, hi))
            better = ((c <= cost[idx]) & ~flat) | last
            rows = idx[better]
            prev_slope[rows], prev_ds[rows], prev_n[rows] = slope[better], ds[better], n[better]
            a[rows], cost[rows], scale[rows] = x[better], c[better], 1.0
            worse = idx[~better & ~flat]
            scale[worse] *= 0.5
            stuck = worse[scale[worse] * CURVE_STEP < SMALLEST_STEP]
            done[idx[flat]] = True
            done[stuck] = True
            active[idx[flat]] = False
            active[stuck] = False
        return ok & done, np.where((ok & done)[:, None], a, np.nan)

    def _landing(self, robot: Robot, poses: NDArray[np.float64], a: NDArray[np.float64], n: NDArray[np.float64],
                 slope: NDArray[np.float64], ds: NDArray[np.float64], cost: NDArray[np.float64],
                 limits: tuple[NDArray[np.float64], NDArray[np.float64]]
                 ) -> tuple[NDArray[np.bool_], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
                            NDArray[np.bool_]]:
        """One step of :meth:`_descend` from (m, n) angles ``a`` along tangents ``n`` by (m,) arcs ``ds`` (cut
        before the limit it heads for), landed on the curve: (m,) where the walk stops (a minimum, one on a
        limit, or rounding), the arcs taken, the (m, n) landings (NaN where none), their (m,) costs (inf where
        none or outside the limits) and where the landing is taken as the minimum (rounding); ``limits``: the
        joints' (lo, hi) [rad]."""
        lo, hi = limits
        reach = _limit_reach(a, n * np.sign(ds)[:, None], lo, hi)
        flat = (np.abs(slope) < STATIONARY_SLOPE) | (reach < LIMIT_REACH)  # a minimum, or one on a limit
        ds = np.sign(ds) * np.minimum(np.abs(ds), LIMIT_APPROACH * reach)
        rounding = ~flat & (np.abs(slope * ds) <= COST_RESOLUTION * np.maximum(cost, 1.0))
        target = a + ds[:, None] * n
        x, c = self._exact_near(robot, poses, target)
        fold = ~(c <= cost) & ~flat & ~rounding
        if fold.any():
            x[fold], c[fold] = self._corrected_near(robot, poses[fold], target[fold], a[fold])
        outside = ~np.all((x >= lo - LIMIT_TOLERANCE) & (x <= hi + LIMIT_TOLERANCE), axis=1)
        c[outside] = np.inf  # the walk stays inside the limits: a minimum may sit on one
        # the step's end is the minimum to rounding: take it and stop (not if its cost rose: another branch)
        last = rounding & (c <= cost + 100 * COST_RESOLUTION * np.maximum(cost, 1.0))
        return flat | rounding, ds, x, c, last

    def _tangent_step(self, robot: Robot, a: NDArray[np.float64], prev_n: NDArray[np.float64],
                      prev_slope: NDArray[np.float64], prev_ds: NDArray[np.float64], hess: NDArray[np.float64]
                      ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """At (m, n) angles: the unit tangents (signed as ``prev_n``), the cost's slope along them and the
        Newton arc step [rad] of :meth:`_descend` (secant curvature where it is positive)."""
        J = frame_jacobians(robot, angles_to_q(self.chain, a))
        n = np.linalg.svd(J)[2][:, -1, :]
        n *= np.where(np.sum(n * prev_n, axis=1) < 0, -1.0, 1.0)[:, None]
        slope = np.sum(n * self._cost_gradient(robot, a), axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            secant = (slope - prev_slope) / prev_ds
        curvature = np.where(np.isfinite(secant) & (secant > 0), secant, np.sum(n * n * hess, axis=1))
        return n, slope, np.clip(-slope / curvature, -CURVE_STEP, CURVE_STEP)

    def _exact_near(self, robot: Robot, poses: NDArray[np.float64], target: NDArray[np.float64]
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(m, n) exact solutions at their redundancy value nearest (m, n) ``target`` angles (NaN where none
        within :data:`CURVE_STEP`), and their (m,) costs (inf where none)."""
        L = self.chain.locked
        assert L is not None
        near, x = _nearest(self.solve_locked(poses, target[:, L])[0], target, CURVE_STEP)
        x = np.where(near[:, None], target + _wrap_fast(x - target), np.nan)
        return x, np.where(near, self._posture_cost(robot, np.nan_to_num(x)), np.inf)

    def _corrected_near(self, robot: Robot, poses: NDArray[np.float64], target: NDArray[np.float64],
                        start: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """:meth:`_exact_near` after moving each target onto the pose of ``start`` (its curve's pose) by
        minimum-norm Newton corrections on all joints (Pinocchio's world-aligned Jacobian and the stacked
        SE(3) error of :func:`log6_world`, all targets at once), for steps across a fold."""
        goal = self._tool_poses(robot, start)[0]
        x, moved = target.copy(), np.full_like(target, np.nan)
        live = np.arange(len(target))
        for _ in range(CORRECTIONS):
            H, J = self._tool_poses(robot, x[live])
            err = log6_world(H, goal[live, :3, :3], goal[live, :3, 3])
            met = np.max(np.abs(err), axis=1) < 1e-12
            moved[live[met]] = x[live[met]]
            keep = ~met
            live = live[keep]
            if not live.size:
                break
            x[live] += np.einsum("mij,mj->mi", np.linalg.pinv(J[keep]), err[keep])
        x, c = self._exact_near(robot, poses, np.nan_to_num(moved))
        bad = ~np.all(np.isfinite(moved), axis=1)
        x[bad], c[bad] = np.nan, np.inf
        return x, c

    def _tool_poses(self, robot: Robot, angles: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(m, 4, 4) world poses of the tool frame and (m, 6, nv) its world-aligned Jacobians at (m, n) angles
        (one Pinocchio call each: ``computeFrameJacobian`` also places the frame)."""
        model, data, fid = robot.model, robot.data, robot.ee_frame_id
        q = angles_to_q(self.chain, angles)
        H, J = np.empty((len(q), 4, 4)), np.empty((len(q), 6, robot.nv))
        for k, qk in enumerate(q):
            J[k] = pin.computeFrameJacobian(model, data, qk, fid, LWA)
            H[k] = data.oMf[fid].homogeneous
        return H, J

    def _cost_gradient(self, robot: Robot, angles: NDArray[np.float64]) -> NDArray[np.float64]:
        """(n,) gradient of :meth:`_posture_cost` at ``angles``."""
        d, half = self._centred(robot, angles)
        return 2 * d / half**2

    def _solutions_near(self, poses: NDArray[np.float64], values: NDArray[np.float64], guesses: NDArray[np.float64]
                        ) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
        """At each of M poses, the exact solution with the redundancy joint at ``values`` (M,) nearest to
        ``guesses`` (M, n): (M,) found (within 4 jump tolerances) and (M, n) angles (NaN where not)."""
        return _nearest(self.solve_locked(poses, values)[0], guesses, 4 * self.jump_tolerance)

    def start_solutions(self, robot: Robot, poses: NDArray[np.float64]) -> list[list[NDArray[np.float64]]]:
        """(n,) start angles of each branch at each of C base-frame poses (C, 4, 4), in a stable order."""
        if self.chain.locked is not None:
            return self._redundant_starts(robot, poses)
        Q = _solve_batch(self._robot(), poses, self.chain.n)[0]
        return self._distinct_many(robot, Q)

    # ------------------------------------------------------------------ tracking
    def track(self, starts: NDArray[np.float64], solve: BlockSolve, K: int, t: NDArray[np.float64],
              names: Sequence[str] | None = None, block: int = TRACK_BLOCK,
              rates: NDArray[np.float64] | None = None, between: BetweenSolve | None = None
              ) -> tuple[NDArray[np.float64], list[Reason | None]]:
        """Follow B branches along K samples by continuity.

        At each sample a branch takes the exact solution nearest to its prediction (linear
        extrapolation of its last two samples in time, :func:`step_ratios`; at the first step its start plus
        its start ``rates`` times the step), shifted by whole turns to continue
        its path; it is lost when there is none (out of reach), when the nearest is beyond :attr:`jump_tolerance`, or
        when the second nearest is less than twice as far (two solutions meet). Block by block, each
        branch is first assumed to keep the solution index it takes at the block's first sample, and
        that assumption is checked at every sample of the block at once; from the first sample where it
        fails (an index swap or a loss), the branch is followed sample by sample.

        Args:
            starts: (B, n) start angles [rad] (sample 0).
            solve: ``solve(idx, k0, k1)`` gives, for the branches ``idx`` (A,) at samples ``k0:k1``, their
                exact IK solutions (A, k1 - k0, S, n) (NaN-padded) and (A, k1 - k0) True where EAIK
                found none. It is asked ``block`` samples at a time, for the branches still alive.
            K: Number of samples.
            t: (K,) times [s].
            names: (n,) joint names used in the reasons.
            block: Samples per call of ``solve``.
            rates: (B, n) the branches' joint rates at sample 0 [rad/s] (a path that starts moving: without
                them its first step was predicted at rest, and a joint moving more than the jump tolerance in
                the first interval lost the branch); None: at rest.
            between: The solutions between two samples (:data:`BetweenSolve`): a branch the rules would lose
                by its jump (not by two solutions meeting: a singularity) is first followed across the interval
                in sub-steps (:meth:`_substeps`); None: not.

        Returns:
            ``(angles, reasons)``: (B, K, n) continuous angle paths (NaN after a loss) and per branch
            None or the :class:`Reason` it was lost.
        """
        B, n = starts.shape
        names = list(names) if names is not None else [f"joint {i + 1}" for i in range(n)]
        held = "" if self.chain.locked is None else f" with {names[self.chain.locked]} held"
        path = np.full((B, K, n), np.nan)
        path[:, 0] = starts
        # the sample before the first, as the linear prediction of the first step takes it: at rest, the start
        ahead = starts if rates is None or K < 2 else starts - np.asarray(rates, dtype=float) * float(t[1] - t[0])
        alive = np.ones(B, dtype=bool)
        reasons: list[Reason | None] = [None] * B
        for k0 in range(1, K, block):
            idx = np.flatnonzero(alive)
            if not idx.size:
                break
            k1 = min(K, k0 + block)
            sols, far = solve(idx, k0, k1)
            checked = self._checked_prefix(path, idx, k0, sols, far, t, ahead[idx])  # (A,) samples as assumed
            for k in range(k0 + int(checked.min()), k1):
                rows = np.flatnonzero(alive[idx] & (checked <= k - k0))
                if rows.size:
                    self._step(path, alive, reasons, idx[rows], k, sols[rows, k - k0], far[rows, k - k0], t, names,
                               held, ahead[idx[rows]], between)
        return path, reasons

    def _checked_prefix(self, path: NDArray[np.float64], idx: NDArray[np.int64], k0: int,
                        sols: NDArray[np.float64], far: NDArray[np.bool_], t: NDArray[np.float64],
                        ahead: NDArray[np.float64] | None = None) -> NDArray[np.int64]:
        """Fill ``path`` of branches ``idx`` from sample ``k0`` on, as long as each keeps the solution index it
        takes at ``k0`` and passes every test of :meth:`_step` (times ``t`` [s]; ``ahead``: (A, n) the sample
        before the first, :meth:`track`); (A,) how many samples each kept."""
        A, nk = far.shape
        r = np.arange(A)
        principal = _principal(sols)
        ratio = step_ratios(t, k0, k0 + nk)
        prev1 = path[idx, k0 - 1]
        ahead = prev1 if ahead is None else ahead
        pred0 = _linear_prediction(prev1, ahead if k0 == 1 else path[idx, k0 - 2], float(ratio[0]))
        d0 = _angle_gap(sols[:, 0], pred0[:, None, :], principal)
        d0[~np.isfinite(d0)] = np.inf
        s = np.argmin(d0, axis=1)
        seq = sols[r, :, s]  # (A, nk, n) the assumed solution at each sample
        # The path _step makes of them: it continues each sample from the linear prediction, so its rate
        # changes by the wrapped second difference (a whole number of turns away from seq, whatever the speed).
        prev2 = ahead if k0 == 1 else path[idx, k0 - 2]  # sample 1 is predicted by sample 0 and its rate
        ext = np.concatenate([prev2[:, None], prev1[:, None], seq], axis=1)
        rates = (prev1 - prev2)[:, None] + np.cumsum(_wrap_fast(ext[:, 2:] - 2.0 * ext[:, 1:-1] + ext[:, :-2]), axis=1)
        turns = np.round((prev1[:, None] + np.cumsum(rates, axis=1) - seq) / (2.0 * np.pi))
        assumed = seq + (2.0 * np.pi) * turns
        before = np.concatenate([prev2[:, None], prev1[:, None], assumed], axis=1)
        uniform = bool(np.all(ratio == 1.0))
        pred = _linear_prediction(before[:, 1:-1], before[:, :-2], ratio[None, :, None])
        dist = _angle_gap(sols, pred[:, :, None, :], principal)  # (A, nk, S)
        dist[~np.isfinite(dist)] = np.inf
        best = np.argmin(dist, axis=2)
        d1 = dist[r, :, s]  # the assumed solution's distance; where it is the nearest, the others' minimum is d2
        dist[r, :, s] = np.inf
        d2 = np.min(dist, axis=2)
        ok = ~far & (best == s[:, None]) & (d1 <= self.jump_tolerance) & ~_solutions_meet(d1, d2)
        if not uniform:  # the turns above follow uniform rates: keep only samples where _step's path is the same
            with np.errstate(invalid="ignore"):
                ok &= np.all(np.abs(pred + _wrap_fast(seq - pred) - assumed) <= 1e-6, axis=2)
        kept = np.where(ok.all(axis=1), nk, np.argmin(ok, axis=1))
        fill = np.arange(nk)[None, :] < kept[:, None]
        block = path[idx, k0:k0 + nk]
        block[fill] = assumed[fill]
        path[idx, k0:k0 + nk] = block
        return kept

    def _step(self, path: NDArray[np.float64], alive: NDArray[np.bool_], reasons: list[Reason | None],
              idx: NDArray[np.int64], k: int, sols: NDArray[np.float64], far: NDArray[np.bool_],
              t: NDArray[np.float64], names: list[str], held: str, ahead: NDArray[np.float64] | None = None,
              between: BetweenSolve | None = None) -> None:
        """Advance branches ``idx`` to sample ``k`` given their (A, S, n) solutions there, or mark them lost
        (``ahead``: (A, n) the sample before the first, :meth:`track`; None: the start, at rest); one the rules
        would lose by its jump goes across in sub-steps first (``between``)."""
        prev = path[idx, k - 1]
        before = (prev if ahead is None else ahead) if k == 1 else path[idx, k - 2]
        pred = _linear_prediction(prev, before, float(step_ratios(t, k, k + 1)[0]))
        diff, order, d1, d2 = _two_nearest(sols, pred)
        r = np.arange(len(idx))
        best = order[:, 0]
        step = diff[r, best]
        jump = ~far & (d1 > self.jump_tolerance)
        meet = ~far & ~jump & _solutions_meet(d1, d2)
        lost = far | jump | meet
        if between is not None and jump.any():  # two solutions meeting is a singularity: not carried across
            again = np.flatnonzero(jump)
            went, there = self._substeps(path, idx[again], k, between, t, before[again], d1[again])
            lost[again[went]] = False
            step[again[went]] = there[went] - pred[again[went]]
        for i in np.flatnonzero(lost).tolist():
            other = diff[i, order[i, 1]] - diff[i, best[i]] if meet[i] else None
            reasons[int(idx[i])] = self._loss(float(t[k]), bool(far[i]), float(d1[i]), other, names, held)
        alive[idx[lost]] = False
        keep = ~lost
        path[idx[keep], k] = pred[keep] + step[keep]

    def _substeps(self, path: NDArray[np.float64], idx: NDArray[np.int64], k: int, between: BetweenSolve,
                  t: NDArray[np.float64], before: NDArray[np.float64], d1: NDArray[np.float64]
                  ) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
        """Follow branches ``idx`` from sample k - 1 to k in 2, 4, ... up to :data:`MAX_SUBSTEPS` equal sub-steps
        (the poses between the two samples' of :data:`BetweenSolve`), each by :meth:`track`'s rules: the nearest
        exact solution to the linear prediction, within :attr:`jump_tolerance`, and the second nearest at least
        twice as far. A branch goes on to twice the sub-steps only while its largest distance from a prediction
        up to the sub-step that fails (``d1`` (A,): the interval's) falls to :data:`SUBSTEP_GAIN` of it or less
        (a linear prediction's error shrinks two- to fourfold; a jump to another solution does not). ``before``
        (A, n): the point before sample k - 1 as the prediction takes it. Returns (A,) True where a branch got to
        sample k and (A, n) its angles there."""
        last0 = path[idx, k - 1]
        ratio0 = float(step_ratios(t, k, k + 1)[0])  # the interval over the one before
        worst, m = np.where(np.isfinite(d1), d1, np.inf), 2
        kept, out = np.zeros(len(idx), dtype=bool), np.full(last0.shape, np.nan)
        todo = np.arange(len(idx))
        while m <= MAX_SUBSTEPS and todo.size:
            sols, far = between(idx[todo], k, np.arange(1, m + 1) / m)
            last, prev = last0[todo], before[todo]
            ok, largest = np.ones(todo.size, dtype=bool), np.zeros(todo.size)
            r = np.arange(todo.size)
            for j in range(m):
                pred = last + (ratio0 / m if j == 0 else 1.0) * (last - prev)
                diff, order, near, second = _two_nearest(sols[:, j], pred)
                largest = np.where(ok, np.maximum(largest, near), largest)  # up to the sub-step that fails
                ok &= ~far[:, j] & (near <= self.jump_tolerance) & ~_solutions_meet(near, second)
                prev, last = last, pred + np.where(ok[:, None], diff[r, order[:, 0]], 0.0)
            kept[todo[ok]], out[todo[ok]] = True, last[ok]
            better = ~ok & (largest <= SUBSTEP_GAIN * worst[todo])
            worst[todo] = largest
            todo, m = todo[better], 2 * m
        return kept, out

    def _loss(self, t: float, far: bool, d1: float, other: NDArray[np.float64] | None, names: list[str],
              held: str) -> Reason:
        """Why a branch is lost at time ``t`` [s]: out of reach (``far``), the nearest solution ``d1`` [rad]
        beyond the jump tolerance, or (``other``: the two nearest solutions' difference) two solutions meeting."""
        if far:
            return Reason(ReasonKind.BRANCH_LOST, t=t,
                          detail=f"out of reach{held}: no exact IK solution, only EAIK's least-squares one")
        if other is None:
            return Reason(ReasonKind.BRANCH_LOST, t=t, value=d1, limit=self.jump_tolerance,
                          detail=f"the nearest analytic solution is {d1:.3g} rad from the branch's "
                                 "prediction: it ends at a workspace boundary or singularity between samples, or "
                                 "the samples are too far apart to follow it")
        j = int(np.argmax(np.round(np.abs(other), 12)))  # ties within rounding go to the first joint
        coarse = (f", or samples too far apart to tell them apart (the nearest is {d1:.3g} rad from the "
                  "branch's prediction; more samples may)" if d1 > MEET_COARSE * self.jump_tolerance else "")
        return Reason(ReasonKind.BRANCH_LOST, t=t, joint=names[j], value=d1,
                      detail=f"two IK solutions meet{held}, {abs(other[j]):.3g} rad apart in {names[j]}: "
                             f"a singularity or the workspace boundary{coarse}")

    # ------------------------------------------------------------------ the solver interface
    def branches(self, robot: Robot, ee: EETrajectory, space: TaskSpace) -> list[BranchPath]:
        """All branches along one EE path."""
        return self.branches_many(robot, ee.batched(), space)[0]

    def branches_many(self, robot: Robot, ees: EETrajectory, space: TaskSpace, screen: StartScreen | None = None
                      ) -> list[list[BranchPath]]:
        """Branches of every candidate of a batch: analytic starts, the ``screen`` on them, then all solutions
        along the paths of the branches it passes."""
        L = self.chain.locked
        T = base_frame_poses(robot, ees)
        C, K = T.shape[:2]
        starts = self.start_solutions(robot, T[:, 0])
        owners = [(c, a) for c in range(C) for a in starts[c]]
        out: list[list[BranchPath]] = [[] for _ in range(C)]
        if owners:
            start_q = angles_to_q(self.chain, np.array([a for _, a in owners]))
            held = () if L is None else (self._velocity_index(robot, L),)
            names = name_branches(robot.model, [c for c, _ in owners], start_q, [held] * len(owners))
            stopped = [None] * len(owners) if screen is None else screen(np.array([c for c, _ in owners]), start_q)
            go = [i for i, why in enumerate(stopped) if why is None]
            reasons: list[Reason | None] = list(stopped)
            q = np.full((len(owners), K, robot.nq), np.nan)
            if go:
                tracked = [owners[i] for i in go]
                paths, found = self.track(np.array([a for _, a in tracked]), self._block_solver(T, tracked), K,
                                          ees.t, robot.joint_names, block=TRACK_BLOCK_6R if L is None else TRACK_BLOCK,
                                          rates=self._start_rates(robot, ees, tracked),
                                          between=self._between_solver(T, tracked))
                q[go] = angles_to_q(self.chain, paths)
                for i, why in zip(go, found, strict=True):
                    reasons[i] = why
            for i, (c, _) in enumerate(owners):
                path = q[i] if reasons[i] is None else screened_start(start_q[i], K) if stopped[i] else None
                out[c].append(BranchPath(names[i], path, reasons[i], held_joints=held))
        for c in range(C):
            if not out[c]:
                out[c] = [BranchPath("b1", None, Reason(ReasonKind.UNREACHABLE, t=float(ees.t[0]),
                                                         detail="EAIK finds no exact IK solution"))]
        return out

    def _block_solver(self, T: NDArray[np.float64], owners: list[tuple[int, NDArray[np.float64]]]) -> BlockSolve:
        """The ``solve`` of :meth:`track` for branches ``owners`` (candidate, start angles) on (C, K, 4, 4) poses.

        A 6R arm's branches of one candidate share its solutions: all of them are solved at once, in one
        batched call. A 7R branch has its own redundancy value: its poses are solved block by block, only
        while it is alive.
        """
        n, L = self.chain.n, self.chain.locked
        C, K = T.shape[:2]
        cand = np.array([c for c, _ in owners])
        if L is None:
            if K < 2:  # nothing to track
                return lambda idx, k0, k1: (np.full((len(idx), 0, 1, n), np.nan), np.ones((len(idx), 0), dtype=bool))
            used, row = np.unique(cand, return_inverse=True)  # only the candidates with a branch to track
            sol, far = _solve_batch(self._robot(), T[used, 1:].reshape(-1, 4, 4), n)
            sol, far = sol.reshape(len(used), K - 1, -1, n), far.reshape(len(used), K - 1)
            return lambda idx, k0, k1: (sol[row[idx], k0 - 1:k1 - 1], far[row[idx], k0 - 1:k1 - 1])
        locked = np.array([a[L] for _, a in owners])

        def solve(idx: NDArray[np.int64], k0: int, k1: int) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
            s, f = self.solve_locked(T[cand[idx], k0:k1].reshape(-1, 4, 4), np.repeat(locked[idx], k1 - k0))
            return s.reshape(len(idx), k1 - k0, -1, n), f.reshape(len(idx), k1 - k0)

        return solve

    def _between_solver(self, T: NDArray[np.float64], owners: list[tuple[int, NDArray[np.float64]]]) -> BetweenSolve:
        """The ``between`` of :meth:`track` for branches ``owners`` on (C, K, 4, 4) base-frame poses: the poses
        between two samples with the position along the segment and the orientation along the geodesic, solved
        in one call (a 7R branch at its redundancy value)."""
        n, L = self.chain.n, self.chain.locked
        cand = np.array([c for c, _ in owners])
        locked = None if L is None else np.array([a[L] for _, a in owners])

        def between(idx: NDArray[np.int64], k: int, fractions: NDArray[np.float64]
                    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
            A, F = len(idx), len(fractions)
            T0, T1 = T[cand[idx], k - 1], T[cand[idx], k]
            poses = np.zeros((A, F, 4, 4))
            poses[..., 3, 3] = 1.0
            poses[..., :3, :3], poses[..., :3, 3] = poses_between(T0[:, :3, :3], T0[:, :3, 3], T1[:, :3, :3],
                                                                  T1[:, :3, 3], fractions)
            flat = poses.reshape(-1, 4, 4)
            if locked is None:
                sol, far = _solve_batch(self._robot(), flat, n)
            else:
                sol, far = self.solve_locked(flat, np.repeat(locked[idx], F))
            return sol.reshape(A, F, -1, n), far.reshape(A, F)

        return between

    def _start_rates(self, robot: Robot, ees: EETrajectory, owners: list[tuple[int, NDArray[np.float64]]]
                     ) -> NDArray[np.float64] | None:
        """(B, n) each branch's joint rates at sample 0 [rad/s], from the tool's twist there (world-aligned, the
        batch's ``ees``) through Pinocchio's world-aligned Jacobian, least squares (a 7R arm's held joint at
        rest); None when every twist there is zero (a path that starts at rest: the prediction is the start)."""
        twist = np.asarray(ees.twist, dtype=float).reshape(-1, len(ees.t), 6)[:, 0]
        if not np.any(twist):
            return None
        model, data, fid, L = robot.model, robot.data, robot.ee_frame_id, self.chain.locked
        out = np.zeros((len(owners), self.chain.n))
        keep = [i for i in range(self.chain.n) if i != L]
        for b, (c, a) in enumerate(owners):
            J = pin.computeFrameJacobian(model, data, angles_to_q(self.chain, a), fid, LWA)[:, keep]
            out[b, keep] = np.linalg.lstsq(J, twist[c], rcond=None)[0]
        return out

    def _velocity_index(self, robot: Robot, joint: int) -> int:
        return int(robot.model.idx_vs[joint + 1])
