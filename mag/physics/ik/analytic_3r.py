"""Closed-form IK of the planar 3R arm, both elbow branches (docs/method.md#analytic-3r-ik)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from mag.exceptions import ModelError, TaskError
from mag.inputs.robot import Robot
from mag.inputs.task import TaskSpace
from mag.physics.angles import continuous_path
from mag.physics.ik.base import BranchPath, StartScreen, screened_after
from mag.physics.kinematics import EETrajectory
from mag.reasons import Reason, ReasonKind

PLACEMENT_TOLERANCE = 1e-12
"""Tolerance [m, -] of the structural checks on the joint placements of a planar 3R model."""


@dataclass(frozen=True)
class Planar3RGeometry:
    """Link lengths of a planar 3R arm in [m], read from the Pinocchio model."""

    L1: float
    L2: float
    L3: float


def planar_3r_geometry(robot: Robot) -> Planar3RGeometry:
    """Read L1, L2, L3 from a planar 3R model (three revolute-z joints in series along +x).

    Placements are read relative to the arm's base, so a base placed anywhere in the world
    (turned in its plane, hung from a ceiling) keeps the arm analytic.

    Raises:
        ModelError: the model is not a planar 3R arm of that form.
    """
    m = robot.model
    kinds = [m.joints[j].shortname() for j in range(1, m.njoints)]
    if m.njoints != 4 or any(k != "JointModelRZ" for k in kinds) or list(m.parents)[1:] != [0, 1, 2]:
        raise ModelError(f"joints {kinds}; the analytic_3r IK expects three revolute joints about +z in series",
                         source=robot.source, field="ik")

    def along_x(M: pin.SE3, what: str) -> float:
        tol = PLACEMENT_TOLERANCE
        if not (np.allclose(M.rotation, np.eye(3), atol=tol) and np.allclose(M.translation[1:], 0, atol=tol)):
            raise ModelError(f"{what} is not a pure translation along +x; analytic_3r IK does not apply",
                             source=robot.source, field="ik")
        return float(M.translation[0])

    first = robot.base_in_world.actInv(m.jointPlacements[1])
    if not np.allclose(first.translation, 0, atol=PLACEMENT_TOLERANCE):
        along_x(first, "joint 1 placement (in the base frame)")
    elif not np.allclose(first.rotation, np.eye(3), atol=PLACEMENT_TOLERANCE):
        raise ModelError("joint 1 is turned in the base frame; analytic_3r IK does not apply", source=robot.source,
                         field="ik")
    tool = m.frames[robot.ee_frame_id]
    if tool.parentJoint != 3:
        raise ModelError("the tool frame is not on link 3; analytic_3r IK does not apply", source=robot.source,
                         field="ee_frame")
    return Planar3RGeometry(
        L1=along_x(m.jointPlacements[2], "joint 2 placement"),
        L2=along_x(m.jointPlacements[3], "joint 3 placement"),
        L3=along_x(tool.placement, "tool frame placement"),
    )


def check_planar_base(robot: Robot) -> None:
    """Raise unless the base keeps the arm's plane in the world x-y plane (base z along +z or -z)."""
    if abs(abs(robot.base_in_world.rotation[2, 2]) - 1.0) > 1e-9:
        raise ModelError("the base turns the arm's plane out of the world x-y plane; expected a base rotated about "
                         "z (or flipped, z down) for a planar task", source=robot.source, field="base")


class Analytic3R:
    """Closed-form IK of the planar 3R arm, both elbow branches (paper appendix, corrected).

    With the wrist ``w = p_ee - L3 (cos phi, sin phi)``, ``alpha = atan2(wy, wx)``,
    ``c = (|w|^2 + L1^2 - L2^2) / (2 L1)``: ``theta1 = alpha +- acos(c / |w|)``
    (``positive``/``negative``), ``theta2 = atan2(wy - L1 s1, wx - L1 c1) - theta1``,
    ``theta3 = phi - theta1 - theta2``. Targets are expressed in the arm's base frame first.
    """

    names = ("positive", "negative")
    max_branches = 2
    """Branches per candidate (elbow up/down; the memory estimate of mag.evaluate)."""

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
        return self.branches_many(robot, ee.batched(), space)[0]

    def branches_many(self, robot: Robot, ees: EETrajectory, space: TaskSpace, screen: StartScreen | None = None
                      ) -> list[list[BranchPath]]:
        """Both branches for every candidate of a batch, vectorised over candidates and samples; a branch the
        ``screen`` gives a reason at its start keeps only its start and that reason."""
        if space is not TaskSpace.PLANAR:
            where, field = robot.ik_field
            raise ModelError("analytic_3r IK needs a planar task", source=where, field=field)
        check_planar_base(robot)
        g = self.geometry(robot)
        base = robot.base_in_world
        p = (ees.p - base.translation) @ base.rotation  # base frame, (C, K, 3)
        R = np.einsum("ji,ckjl->ckil", base.rotation, ees.R)
        if np.any(np.abs(R[..., 2, 2] - 1.0) > 1e-9):
            raise TaskError("the EE target's z axis is not the planar arm's z axis (base frame); an arm hung upside "
                            "down needs the grasp orientation flipped (rpy [pi, 0, 0])", source=robot.source,
                            field="grasp orientation")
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
                reason = Reason(ReasonKind.UNREACHABLE, t=float(ees.t[k]), value=float(rw[c, k]),
                                detail=f"wrist at {rw[c, k]:.4g} m from joint 1")
                out.append([BranchPath(name, None, reason) for name in self.names])
            else:
                out.append([BranchPath(name, q[c]) for name, q in zip(self.names, per_branch, strict=True)])
        return out if screen is None else screened_after(out, screen)
