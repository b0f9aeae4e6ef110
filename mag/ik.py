"""Inverse kinematics along a path: the IK interface and the analytic planar 3R solver."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag.exceptions import ModelError
from mag.kinematics import EETrajectory
from mag.robot import Robot
from mag.task import TaskSpace


@dataclass(frozen=True)
class BranchPath:
    """One IK branch tracked along the path.

    Attributes:
        name: Branch name (``positive``/``negative`` for the 3R arm, ``b1``... for numerical IK).
        q: (K, nq) continuous joint path, or None when the branch is not feasible.
        reason: Why the branch is infeasible ("" when feasible).
        posture: (nq,) posture the null-space term of a redundant arm pulls towards (the branch's
            start), or None (square arms; no self-motion term).
    """

    name: str
    q: NDArray[np.float64] | None
    reason: str = ""
    posture: NDArray[np.float64] | None = None

    @property
    def feasible(self) -> bool:
        """True when the branch reaches every sample."""
        return self.q is not None


class IKSolver(Protocol):
    """Solves IK along EE paths and returns the arm's branches."""

    def branches(self, robot: Robot, ee: EETrajectory, space: TaskSpace) -> list[BranchPath]:
        """All branches of the arm for one (unbatched) EE path."""
        ...

    def branches_many(self, robot: Robot, ees: EETrajectory, space: TaskSpace) -> list[list[BranchPath]]:
        """Branches for each candidate of a batched EE path (the evaluator's entry point)."""
        ...


class PerPathSolver:
    """Mixin: solve a batch candidate by candidate with :meth:`branches`."""

    def branches(self, robot: Robot, ee: EETrajectory, space: TaskSpace) -> list[BranchPath]:
        """All branches for one EE path (to be implemented)."""
        raise NotImplementedError

    def branches_many(self, robot: Robot, ees: EETrajectory, space: TaskSpace) -> list[list[BranchPath]]:
        """Branches per candidate, one :meth:`branches` call each."""
        return [self.branches(robot, ees.at(i), space) for i in range(len(ees))]


def wrap_to_pi(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """Wrap angles into (-pi, pi] [rad]."""
    return np.pi - np.mod(np.pi - angle, 2.0 * np.pi)


def continuous_path(angles: NDArray[np.float64]) -> NDArray[np.float64]:
    """First sample wrapped into (-pi, pi], later samples unwrapped from it (spec section 2).

    Args:
        angles: ([C,] K, n) joint angles [rad], time on the second-to-last axis.
    """
    unwrapped = np.unwrap(angles, axis=-2)
    first = unwrapped[..., :1, :]
    return unwrapped + (wrap_to_pi(first) - first)


def check_limits(robot: Robot, q: NDArray[np.float64], t: NDArray[np.float64]) -> str:
    """Reason string for the first joint-limit violation on a path, "" if none."""
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    bad = (q < lo - 1e-12) | (q > hi + 1e-12)
    if not bad.any():
        return ""
    k, i = np.argwhere(bad)[0]
    name = robot.joint_names[i] if robot.nq == robot.nv else f"q[{i}]"
    return f"joint {name} limit [{lo[i]:.4g}, {hi[i]:.4g}] rad violated at t = {t[k]:.4g} s (q = {q[k, i]:.6g})"


@dataclass(frozen=True)
class Planar3RGeometry:
    """Link lengths of a planar 3R arm in [m], read from the Pinocchio model."""

    L1: float
    L2: float
    L3: float


def planar_3r_geometry(robot: Robot) -> Planar3RGeometry:
    """Read L1, L2, L3 from a planar 3R model (three revolute-z joints in series along +x).

    Raises:
        ModelError: the model is not a planar 3R arm of that form.
    """
    m = robot.model
    kinds = [m.joints[j].shortname() for j in range(1, m.njoints)]
    if m.njoints != 4 or any(k != "JointModelRZ" for k in kinds) or list(m.parents)[1:] != [0, 1, 2]:
        raise ModelError(f"joints {kinds}; the analytic_3r IK expects three revolute joints about +z in series",
                         source=robot.source, field="ik")

    def along_x(M: pin.SE3, what: str) -> float:
        if not (np.allclose(M.rotation, np.eye(3), atol=1e-12) and np.allclose(M.translation[1:], 0, atol=1e-12)):
            raise ModelError(f"{what} is not a pure translation along +x; analytic_3r IK does not apply",
                             source=robot.source, field="ik")
        return float(M.translation[0])

    if not np.allclose(m.jointPlacements[1].translation, 0, atol=1e-12):
        along_x(m.jointPlacements[1], "joint 1 placement")
    tool = m.frames[robot.ee_frame_id]
    if tool.parentJoint != 3:
        raise ModelError("the tool frame is not on link 3; analytic_3r IK does not apply", source=robot.source,
                         field="ee_frame")
    return Planar3RGeometry(
        L1=along_x(m.jointPlacements[2], "joint 2 placement"),
        L2=along_x(m.jointPlacements[3], "joint 3 placement"),
        L3=along_x(tool.placement, "tool frame placement"),
    )


class Analytic3R:
    """Closed-form IK of the planar 3R arm, both elbow branches (spec section 5, paper appendix corrected).

    With the wrist ``w = p_ee - L3 (cos phi, sin phi)``, ``alpha = atan2(wy, wx)``,
    ``c = (|w|^2 + L1^2 - L2^2) / (2 L1)``: ``theta1 = alpha +- acos(c / |w|)``
    (``positive``/``negative``), ``theta2 = atan2(wy - L1 s1, wx - L1 c1) - theta1``,
    ``theta3 = phi - theta1 - theta2``. Targets are expressed in the arm's base frame first.
    """

    names = ("positive", "negative")

    def __init__(self) -> None:
        """Create the solver; link lengths are read from the first robot it sees, once."""
        self._geometry: tuple[int, Planar3RGeometry] | None = None

    def geometry(self, robot: Robot) -> Planar3RGeometry:
        """Link lengths of ``robot`` (cached per model)."""
        if self._geometry is None or self._geometry[0] != id(robot.model):
            self._geometry = (id(robot.model), planar_3r_geometry(robot))
        return self._geometry[1]

    def branches(self, robot: Robot, ee: EETrajectory, space: TaskSpace) -> list[BranchPath]:
        """Both branches along one path; a branch with an unreachable sample is infeasible."""
        batch = EETrajectory(t=ee.t, p=ee.p[None], R=ee.R[None], twist=ee.twist[None], accel=ee.accel[None],
                             r_world=ee.r_world[None])
        return self.branches_many(robot, batch, space)[0]

    def branches_many(self, robot: Robot, ees: EETrajectory, space: TaskSpace) -> list[list[BranchPath]]:
        """Both branches for every candidate of a batch, vectorised over candidates and samples."""
        if space is not TaskSpace.PLANAR:
            raise ModelError("analytic_3r IK needs a planar task", source=robot.source, field="ik")
        g = self.geometry(robot)
        base = robot.base_in_world
        p = (ees.p - base.translation) @ base.rotation  # base frame, (C, K, 3)
        R = np.einsum("ji,ckjl->ckil", base.rotation, ees.R)
        phi = np.arctan2(R[..., 1, 0], R[..., 0, 0])
        wx = p[..., 0] - g.L3 * np.cos(phi)
        wy = p[..., 1] - g.L3 * np.sin(phi)
        rw = np.hypot(wx, wy)
        alpha = np.arctan2(wy, wx)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = (rw**2 + g.L1**2 - g.L2**2) / (2.0 * g.L1 * rw)
        unreachable = (rw == 0.0) | ~(np.abs(ratio) <= 1.0)
        acos = np.arccos(np.clip(ratio, -1.0, 1.0))
        per_branch = []
        for sign in (1.0, -1.0):
            th1 = alpha + sign * acos
            th2 = np.arctan2(wy - g.L1 * np.sin(th1), wx - g.L1 * np.cos(th1)) - th1
            th3 = phi - th1 - th2
            per_branch.append(continuous_path(np.stack([th1, th2, th3], axis=-1)))
        out: list[list[BranchPath]] = []
        for c in range(p.shape[0]):
            if unreachable[c].any():
                k = int(np.argmax(unreachable[c]))
                reason = f"unreachable at t = {ees.t[k]:.4g} s (wrist at {rw[c, k]:.4g} m from joint 1)"
                out.append([BranchPath(name, None, reason) for name in self.names])
            else:
                out.append([BranchPath(name, q[c]) for name, q in zip(self.names, per_branch, strict=True)])
        return out


def solver_for(robot: Robot) -> IKSolver:
    """The IK solver named by the robot's sidecar."""
    from mag.robot import IKKind

    if robot.ik is IKKind.ANALYTIC_3R:
        return Analytic3R()
    from mag.numerical_ik import NumericalIK

    return NumericalIK()
