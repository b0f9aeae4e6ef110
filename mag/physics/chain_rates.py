"""Time derivatives of a serial chain's tool-frame Jacobian, from the Jacobian's own columns.

For a chain of 1-DoF joints (revolute or prismatic), column i of the world-aligned Jacobian at
the tool-frame origin p_e is ``J_i = [u_i; w_i]``: a revolute joint about the unit axis z_i through
p_i has ``u_i = z_i x (p_e - p_i)``, ``w_i = z_i``; a prismatic joint along t_i has ``u_i = t_i``,
``w_i = 0``. Moving joint j (an ancestor of i when j < i) changes column i by

    j <= i:  d u_i / d q_j = w_j x u_i,    d w_i / d q_j = w_j x w_i
    j >  i:  d u_i / d q_j = w_i x u_j,    d w_i / d q_j = 0

(joint j turns both p_e and the axis of i when it comes first; when it comes after i it only
moves p_e, by u_j). With the partial sums ``W_i = sum_{j<=i} qd_j w_j`` and
``V_i = sum_{j<=i} qd_j u_j`` (so ``V_n`` is the tool-frame velocity), the time derivative is

    d u_i / dt = W_i x u_i + w_i x (V_n - V_i),    d w_i / dt = W_i x w_i

and the classical acceleration bias ``Jdot qd`` (the tool-frame origin's acceleration at qdd = 0,
what ``forwardKinematics(q, qd, 0)`` then ``getFrameClassicalAcceleration`` give) is

    a_lin = sum_i (W_i x s_i - r_i x V_i) + W_n x V_n,    a_ang = sum_i W_i x r_i

with ``s_i = qd_i u_i``, ``r_i = qd_i w_i``. These are exact identities, not approximations:
``tests/test_chain_rates.py`` checks them against Pinocchio at random states. Joints that are
not ancestors of the tool frame have zero columns and drop out, and Pinocchio numbers joints
parents first, so column order is chain order.

Everything is stacked numpy over M states, which replaces one Pinocchio call per state with a
few array passes (docs/method.md#joint-rates).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag.physics.joints import ONE_DOF

ONE_DOF_JOINTS = ONE_DOF
"""Pinocchio joint kinds whose Jacobian column is ``[z x (p_e - p); z]`` or ``[t; 0]`` (:mod:`mag.physics.joints`:
every kind a fixed-base URDF gives; spherical, composite, mimic and helical joints are left to Pinocchio's loops)."""


def is_one_dof_chain(model: pin.Model) -> bool:
    """True when every joint of ``model`` is a revolute or prismatic 1-DoF joint (the identities hold)."""
    return all(model.joints[j].shortname() in ONE_DOF_JOINTS for j in range(1, model.njoints))


def _cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cross products of (3, ...) component stacks (component axis first)."""
    return np.stack((a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]))


def _cross_sum(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """``sum_i a_i x b_i`` of (3, n, M) stacks -> (3, M)."""
    out = np.empty((3, a.shape[2]))
    for c, (i, j) in enumerate(((1, 2), (2, 0), (0, 1))):
        out[c] = np.einsum("nm,nm->m", a[i], b[j]) - np.einsum("nm,nm->m", a[j], b[i])
    return out


def _partial_sums(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Inclusive partial sums over the joint axis of a (3, n, M) stack (a loop: n is small)."""
    out = x.copy()
    for i in range(1, x.shape[1]):
        out[:, i] += out[:, i - 1]
    return out


def _columns(J: NDArray[np.float64], qd: NDArray[np.float64]
             ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(u, w, s, r) as (3, n, M) stacks: the linear and angular columns, and both scaled by qd."""
    if J.ndim != 3 or J.shape[1] != 6 or qd.shape != (J.shape[0], J.shape[2]):
        raise ValueError(f"expected (M, 6, n) Jacobians and (M, n) rates, got {J.shape} and {qd.shape}")
    T = np.ascontiguousarray(J.transpose(1, 2, 0))  # (6, n, M)
    scaled = T * np.ascontiguousarray(qd.T)
    return T[:3], T[3:], scaled[:3], scaled[3:]


def chain_bias(J: NDArray[np.float64], qd: NDArray[np.float64]) -> NDArray[np.float64]:
    """(M, 6) classical bias ``Jdot qd`` [m/s^2, rad/s^2] of a 1-DoF-joint chain, world-aligned.

    Args:
        J: (M, 6, n) world-aligned tool-frame Jacobians (all six rows, Pinocchio's
            ``LOCAL_WORLD_ALIGNED``) at the M states.
        qd: (M, n) joint velocities [rad/s or m/s].
    """
    _, _, s, r = _columns(J, qd)
    W, V = _partial_sums(r), _partial_sums(s)
    out = np.empty((6, J.shape[0]))
    out[3:] = _cross_sum(W, r)
    out[:3] = _cross_sum(W, s) - _cross_sum(r, V) + _cross(W[:, -1], V[:, -1])
    return np.ascontiguousarray(out.T)


def chain_jacobian_rate(J: NDArray[np.float64], qd: NDArray[np.float64]) -> NDArray[np.float64]:
    """(M, 6, n) time derivative of the world-aligned tool-frame Jacobian of a 1-DoF-joint chain.

    Args:
        J: (M, 6, n) world-aligned tool-frame Jacobians (all six rows) at the M states.
        qd: (M, n) joint velocities [rad/s or m/s].
    """
    u, w, s, r = _columns(J, qd)
    W, V = _partial_sums(r), _partial_sums(s)
    out = np.empty((6,) + u.shape[1:])
    out[:3] = _cross(W, u) + _cross(w, V[:, -1:] - V)
    out[3:] = _cross(W, w)
    return np.ascontiguousarray(out.transpose(2, 0, 1))
