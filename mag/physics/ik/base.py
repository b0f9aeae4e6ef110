"""The IK interface: branch records, the solver protocol, angle wrapping and the joint-limit check."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple, Protocol, cast

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag.inputs.robot import Robot, joint_unit
from mag.inputs.task import TaskSpace
from mag.physics.kinematics import EETrajectory
from mag.reasons import Reason, ReasonKind
from mag.tolerances import JOINT_LIMIT_SLACK

LIMIT_TOLERANCE = JOINT_LIMIT_SLACK
"""A joint counts as inside its position limits up to this margin [rad or m]."""

MAX_SUBSTEPS = 16
"""Sub-steps at most into which a solver's tracking splits an interval a branch cannot cross in one (2, 4, ...:
:meth:`mag.physics.ik.numerical.NumericalIK._substeps`, :meth:`mag.physics.ik.eaik_ik.EAIKSolver._substeps`)."""


@dataclass(frozen=True)
class BranchPath:
    """One IK branch tracked along the path.

    Attributes:
        name: Branch name (``positive``/``negative`` for the 3R arm, ``b1``... for general arms).
        q: (K, nq) continuous joint path, or None when the branch is not feasible; a branch a
            :data:`StartScreen` stopped at its start keeps its first row (the start), NaN after it.
        reason: Why the branch is infeasible (None when feasible).
        posture: (nq,) posture of a redundant arm's null-space pull (numerical IK), or None.
        held_joints: Velocity indices of the joints a redundant arm holds still along the path (its
            redundancy parameters; docs/method.md#redundant-arms), empty for a square arm.
    """

    name: str
    q: NDArray[np.float64] | None
    reason: Reason | None = None
    posture: NDArray[np.float64] | None = None
    held_joints: tuple[int, ...] = ()

    @property
    def feasible(self) -> bool:
        """True when the branch reaches every sample."""
        return self.q is not None and self.reason is None


StartScreen = Callable[[NDArray[np.int64], NDArray[np.float64]], list[Reason | None]]
"""Checks of branches at their start, before they are tracked (docs/method.md#the-start-screen): called with
the (B,) candidate index (in the batch) and the (B, nq) start configuration of each branch, it returns each
branch's reason (None: track it). A screened branch is not tracked: it keeps its start and that reason."""


def screened_start(q0: NDArray[np.float64], K: int) -> NDArray[np.float64]:
    """(K, nq) the joint path of a branch stopped at its start ``q0`` (nq,) by a screen: NaN after its first row."""
    q = np.full((K, len(q0)), np.nan)
    q[0] = q0
    return q


def screened_after(out: list[list[BranchPath]], screen: StartScreen) -> list[list[BranchPath]]:
    """``out`` (branches per candidate) with ``screen`` applied to the starts of the branches that have a path and
    no reason yet, for a solver whose paths come all at once (the 3R's) or that takes no screen: a screened
    branch is cut back to its start."""
    rows = [(c, b) for c, per in enumerate(out) for b, branch in enumerate(per)
            if branch.q is not None and branch.reason is None]
    if not rows:
        return out
    starts = np.array([cast(NDArray[np.float64], out[c][b].q)[0] for c, b in rows])
    why = screen(np.array([c for c, _ in rows], dtype=np.int64), starts)
    for (c, b), reason, q0 in zip(rows, why, starts, strict=True):
        if reason is not None:
            branch = out[c][b]
            out[c][b] = BranchPath(branch.name, screened_start(q0, len(cast(NDArray[np.float64], branch.q))), reason,
                                   branch.posture, branch.held_joints)
    return out


class IKSolver(Protocol):
    """Solves IK along EE paths and returns the arm's branches."""

    def branches(self, robot: Robot, ee: EETrajectory, space: TaskSpace) -> list[BranchPath]:
        """All branches of the arm for one (unbatched) EE path."""
        ...

    def branches_many(self, robot: Robot, ees: EETrajectory, space: TaskSpace) -> list[list[BranchPath]]:
        """Branches for each candidate of a batched EE path (the evaluator's entry point)."""
        ...


class ScreeningSolver(IKSolver, Protocol):
    """An :class:`IKSolver` whose ``branches_many`` also takes a ``screen`` (mag's own solvers): the branches it
    gives a reason at their start are not tracked (:data:`StartScreen`)."""

    def branches_many(self, robot: Robot, ees: EETrajectory, space: TaskSpace, screen: StartScreen | None = None
                      ) -> list[list[BranchPath]]:
        """Branches for each candidate of a batched EE path, ``screen`` applied to their starts."""
        ...


def check_limits(robot: Robot, q: NDArray[np.float64], t: NDArray[np.float64]) -> Reason | None:
    """The first joint-limit violation on a (K, nq) path, or None."""
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    bad = (q < lo - LIMIT_TOLERANCE) | (q > hi + LIMIT_TOLERANCE)
    if not bad.any():
        return None
    k, i = np.argwhere(bad)[0]
    name, unit = joint_of_coordinate(robot.model, int(i))
    return Reason(ReasonKind.JOINT_LIMIT, t=float(t[k]), joint=name, value=float(q[k, i]),
                  limit=(float(lo[i]), float(hi[i])), unit=unit)


def joint_of_coordinate(model: pin.Model, i: int) -> tuple[str, str]:
    """The name of the joint whose configuration holds coordinate ``i`` of q, and its unit (``m`` for a prismatic
    joint, else ``rad``): with a continuous joint (two coordinates, cos and sin) q's index is not the joint's."""
    for j in range(1, model.njoints):
        if model.idx_qs[j] <= i < model.idx_qs[j] + model.nqs[j]:
            return str(model.names[j]), joint_unit(model, j)
    return f"q[{i}]", "rad"


class Targets(NamedTuple):
    """M target poses of the tool frame, world frame: (M, 3, 3) rotations and (M, 3) positions [m]
    (and the same poses as an (M,) object array of ``pin.SE3`` when they were given so, for
    :meth:`NumericalIK._errors_exact`)."""

    R: NDArray[np.float64]
    p: NDArray[np.float64]
    se3: NDArray[np.object_] | None = None

    @classmethod
    def of(cls, poses: Sequence[pin.SE3] | Targets) -> Targets:
        """The stack of ``poses`` (returned as is when already stacked)."""
        if isinstance(poses, Targets):
            return poses
        listed = list(cast(Sequence[pin.SE3], poses))
        se3 = np.empty(len(listed), dtype=object)
        for i, T in enumerate(listed):
            se3[i] = T
        return cls(np.array([T.rotation for T in listed]).reshape(-1, 3, 3),
                   np.array([T.translation for T in listed]).reshape(-1, 3), se3)

    def take(self, index: NDArray[np.int64] | NDArray[np.bool_]) -> Targets:
        """The targets at ``index`` (indices or a mask)."""
        return Targets(self.R[index], self.p[index], None if self.se3 is None else self.se3[index])

    def pose(self, i: int) -> pin.SE3:
        """Target ``i`` as a ``pin.SE3``."""
        return self.se3[i] if self.se3 is not None else pin.SE3(self.R[i], self.p[i])
