"""Stacked SE(3) pose errors: ``log6(M^-1 T)``, world-aligned, for many poses at once.

The lockstep IK needs, per problem and iteration, the error between the frame pose ``M = (R, p)``
and its target ``T = (R_t, p_t)``. Written per problem with ``pin.log6`` this costs five Python-level
calls; here it runs stacked in numpy, in the world-aligned form

    w = log3(R_t R^T),   d = p_t - p,   v = alpha d - w x d / 2 + beta (w . d) w,
    alpha = theta sin(theta) / (2 (1 - cos(theta))),   beta = (1 - alpha) / theta^2,

which is ``blkdiag(R, R) log6(M^-1 T)`` (``R log3(R^T R_t) = log3(R_t R^T)``; ``alpha``, ``beta``
depend on the angle alone). The angle is ``atan2(|a|, (tr - 1) / 2)`` with ``a`` the axial vector of
the antisymmetric part, accurate at small angles; rotations within 0.014 rad of pi take
Pinocchio's ``log3``. Agrees with ``pin.log6`` to rounding (tests/test_fast_ik.py).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag._arrays import cross_rows

NEAR_PI = -1.0 + 1e-4
"""Rotations whose ``cos(theta)`` is below this (theta > pi - 0.014 rad) use Pinocchio's ``log3``."""

SMALL_ANGLE = 1e-4
"""Below this angle [rad] ``alpha`` and ``beta`` are taken from their Taylor series."""


def log3_many(Re: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(w, theta)``: (M, 3) angle-axis vectors [rad] and (M,) angles in [0, pi] of (M, 3, 3) rotations."""
    a = np.empty((len(Re), 3))
    a[:, 0] = Re[:, 2, 1] - Re[:, 1, 2]
    a[:, 1] = Re[:, 0, 2] - Re[:, 2, 0]
    a[:, 2] = Re[:, 1, 0] - Re[:, 0, 1]
    a *= 0.5  # sin(theta) times the unit axis
    s = np.sqrt(np.einsum("ij,ij->i", a, a))
    cos = 0.5 * (Re[:, 0, 0] + Re[:, 1, 1] + Re[:, 2, 2] - 1.0)
    theta = np.arctan2(s, cos)
    w = a * np.divide(theta, s, out=np.ones_like(s), where=s > 0)[:, None]
    for i in np.flatnonzero(cos < NEAR_PI).tolist():
        w[i] = pin.log3(np.ascontiguousarray(Re[i]))
        theta[i] = np.linalg.norm(w[i])
    return w, theta


def exp3_many(w: NDArray[np.float64]) -> NDArray[np.float64]:
    """(M, 3, 3) rotations ``exp([w]x)`` of (M, 3) angle-axis vectors [rad] (Rodrigues; Taylor terms below
    :data:`SMALL_ANGLE`)."""
    theta = np.sqrt(np.einsum("ij,ij->i", w, w))
    small = theta < SMALL_ANGLE
    t2 = theta * theta
    with np.errstate(invalid="ignore", divide="ignore"):
        a = np.where(small, 1.0 - t2 / 6.0, np.sin(theta) / theta)
        b = np.where(small, 0.5 - t2 / 24.0, (1.0 - np.cos(theta)) / t2)
    K = np.zeros((len(w), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = w[:, 2], -w[:, 1], w[:, 0]
    return np.eye(3) + a[:, None, None] * K + b[:, None, None] * (K @ K)


def poses_between(R0: NDArray[np.float64], p0: NDArray[np.float64], R1: NDArray[np.float64], p1: NDArray[np.float64],
                  fractions: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The poses ``fractions`` (F,) of the way from M poses (``R0`` (M, 3, 3), ``p0`` (M, 3)) to M others: the
    position along the segment, the orientation along the geodesic ``R0 exp(f log(R0^T R1))``; (M, F, 3, 3)
    rotations and (M, F, 3) positions [m], the end poses themselves at a fraction of 1."""
    M, F = len(R0), len(fractions)
    w = log3_many(np.swapaxes(R0, 1, 2) @ R1)[0]  # body frame
    R = R0[:, None] @ exp3_many((fractions[None, :, None] * w[:, None, :]).reshape(-1, 3)).reshape(M, F, 3, 3)
    p = p0[:, None] + fractions[None, :, None] * (p1 - p0)[:, None]
    at_end = fractions == 1.0
    R[:, at_end], p[:, at_end] = R1[:, None], p1[:, None]
    return R, p


def log6_world(H: NDArray[np.float64], Rt: NDArray[np.float64], pt: NDArray[np.float64]) -> NDArray[np.float64]:
    """(M, 6) errors ``blkdiag(R, R) log6(M^-1 T)`` (linear [m], then angular [rad], world-aligned).

    Args:
        H: (M, 4, 4) frame poses ``M`` (homogeneous, world frame).
        Rt: (M, 3, 3) target rotations.
        pt: (M, 3) target positions [m].
    """
    w, theta = log3_many(Rt @ np.swapaxes(H[:, :3, :3], 1, 2))
    t2 = theta * theta
    half = np.sin(0.5 * theta)
    small = theta < SMALL_ANGLE
    with np.errstate(invalid="ignore", divide="ignore"):
        alpha = np.where(small, 1.0 - t2 / 12.0 - t2 * t2 / 720.0, theta * np.sin(theta) / (4.0 * half * half))
        beta = np.where(small, 1.0 / 12.0 + t2 / 720.0, (1.0 - alpha) / t2)
    d = pt - H[:, :3, 3]
    out = np.empty((len(H), 6))
    out[:, :3] = alpha[:, None] * d - 0.5 * cross_rows(w, d) + (beta * np.einsum("ij,ij->i", w, d))[:, None] * w
    out[:, 3:] = w
    return out
