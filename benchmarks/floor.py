"""The bare-Pinocchio floor the benchmarks compare against (imported by the bench_*.py scripts)."""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def bare_pinocchio_seconds(model: pin.Model, data: pin.Data, frame_id: int, q: np.ndarray, qd: np.ndarray,
                           qdd: np.ndarray, rows: list[int]) -> float:
    """Seconds for, at each of the M states: frame Jacobian, forward kinematics + frame classical
    acceleration, RNEA, in a plain Python loop; then one batched SVD of the task-row Jacobians."""
    zero = np.zeros(model.nv)
    t0 = time.perf_counter()
    jac = np.empty((len(q), 6, model.nv))
    for k in range(len(q)):
        jac[k] = pin.computeFrameJacobian(model, data, q[k], frame_id, LWA)
        pin.forwardKinematics(model, data, q[k], qd[k], zero)
        pin.getFrameClassicalAcceleration(model, data, frame_id, LWA)
        pin.rnea(model, data, q[k], qd[k], qdd[k])
    np.linalg.svd(jac[:, rows], compute_uv=False)
    return time.perf_counter() - t0
