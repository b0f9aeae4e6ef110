"""A rigorous reach test: tool poses that no configuration of a revolute arm attains, whatever its limits.

Along a chain of revolute joints ``1..n`` (``n``: the tool frame's joint) the origin ``o_k`` of each
joint frame is fixed in its parent body, so ``|o_k - o_(k-1)| = |t_k|`` (``t_k``: the joint's
placement offset) and ``|o_(n-1) - o_1| <= L = sum_(k=2..n-1) |t_k|``, with ``o_1`` fixed in the world.
A tool pose fixes joint n's frame, and with it the circle that ``o_(n-1)`` traces as joint n turns.
A pose whose circle stays farther than ``L`` from ``o_1`` is out of reach: the numerical IK then
skips its seeded starts, which could not converge (the result is the same, only sooner).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag.inputs.robot import Robot
from mag.physics.ik.axes import joint_axis

REACH_MARGIN = 1e-6
"""A pose counts as out of reach when its position gap exceeds this [m] (far above the IK tolerance)."""


def out_of_reach(robot: Robot, R: NDArray[np.float64], p: NDArray[np.float64]) -> NDArray[np.bool_]:
    """(C,) True where the tool pose ``(R[c], p[c])`` (world frame, [m]) is provably out of reach.

    All False when the tool's chain has a joint other than a revolute one, or fewer than two joints.
    """
    model = robot.model
    frame = model.frames[robot.ee_frame_id]
    chain = []
    j = frame.parentJoint
    while j > 0:
        chain.append(j)
        j = model.parents[j]
    chain.reverse()
    axes = [joint_axis(model.joints[j]) for j in chain]
    C = len(p)
    if len(chain) < 2 or any(a is None for a in axes):
        return np.zeros(C, dtype=bool)
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    o1 = data.oMi[chain[0]].translation
    L = sum(float(np.linalg.norm(model.jointPlacements[k].translation)) for k in chain[1:-1])
    a = axes[-1]
    assert a is not None
    X = model.jointPlacements[chain[-1]]
    u = -X.rotation.T @ X.translation  # o_(n-1) in joint n's frame at q_n = 0
    centre_n, radius = a * (a @ u), float(np.linalg.norm(u - a * (a @ u)))
    # joint n's frame: the tool pose times the inverse of the frame's placement in it
    Rf, pf = frame.placement.rotation, frame.placement.translation
    Rn = R @ Rf.T
    pn = p - Rn @ pf
    centre = pn + Rn @ centre_n
    axis = Rn @ a
    w = o1 - centre
    h = np.sum(w * axis, axis=1)
    rho = np.linalg.norm(w - h[:, None] * axis, axis=1)
    gap = np.hypot(h, rho - radius) - L
    return gap > REACH_MARGIN
