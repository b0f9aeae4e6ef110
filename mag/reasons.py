"""Why a (candidate, branch) pair is infeasible, as data: a kind, a time, a joint, a value and a limit.

Records are built where the check is made (IK, limits, singularity, saturation) and rendered to
text only at the edges (CSV, console, error messages), see docs/method.md#feasibility.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass


class ReasonKind(str, enum.Enum):
    """The check a pair failed."""

    UNREACHABLE = "unreachable"
    """No IK solution for the pose (out of the workspace)."""
    BRANCH_LOST = "branch lost"
    """The branch cannot be followed continuously (it leaves the workspace, merges or jumps)."""
    JOINT_LIMIT = "joint limit"
    """A joint leaves its position limits."""
    SINGULAR = "singular"
    """The task Jacobian is singular (sigma_min / sigma_max below the threshold)."""
    SATURATED = "saturated"
    """Peak torque or joint speed above the URDF effort or velocity limit."""
    PARTNER = "partner arm"
    """Another arm of a cooperative tuple is infeasible."""
    COLLISION = "collision"
    """The arm touches itself, the held object or an obstacle along the path (:mod:`mag.feasibility`)."""
    GRIPPER = "gripper"
    """The object's chord along the gripper's closing axis does not fit its opening (chord and opening in it)."""
    APPROACH = "approach"
    """The pre-grasp pose is out of reach on the branch, or the straight approach with the fingers open collides."""
    CLEARANCE = "clearance"
    """The least distance to the environment or to the arm itself is below ``min_clearance``."""
    NOT_NEAREST = "not the branch nearest q_start"
    """Another branch of the same candidate starts nearer the current joint state (``nearest_branch``)."""


@dataclass(frozen=True)
class Reason:
    """One infeasibility.

    Attributes:
        kind: Which check failed.
        t: Time of the first failing sample [s], or None.
        joint: Joint name involved, or None.
        value: The offending value (joint angle [rad], ratio, distance [m], ...), or None.
        limit: The limit it was compared with, or None.
        detail: Free text rendered after the time, in parentheses (may be empty).
        bodies: The bodies in contact (collision, approach): pairs of link, object or obstacle names.
        depth: Penetration depth of the first contact [m] (collision), or None.
        unit: The unit of ``value`` and ``limit`` where the kind does not fix it (a joint limit: rad or m).
    """

    kind: ReasonKind
    t: float | None = None
    joint: str | None = None
    value: float | None = None
    limit: tuple[float, float] | float | None = None
    detail: str = ""
    bodies: tuple[tuple[str, str], ...] = ()
    depth: float | None = None
    unit: str = "rad"

    @property
    def text(self) -> str:
        """The one-line text of the CSV ``reason`` column."""
        where = "" if self.t is None else f" at t = {self.t:.4g} s"
        if self.kind is ReasonKind.SATURATED:
            return f"saturated: {self.detail}"
        if self.kind is ReasonKind.JOINT_LIMIT and isinstance(self.limit, tuple):
            lo, hi = self.limit
            return f"joint {self.joint} limit [{lo:.6g}, {hi:.6g}] {self.unit} violated{where} (q = {self.value:.6g})"
        if self.kind is ReasonKind.SINGULAR:
            between = f", {self.detail}" if self.detail else ""
            return f"singular task Jacobian{where} (sigma_min/sigma_max = {self.value:.3g}{between})"
        if self.kind is ReasonKind.COLLISION and self.depth is not None:
            return f"collision{where} ({self.detail}; depth {self.depth * 1000:.3g} mm)"
        tail = f" ({self.detail})" if self.detail else ""
        return f"{self.kind.value}{where}{tail}"

    def __str__(self) -> str:
        """Same as :attr:`text`."""
        return self.text
