"""The 1-DoF joint kinds mag's batched chain computations cover, and a joint's unit axis.

Every joint a fixed-base URDF gives is one of them: revolute (``RUB*``: continuous, q holds (cos, sin),
``nq = 2``, ``nv = 1``) or prismatic, about or along an axis of its frame or an unaligned one. Spherical,
free-flyer, planar, composite, mimic and helical joints are left to Pinocchio's own loops.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

REVOLUTE = frozenset({"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
                      "JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned"})
"""Pinocchio joint types that are revolute (a Jacobian column ``[z x (p_e - p); z]``)."""

PRISMATIC = frozenset({"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"})
"""Pinocchio joint types that are prismatic (a Jacobian column ``[t; 0]``)."""

ONE_DOF = REVOLUTE | PRISMATIC
"""Both kinds."""


def joint_axis(model: pin.Model, j: int) -> NDArray[np.float64]:
    """The unit axis of 1-DoF joint ``j`` of ``model`` in its own frame: the angular part of its motion
    subspace for a revolute joint, the linear part for a prismatic one (at the neutral configuration)."""
    joint = model.joints[j]
    data = joint.createData()
    joint.calc(data, pin.neutral(model))
    s = np.asarray(data.S, dtype=float).reshape(6)
    axis = s[3:] if joint.shortname() in REVOLUTE else s[:3]
    return np.asarray(axis / np.linalg.norm(axis), dtype=float)


__all__ = ["ONE_DOF", "PRISMATIC", "REVOLUTE", "joint_axis"]
