"""Where the arm is now: the planner's current joint state and each branch's distance from it.

A planner asks for a grasp from a current configuration ``q_start``. Each (candidate, branch)
pair starts the task at ``q[0]``; its start distance is the Euclidean norm over the joints of the
joint differences, wrapped to (-pi, pi] for revolute and continuous joints [rad] and plain for
prismatic ones [m] (docs/method.md#start-state).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag.exceptions import UsageError
from mag.inputs.robot import Robot

START_LIMIT_SLACK = 1e-3
"""How far [rad or m] a joint of ``q_start`` may lie outside its position limits (sensor noise)."""


def _revolute(model: pin.Model) -> NDArray[np.bool_]:
    """(nv,) True for the velocity coordinates of revolute (bounded or continuous) joints."""
    out = np.zeros(model.nv, dtype=bool)
    for j in range(1, model.njoints):
        kind = model.joints[j].shortname()
        if kind.startswith("JointModelR") and model.nvs[j] == 1:
            out[model.idx_vs[j]] = True
    return out


UNIT_SLACK = 1e-3
"""How far from 1 the norm of a continuous joint's (cos, sin) in a (nq,) ``q_start`` may be (values written
rounded, such as (0.7071, 0.7071)); such a pair is normalised."""


def check_q_start(robot: Robot, q_start: Any, field: str = "q_start") -> NDArray[np.float64]:
    """``q_start`` as the arm's (nq,) configuration: given as (nq,) Pinocchio coordinates or as (nv,) joint
    values [rad, m] (the same unless the arm has continuous joints, whose angle becomes (cos, sin)).

    Raises:
        UsageError: wrong length, a non-finite value, or a joint outside its limits (by more than
            :data:`START_LIMIT_SLACK`; degrees given for radians end here).
    """
    model = robot.model
    try:
        q = np.array(q_start, dtype=float).reshape(-1)  # a copy: normalised below, the caller's left alone
    except (TypeError, ValueError):
        raise UsageError(f"got {str(q_start)[:60]!r}; expected {model.nv} joint values [rad, m] in the order "
                         f"{', '.join(robot.joint_names)}", field=field) from None
    if not np.all(np.isfinite(q)):
        raise UsageError("non-finite value; expected finite joint values [rad, m]", field=field)
    if q.size == model.nv and model.nq != model.nv:
        q = _from_angles(model, q)
    elif q.size != model.nq:
        raise UsageError(f"{q.size} values; expected {model.nv} joint values [rad, m] in the order "
                         f"{', '.join(robot.joint_names)}", field=field)
    for j in range(1, model.njoints):
        if model.nqs[j] == 2 and model.nvs[j] == 1:  # a continuous joint's (cos, sin): a point of the unit circle
            c, s = q[model.idx_qs[j]], q[model.idx_qs[j] + 1]
            if abs(math.hypot(c, s) - 1.0) > UNIT_SLACK:
                raise UsageError(f"joint {model.names[j]} (continuous) given as (cos, sin) = ({c:.6g}, {s:.6g}); "
                                 f"expected a unit pair, or {model.nv} joint values [rad, m] in the order "
                                 f"{', '.join(robot.joint_names)}", field=field)
            q[model.idx_qs[j]:model.idx_qs[j] + 2] /= math.hypot(c, s)
        if model.nqs[j] != 1:
            continue
        i = model.idx_qs[j]
        lo, hi = model.lowerPositionLimit[i], model.upperPositionLimit[i]
        if q[i] < lo - START_LIMIT_SLACK or q[i] > hi + START_LIMIT_SLACK:
            raise UsageError(f"joint {model.names[j]} = {q[i]:.6g} outside its limits [{lo:.6g}, {hi:.6g}]; "
                             "expected the current joint state in rad (revolute) or m (prismatic)", field=field)
    return q


def _from_angles(model: pin.Model, values: NDArray[np.float64]) -> NDArray[np.float64]:
    """(nq,) configuration of (nv,) joint values: a continuous joint's angle becomes (cos, sin)."""
    q = pin.neutral(model)
    for j in range(1, model.njoints):
        iq, iv = model.idx_qs[j], model.idx_vs[j]
        if model.nqs[j] == 2 and model.nvs[j] == 1:
            q[iq], q[iq + 1] = math.cos(values[iv]), math.sin(values[iv])
        else:
            q[iq:iq + model.nqs[j]] = values[iv:iv + model.nvs[j]]
    return q


def start_distances(robot: Robot, q_start: NDArray[np.float64], q0: NDArray[np.float64]) -> NDArray[np.float64]:
    """(N,) distance of each (N, nq) start configuration from ``q_start`` (module docstring); NaN where
    ``q0`` has a NaN (a pair without a path)."""
    model = robot.model
    q0 = np.asarray(q0, dtype=float).reshape(-1, model.nq)
    out = np.full(len(q0), np.nan)
    wrap = _revolute(model)
    for i, qi in enumerate(q0):
        if not np.all(np.isfinite(qi)):
            continue
        d = np.asarray(pin.difference(model, q_start, qi))
        d[wrap] = np.mod(d[wrap] + np.pi, 2 * np.pi) - np.pi
        out[i] = float(np.linalg.norm(d))
    return out


__all__ = ["START_LIMIT_SLACK", "UNIT_SLACK", "check_q_start", "start_distances"]
