"""Stacked SE(3) pose errors: Pinocchio's ``log6`` of ``M^-1 T``, world-aligned, for many poses at once.

The lockstep IK needs, per problem and iteration, the error between the frame pose ``M = (R, p)``
and its target ``T = (R_t, p_t)``. Written per problem with ``pin.log6`` this costs five Python-level
calls; here the same formulas as Pinocchio's ``log3``/``log6`` (pinocchio/src/spatial/log.hxx,
Taylor thresholds included) run stacked in numpy, in the world-aligned form

    w = log3(R_t R^T),   d = p_t - p,   v = alpha d - w x d / 2 + beta (w . d) w,

which is ``blkdiag(R, R) log6(M^-1 T)``: ``R log3(R^T R_t) = log3(R_t R^T)`` and ``alpha``, ``beta``
depend on the angle alone. Rotations within ~3.5e-3 rad of pi take Pinocchio's own ``log3``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

_EPS = float(np.finfo(float).eps)
_PREC2 = _EPS ** (1.0 / 3.0)
"""Pinocchio's ``TaylorSeriesExpansion<double>::precision<2>()``."""


def _cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Row-wise cross products of (M, 3) stacks (``np.cross`` without its per-call overhead)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _unskew(A: NDArray[np.float64]) -> NDArray[np.float64]:
    """(M, 3) vectors of the antisymmetric parts of (M, 3, 3) matrices (Pinocchio's ``unSkew``)."""
    out = np.empty((len(A), 3))
    out[:, 0] = A[:, 2, 1] - A[:, 1, 2]
    out[:, 1] = A[:, 0, 2] - A[:, 2, 0]
    out[:, 2] = A[:, 1, 0] - A[:, 0, 1]
    return 0.5 * out


def _trace(A: NDArray[np.float64]) -> NDArray[np.float64]:
    return A[:, 0, 0] + A[:, 1, 1] + A[:, 2, 2]


def _renormalised(R: NDArray[np.float64]) -> NDArray[np.float64]:
    """Pinocchio's ``renormalize_rotation_matrix`` over a stack."""
    c0 = R[:, :, 0] / np.sqrt(np.einsum("ij,ij->i", R[:, :, 0], R[:, :, 0]))[:, None]
    c1 = R[:, :, 1] / np.sqrt(np.einsum("ij,ij->i", R[:, :, 1], R[:, :, 1]))[:, None]
    c2 = _cross(c0, c1)
    out = np.empty_like(R)
    out[:, :, 0] = _cross(c1, c2)
    out[:, :, 1] = c1
    out[:, :, 2] = c2
    return out


def log3_many(Re: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(w, theta)``: (M, 3) angle-axis vectors [rad] and (M,) angles of (M, 3, 3) rotations."""
    Rn = _renormalised(Re)
    tr = _trace(Rn)
    cos = 0.5 * (tr - 1.0)
    expansion = np.sqrt(2.0 * (1.0 - cos) + _EPS * _EPS)
    with np.errstate(invalid="ignore"):
        theta = np.where(tr <= 3.0 - _PREC2,
                         np.where(tr >= -1.0 + _PREC2, np.arccos(np.clip(cos, -1.0, 1.0)), np.pi - expansion),
                         expansion)
    a = _unskew(Rn)
    n2 = np.einsum("ij,ij->i", a, a)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(theta >= _PREC2, theta / np.sin(theta), 1.0 + n2 / 6.0 + n2 * n2 * 3.0 / 40.0)
    w = t[:, None] * a
    for i in np.flatnonzero(cos < -1.0 + _PREC2).tolist():
        w[i] = pin.log3(np.ascontiguousarray(Re[i]))
        theta[i] = np.linalg.norm(w[i])
    return w, theta


def log6_world(H: NDArray[np.float64], Rt: NDArray[np.float64], pt: NDArray[np.float64]) -> NDArray[np.float64]:
    """(M, 6) errors ``blkdiag(R, R) log6(M^-1 T)`` (linear [m], then angular [rad], world-aligned).

    Args:
        H: (M, 4, 4) frame poses ``M`` (homogeneous, world frame).
        Rt: (M, 3, 3) target rotations.
        pt: (M, 3) target positions [m].
    """
    R = H[:, :3, :3]
    Re = Rt @ np.swapaxes(R, 1, 2)
    w, theta = log3_many(Re)
    a = _unskew(Re)
    t2 = np.einsum("ij,ij->i", a, a)
    tr = _trace(Re)
    st, ct = np.sin(theta), np.cos(theta)
    small = tr >= 3.0 - _PREC2
    with np.errstate(invalid="ignore", divide="ignore"):
        alpha = np.where(small, 1.0 - t2 / 12.0 - t2 * t2 / 720.0, theta * st / (2.0 * (1.0 - ct)))
        beta = np.where(small, 1.0 / 12.0 + t2 / 720.0, 1.0 / (theta * theta) - st / (2.0 * theta * (1.0 - ct)))
    d = pt - H[:, :3, 3]
    out = np.empty((len(H), 6))
    out[:, :3] = alpha[:, None] * d - 0.5 * _cross(w, d) + (beta * np.einsum("ij,ij->i", w, d))[:, None] * w
    out[:, 3:] = w
    return out
