"""Joint-space inertia M and gravity torques g of a chain of 1-DoF joints at S states at once, with and
without a payload fused to one joint's body (numba, compiled on first use and cached beside this file).

Pinocchio has no batched CRBA, and one ``crba`` call per state costs more in Python than in C++. For
joints that are revolute or prismatic (every joint a fixed-base URDF gives), the kernel runs the same
algorithm in the world frame, expressed at the world origin:

- forward kinematics: ``oM_i = oM_parent(i) * jointPlacement_i * X_J(q_i)``, X_J a rotation about the joint's
  unit axis a (Rodrigues) or a translation along it;
- the joint's motion in the world: ``S_i = [p_i x z_i; z_i]`` (revolute, axis z_i = R a through p_i) or
  ``[z_i; 0]`` (prismatic);
- each body as (m, h = m c, I_O): mass, first moment and rotational inertia about the world origin, summed
  from the leaves into composite bodies (Ic_i: body i and everything it carries);
- ``M_ij = S_i^T Ic_j S_j`` for i an ancestor of j (or j itself), with the spatial momentum
  ``Ic S = [m v + w x h; h x v + I_O w]`` of a motion ``S = [v; w]``; armature on the diagonal;
- ``g_i = S_i^T [m_c a0; h_c x a0]`` with a0 = -gravity (the torque that holds the composite at rest).

The payload (mass, COM and rotational inertia about the COM in its joint's frame) is added as one more
body on that joint: ``M_f = M + S^T Phi S`` and ``g_f = g + S^T Phi a0`` over the joints that carry it.
``tests/test_chain_inertia.py`` checks every output against ``pin.crba`` and
``pin.computeGeneralizedGravity`` (with the payload appended to the model), on the bundled arms and on a
model of unaligned, prismatic and continuous joints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numba import njit
from numpy.typing import NDArray

from mag.physics import joints

REVOLUTE, PRISMATIC = 0, 1
"""Joint kinds of :class:`ChainModel`."""
kernel: Any = njit(cache=True, error_model="numpy")
"""numba's compilation: the compiled code cached beside this file; IEEE results (inf, NaN), not exceptions."""


@dataclass(frozen=True)
class ChainModel:
    """A Pinocchio model of 1-DoF joints as arrays (n joints, joint i is velocity column i).

    Attributes:
        kind: (n,) :data:`REVOLUTE` or :data:`PRISMATIC`.
        axis: (n, 3) unit axis in the joint's frame.
        parent: (n,) index of the parent joint, -1 for the world.
        rotation, translation: (n, 3, 3), (n, 3) joint placements in the parent joint's frame [m].
        mass, com, inertia: (n,) [kg], (n, 3) [m] in the joint's frame, (n, 3, 3) [kg m^2] about the COM.
        armature: (n,) [kg m^2 or kg] added to M's diagonal.
        idx_q: (n,) the joint's first coordinate in q; unbounded: (n,) True where q holds (cos, sin).
        a0: (3,) minus the model's gravity [m/s^2].
    """

    kind: NDArray[np.int64]
    axis: NDArray[np.float64]
    parent: NDArray[np.int64]
    rotation: NDArray[np.float64]
    translation: NDArray[np.float64]
    mass: NDArray[np.float64]
    com: NDArray[np.float64]
    inertia: NDArray[np.float64]
    armature: NDArray[np.float64]
    idx_q: NDArray[np.int64]
    unbounded: NDArray[np.bool_]
    a0: NDArray[np.float64]

    @classmethod
    def of(cls, model: pin.Model) -> ChainModel | None:
        """The arrays of ``model``, or None when a joint is not a 1-DoF revolute or prismatic one."""
        n = model.njoints - 1
        if n < 1 or model.nv != n:
            return None
        chain = range(1, n + 1)
        if any(model.joints[j].shortname() not in joints.ONE_DOF or model.joints[j].idx_v != j - 1 for j in chain):
            return None
        kind = np.array([REVOLUTE if model.joints[j].shortname() in joints.REVOLUTE else PRISMATIC for j in chain],
                        np.int64)
        axis = np.array([joints.joint_axis(model, j) for j in chain]).reshape(n, 3)
        return cls(kind, axis, np.array([model.parents[j] - 1 for j in chain], np.int64),
                   np.array([model.jointPlacements[j].rotation for j in chain]),
                   np.array([model.jointPlacements[j].translation for j in chain]),
                   np.array([model.inertias[j].mass for j in chain]),
                   np.array([model.inertias[j].lever for j in chain]),
                   np.array([model.inertias[j].inertia for j in chain]),
                   np.asarray(model.armature, float).copy(),
                   np.array([model.joints[j].idx_q for j in chain], np.int64),
                   np.array([model.joints[j].nq == 2 for j in chain]),
                   -np.asarray(model.gravity.linear, float))


def chain_dynamics(chain: ChainModel, q: NDArray[np.float64], payload_joint: int, payload_mass: NDArray[np.float64],
                   payload_com: NDArray[np.float64], payload_inertia: NDArray[np.float64]
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """M (S, n, n) and g (S, n) [N m] at (S, nq) states ``q``, alone and with the payload of each state
    (``payload_mass`` (S,) [kg], ``payload_com`` (S, 3) [m] and ``payload_inertia`` (S, 3, 3) [kg m^2] about
    its COM, in the frame of the Pinocchio joint ``payload_joint``) fused to that joint's body."""
    S, n = len(q), len(chain.kind)
    M, g = np.empty((S, n, n)), np.empty((S, n))
    M_f, g_f = np.empty((S, n, n)), np.empty((S, n))
    _chain_dynamics(chain.kind, chain.axis, chain.parent, chain.rotation, chain.translation, chain.mass, chain.com,
                    chain.inertia, chain.armature, chain.a0, chain.idx_q, chain.unbounded,
                    np.ascontiguousarray(q, float), payload_joint - 1,
                    np.ascontiguousarray(payload_mass, float), np.ascontiguousarray(payload_com, float),
                    np.ascontiguousarray(payload_inertia, float), M, g, M_f, g_f)
    return M, g, M_f, g_f


@kernel
def _body(R: NDArray[np.float64], p: NDArray[np.float64], m: float, c: NDArray[np.float64],
          Ic: NDArray[np.float64], h: NDArray[np.float64], IO: NDArray[np.float64]) -> None:
    """Write into (h, IO) the first moment m c_w and the rotational inertia about the world origin of a body
    (mass m, COM c and inertia Ic about it in a frame placed at (R, p) in the world)."""
    c0 = p[0] + R[0, 0] * c[0] + R[0, 1] * c[1] + R[0, 2] * c[2]
    c1 = p[1] + R[1, 0] * c[0] + R[1, 1] * c[1] + R[1, 2] * c[2]
    c2 = p[2] + R[2, 0] * c[0] + R[2, 1] * c[1] + R[2, 2] * c[2]
    cw = (c0, c1, c2)
    h[0], h[1], h[2] = m * c0, m * c1, m * c2
    norm2 = c0 * c0 + c1 * c1 + c2 * c2
    for r in range(3):
        for s in range(3):
            total = 0.0
            for a in range(3):
                for b in range(3):
                    total += R[r, a] * Ic[a, b] * R[s, b]
            IO[r, s] = total + m * ((norm2 if r == s else 0.0) - cw[r] * cw[s])


@kernel
def _momentum(m: float, h: NDArray[np.float64], IO: NDArray[np.float64], v: NDArray[np.float64],
              w: NDArray[np.float64], F: NDArray[np.float64]) -> None:
    """Write into F (6,) the spatial momentum ``[m v + w x h; h x v + IO w]`` of the motion [v; w] of the
    spatial inertia (m, h, IO) at the world origin."""
    F[0] = m * v[0] + w[1] * h[2] - w[2] * h[1]
    F[1] = m * v[1] + w[2] * h[0] - w[0] * h[2]
    F[2] = m * v[2] + w[0] * h[1] - w[1] * h[0]
    F[3] = h[1] * v[2] - h[2] * v[1] + IO[0, 0] * w[0] + IO[0, 1] * w[1] + IO[0, 2] * w[2]
    F[4] = h[2] * v[0] - h[0] * v[2] + IO[1, 0] * w[0] + IO[1, 1] * w[1] + IO[1, 2] * w[2]
    F[5] = h[0] * v[1] - h[1] * v[0] + IO[2, 0] * w[0] + IO[2, 1] * w[1] + IO[2, 2] * w[2]


@kernel
def _power(v: NDArray[np.float64], w: NDArray[np.float64], i: int, F: NDArray[np.float64]) -> float:
    """``S_i^T F``: joint i's motion [v_i; w_i] against the spatial force or momentum F (6,)."""
    return (v[i, 0] * F[0] + v[i, 1] * F[1] + v[i, 2] * F[2]
            + w[i, 0] * F[3] + w[i, 1] * F[4] + w[i, 2] * F[5])


@kernel
def _placements(kind: NDArray[np.int64], axis: NDArray[np.float64], parent: NDArray[np.int64],
                rotation: NDArray[np.float64], translation: NDArray[np.float64], values: NDArray[np.float64],
                R: NDArray[np.float64], p: NDArray[np.float64], v: NDArray[np.float64],
                w: NDArray[np.float64], base: NDArray[np.float64], X: NDArray[np.float64]) -> None:
    """World placements (R, p) of the joints at one state's joint ``values`` (n, 2), and their motions
    (v, w) at the world origin, in place (``base`` and ``X``: the caller's 3 x 3 scratch arrays)."""
    for i in range(len(kind)):
        a, j = axis[i], parent[i]
        for r in range(3):  # base = R_parent rotation_i, p_i = p_parent + R_parent translation_i
            p[i, r] = translation[i, 0] * R[j, r, 0] + translation[i, 1] * R[j, r, 1] + translation[i, 2] * R[j, r, 2] \
                + p[j, r] if j >= 0 else translation[i, r]
            for s in range(3):
                base[r, s] = (R[j, r, 0] * rotation[i, 0, s] + R[j, r, 1] * rotation[i, 1, s]
                              + R[j, r, 2] * rotation[i, 2, s]) if j >= 0 else rotation[i, r, s]
        for r in range(3):
            w[i, r] = base[r, 0] * a[0] + base[r, 1] * a[1] + base[r, 2] * a[2]
        if kind[i] == 0:
            c, s_ = values[i, 0], values[i, 1]
            K = ((0.0, -a[2], a[1]), (a[2], 0.0, -a[0]), (-a[1], a[0], 0.0))
            for r in range(3):
                for s in range(3):
                    X[r, s] = (c if r == s else 0.0) + s_ * K[r][s] + (1.0 - c) * a[r] * a[s]
            for r in range(3):
                for s in range(3):
                    R[i, r, s] = base[r, 0] * X[0, s] + base[r, 1] * X[1, s] + base[r, 2] * X[2, s]
            z, o = w[i], p[i]
            v[i, 0] = o[1] * z[2] - o[2] * z[1]
            v[i, 1] = o[2] * z[0] - o[0] * z[2]
            v[i, 2] = o[0] * z[1] - o[1] * z[0]
        else:
            R[i] = base
            for r in range(3):
                p[i, r] += values[i, 0] * w[i, r]
                v[i, r] = w[i, r]
                w[i, r] = 0.0


F64 = NDArray[np.float64]
"""Float arrays of the kernel's signature."""


@kernel
def _chain_dynamics(kind: NDArray[np.int64], axis: F64, parent: NDArray[np.int64], rotation: F64, translation: F64,
                    mass: F64, com: F64, inertia: F64, armature: F64, a0: F64, idx_q: NDArray[np.int64],
                    unbounded: NDArray[np.bool_], q: F64, payload: int, pm: F64, pc: F64, pI: F64,
                    M: F64, g: F64, M_f: F64, g_f: F64) -> None:
    """The kernel of :func:`chain_dynamics` (``payload``: the payload's joint index in the chain, 0-based)."""
    S, n = q.shape[0], len(kind)
    values = np.empty((n, 2))
    R, p, v, w = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    m_c, h_c, I_c = np.empty(n), np.empty((n, 3)), np.empty((n, 3, 3))
    hp, Ip, rest = np.empty(3), np.empty((3, 3)), np.zeros(3)
    carries = np.zeros(n, np.bool_)
    j = payload
    while j >= 0:
        carries[j] = True
        j = parent[j]
    F, Fp, base, X = np.empty(6), np.empty(6), np.empty((3, 3)), np.empty((3, 3))
    for k in range(S):
        for i in range(n):  # (cos, sin) of a revolute joint's angle, (displacement, 0) of a prismatic one
            x = q[k, idx_q[i]]
            if unbounded[i]:
                values[i, 0], values[i, 1] = x, q[k, idx_q[i] + 1]
            elif kind[i] == 0:
                values[i, 0], values[i, 1] = math.cos(x), math.sin(x)
            else:
                values[i, 0], values[i, 1] = x, 0.0
        _placements(kind, axis, parent, rotation, translation, values, R, p, v, w, base, X)
        for i in range(n):
            m_c[i] = mass[i]
            _body(R[i], p[i], mass[i], com[i], inertia[i], h_c[i], I_c[i])
        for i in range(n - 1, -1, -1):  # parents come first: sum each composite into its parent's
            if parent[i] >= 0:
                m_c[parent[i]] += m_c[i]
                h_c[parent[i]] += h_c[i]
                I_c[parent[i]] += I_c[i]
        _body(R[payload], p[payload], pm[k], pc[k], pI[k], hp, Ip)
        M[k] = 0.0  # entries of unrelated joints (branches of a tree) stay zero
        M_f[k] = 0.0
        for j in range(n):
            _momentum(m_c[j], h_c[j], I_c[j], v[j], w[j], F)
            if carries[j]:
                _momentum(pm[k], hp, Ip, v[j], w[j], Fp)
            i = j
            while i >= 0:
                value = _power(v, w, i, F)
                M[k, i, j] = M[k, j, i] = value
                M_f[k, i, j] = M_f[k, j, i] = value + (_power(v, w, i, Fp) if carries[j] else 0.0)
                i = parent[i]
            M[k, j, j] += armature[j]
            M_f[k, j, j] += armature[j]
            _momentum(m_c[j], h_c[j], I_c[j], a0, rest, F)
            g[k, j] = g_f[k, j] = _power(v, w, j, F)
            if carries[j]:
                _momentum(pm[k], hp, Ip, a0, rest, Fp)
                g_f[k, j] += _power(v, w, j, Fp)


__all__ = ["PRISMATIC", "REVOLUTE", "ChainModel", "chain_dynamics"]
