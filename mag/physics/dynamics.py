"""Inverse dynamics with the grasped object fused to the last link, over many states
(docs/method.md#actuator-power-p).

The payload is written into a copy of the arm's model (never the caller's), once per grasp, and
the states of that grasp go through one batched RNEA call.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag.inputs.candidates import Candidate
from mag.inputs.robot import Robot, set_payload
from mag.openmp import threads_kept


@dataclass(frozen=True)
class BatchedRNEA:
    """RNEA over many states of one model, the payload written into :attr:`carrier`'s model.

    Pinocchio's batched RNEA (``rneaInParallel`` on one thread, a one-model ``ModelPool``: the same
    arithmetic as ``pin.rnea``, bit for bit, without a Python call per state) where the Pinocchio build
    has it (OpenMP builds, as on PyPI); a loop of ``pin.rnea`` otherwise.
    """

    carrier: Robot
    pool: Any = None

    def __call__(self, q: NDArray[np.float64], v: NDArray[np.float64], a: NDArray[np.float64]) -> NDArray[np.float64]:
        """(nv, M) torques [N m] at (M, nq) q, (M, nv) v and a."""
        if self.pool is not None:
            with threads_kept():  # rneaInParallel leaves this thread's OpenMP default at its thread count
                return np.asarray(pin.rneaInParallel(1, self.pool, q.T, v.T, a.T))
        model, data = self.carrier.model, self.carrier.data
        return np.array([pin.rnea(model, data, q[k], v[k], a[k]) for k in range(len(q))]).reshape(len(q), -1).T


def batched_rnea(arm: Robot, gravity: NDArray[np.float64] | None = None, batched: bool | None = None) -> BatchedRNEA:
    """A :class:`BatchedRNEA` on a copy of ``arm``'s model, under ``gravity`` ((3,) world [m/s^2]; None keeps
    the model's). ``batched``: force or refuse Pinocchio's batch; None takes it where it exists."""
    if batched is None:
        batched = hasattr(pin, "rneaInParallel") and hasattr(pin, "ModelPool")
    pool = pin.ModelPool(arm.model, 1) if batched else None  # the pool holds its own copy
    model = pin.Model(arm.model) if pool is None else pool.getModel(0)
    if gravity is not None:
        model.gravity.linear = np.asarray(gravity, dtype=float)
    return BatchedRNEA(dataclasses.replace(arm, model=model, data=model.createData()), pool)


def held_in_tool(grasp: Candidate, inertia: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The held object's COM [m] and its ``inertia`` about the COM [kg m^2] (object axes) in the tool frame of
    ``grasp``: ``-R_g^T r_p`` and ``R_g^T I R_g``."""
    RgT = grasp.R_g.T
    return -RgT @ grasp.r_p, RgT @ inertia @ grasp.R_g


def payload_torques(rnea: BatchedRNEA, mass: float, inertia: NDArray[np.float64], grasps: Sequence[Candidate],
                    owner: NDArray[np.int64], q: NDArray[np.float64], v: NDArray[np.float64],
                    a: NDArray[np.float64], share: float = 1.0) -> NDArray[np.float64]:
    """(M, nv) joint torques [N m] at M states, state k carrying ``share`` of the object (``mass`` [kg],
    ``inertia`` about its COM [kg m^2]) grasped by ``grasps[owner[k]]``: one batched RNEA per grasp, the
    payload written into ``rnea``'s own model (made once per work unit by :func:`batched_rnea`).

    Args:
        q, v, a: (M, nq), (M, nv), (M, nv) states.
    """
    out = np.empty((len(owner), rnea.carrier.nv))
    if not len(owner):
        return out
    in_order = bool(np.all(owner[1:] >= owner[:-1]))  # states grouped by grasp already: slices, no copies
    order = None if in_order else np.argsort(owner, kind="stable")
    grouped = owner if order is None else owner[order]
    bounds = np.flatnonzero(np.r_[True, grouped[1:] != grouped[:-1], True])
    for begin, end in zip(bounds[:-1], bounds[1:], strict=True):
        com, inertia_in_ee = held_in_tool(grasps[int(grouped[begin])], inertia)
        set_payload(rnea.carrier, share * mass, com, share * inertia_in_ee)
        rows = slice(int(begin), int(end)) if order is None else order[begin:end]
        out[rows] = rnea(q[rows], v[rows], a[rows]).T
    return out


__all__ = ["BatchedRNEA", "batched_rnea", "held_in_tool", "payload_torques"]
