"""How far any point of an arm's geometry can move between two samples: a true bound, in closed form.

Between two samples ``k`` and ``k+1`` (times ``t_k``, ``t_k+1``, ``dt = t_k+1 - t_k``) the joint path is the
cubic Hermite through ``(q_k, qd_k)`` and ``(q_k+1, qd_k+1)``, written in the tangent coordinates ``x`` of
``q_k`` (``q(s) = integrate(q_k, x(s))``, ``s = (t - t_k) / dt`` in [0, 1]):

    x(s) = h10(s) dt qd_k + h01(s) dx + h11(s) dt qd_k+1,   dx = difference(q_k, q_k+1),

with ``h10 = s^3 - 2 s^2 + s``, ``h01 = -2 s^3 + 3 s^2``, ``h11 = s^3 - s^2`` (``x(0) = 0``). Over ``[s0, s1]``
joint ``i`` changes by at most ``range_i = max x_i - min x_i``, from its values at ``s0``, ``s1`` and at the
roots of the quadratic ``x_i'(s)`` inside (:func:`hermite_range`).

A point ``p`` carried by joint ``j`` moves, while ``q`` goes in a straight line (tangent coordinates) from
``q(s0)`` to ``q(s)``, at most ``sum_i w_i |x_i(s) - x_i(s0)|``: revolute joint ``i`` (a support of ``j``) turns
``p`` about its axis at the distance ``|P_i (p - o_i)|`` (``P_i`` the projection across the axis, ``o_i`` the
joint's origin, on its axis), and ``p - o_i = t_c + (the rest of the chain to p)`` with ``t_c`` the placement of
the next joint ``c`` towards ``j`` in joint ``i``'s frame, so that

    |P_i (p - o_i)| <= |P_i t_c| + sum_{m after c, up to j} |t_m| + sum_{prismatic m in (i, j]} max |q_m|
                       + |centre| + radius

for every configuration (``centre`` and ``radius``: the geometry's bounding sphere in joint ``j``'s frame; on
joint ``i`` itself, ``|P_i centre| + radius``); a prismatic joint moves ``p`` by exactly ``|dq_i|`` (unit
axis). The displacement only depends on the two configurations, so it is bounded along the straight line
whatever the Hermite does in between; hence ``|p(s) - p(s0)| <= sum_i w_i range_i`` on the whole interval.

Two geometries ``a`` and ``b`` move relative to each other only by the joints below their deepest common
support ``c`` (joints at and above ``c`` move both rigidly, which keeps their distance): the pair's bound is
``sum_{i below c} (w_i(a) + w_i(b)) range_i`` (obstacles, on the world, do not move). Their distance at any
``s`` of the interval is at least their distance at an end minus that bound. Lengths in [m], angles in [rad].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag.exceptions import ModelError
from mag.physics.joints import PRISMATIC, REVOLUTE, joint_axis


@dataclass(frozen=True)
class ChainMotion:
    """The joints of an arm as the bound needs them (index 0: the world).

    Attributes:
        parents: (nj,) parent joint of each joint.
        revolute: (nj,) True for a revolute joint, False for prismatic (and the world).
        axis: (nj, 3) unit axis in the joint's own frame.
        placement: (nj, 4, 4) joint placement in its parent's frame.
        idx_q: (nj,) first configuration index; idx_v: (nj,) velocity index (1 DoF each).
        continuous: (nj,) True when the joint is stored as (cos, sin) (``nq = 2``).
        below: (nj, nj) True where joint i is a support of joint j, i != 0 (``i`` on the chain to ``j``).
        reach: (nj, nj) ``|P_i t_c| + sum |t_m|`` from joint i to joint j (i a strict support of j), [m].
        prismatic_between: (nj, nj, nj) True where prismatic m is in (i, j] on the chain.
    """

    parents: NDArray[np.int64]
    revolute: NDArray[np.bool_]
    axis: NDArray[np.float64]
    placement: NDArray[np.float64]
    idx_q: NDArray[np.int64]
    idx_v: NDArray[np.int64]
    continuous: NDArray[np.bool_]
    below: NDArray[np.bool_]
    reach: NDArray[np.float64]
    prismatic_between: NDArray[np.bool_]

    @property
    def njoints(self) -> int:
        """Number of joints, the world included."""
        return len(self.parents)


def chain_motion(model: pin.Model) -> ChainMotion:
    """The chain of ``model`` for the bound.

    Raises:
        ModelError: a joint is neither revolute nor prismatic (a free-flyer, spherical, planar ... joint:
            the bound does not cover it).
    """
    nj = model.njoints
    revolute, axis = np.zeros(nj, dtype=bool), np.zeros((nj, 3))
    for j in range(1, nj):
        kind = model.joints[j].shortname()
        if kind not in REVOLUTE | PRISMATIC:
            raise ModelError(f"joint {model.names[j]} is a {kind}; expected revolute or prismatic joints "
                             "(the between-samples bound covers only those)", field="joint")
        revolute[j] = kind in REVOLUTE
        axis[j] = joint_axis(model, j)
    placement = np.array([M.homogeneous for M in model.jointPlacements])
    parents = np.array(model.parents, dtype=np.int64)
    below = np.zeros((nj, nj), dtype=bool)
    for j in range(1, nj):
        below[[int(i) for i in model.supports[j] if i != 0], j] = True
    reach, between = _reaches(parents, revolute, axis, placement, below)
    return ChainMotion(parents=parents, revolute=revolute, axis=axis, placement=placement,
                       idx_q=np.array(model.idx_qs, dtype=np.int64), idx_v=np.array(model.idx_vs, dtype=np.int64),
                       continuous=np.array(model.nqs, dtype=np.int64) == 2, below=below, reach=reach,
                       prismatic_between=between)


def _reaches(parents: NDArray[np.int64], revolute: NDArray[np.bool_], axis: NDArray[np.float64],
             placement: NDArray[np.float64], below: NDArray[np.bool_]
             ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """``reach[i, j]`` and ``prismatic_between[i, j, m]`` of :class:`ChainMotion` (module docstring)."""
    nj = len(parents)
    reach, between = np.zeros((nj, nj)), np.zeros((nj, nj, nj), dtype=bool)
    length = np.linalg.norm(placement[:, :3, 3], axis=1)
    for j in range(1, nj):
        chain = [m for m in range(1, nj) if below[m, j]]  # root to j
        for n, i in enumerate(chain[:-1]):
            c, rest = chain[n + 1], chain[n + 2:]
            t_c = placement[c, :3, 3]
            across = t_c - (t_c @ axis[i]) * axis[i] if revolute[i] else t_c
            reach[i, j] = float(np.linalg.norm(across)) + float(length[rest].sum())
            between[i, j, [m for m in chain[n + 1:] if not revolute[m]]] = True
    return reach, between


def geometry_weights(chain: ChainMotion, joint: NDArray[np.int64], centre: NDArray[np.float64],
                     radius: NDArray[np.float64], extent: NDArray[np.float64]) -> NDArray[np.float64]:
    """(nj, G) ``w_i`` of each geometry [m per rad, or 1 for prismatic joints] (module docstring).

    Args:
        chain: The arm's chain.
        joint: (G,) joint carrying each geometry (0: the world, weight 0).
        centre: (G, 3) bounding-sphere centre in that joint's frame [m].
        radius: (G,) bounding-sphere radius [m].
        extent: (nj,) largest ``|q|`` of each prismatic joint over the path [m] (0 for the others).
    """
    on = chain.below[:, joint]  # (nj, G): joint i supports geometry g
    reach = chain.reach[:, joint] + np.einsum("ijm,m->ij", chain.prismatic_between[:, joint], extent)
    own = joint[None, :] == np.arange(chain.njoints)[:, None]
    along = centre @ chain.axis.T  # (G, nj): centre along joint i's axis (only used where i carries g)
    across = np.sqrt(np.maximum(np.sum(centre**2, axis=1)[None, :] - along.T**2, 0.0))
    arm = np.where(own, across, reach + np.linalg.norm(centre, axis=1)[None, :]) + radius[None, :]
    weight = np.where(chain.revolute[:, None], arm, 1.0)
    return np.where(on, weight, 0.0)


def pair_weights(chain: ChainMotion, weights: NDArray[np.float64], joint: NDArray[np.int64],
                 pairs: NDArray[np.int64]) -> NDArray[np.float64]:
    """(P, nv) per pair (a, b) the weights ``w_i(a) + w_i(b)`` of the joints below their deepest common support,
    in velocity order: the pair's bound over an interval is ``pair_weights @ range``."""
    a, b = joint[pairs[:, 0]], joint[pairs[:, 1]]
    common = chain.below[:, a] & chain.below[:, b]  # (nj, P)
    w = (weights[:, pairs[:, 0]] + weights[:, pairs[:, 1]]) * ~common
    return np.ascontiguousarray(by_velocity(chain, w).T)


def by_velocity(chain: ChainMotion, per_joint: NDArray[np.float64]) -> NDArray[np.float64]:
    """(nv, ...) weights by joint (nj, ...; row 0 the world's, left out) in velocity order (1 DoF per joint)."""
    nv = int(chain.idx_v[1:].max()) + 1 if chain.njoints > 1 else 0
    out = np.zeros((nv,) + per_joint.shape[1:])
    out[chain.idx_v[1:]] = per_joint[1:]
    return out


def hermite_coefficients(dx: NDArray[np.float64], m0: NDArray[np.float64], m1: NDArray[np.float64]
                         ) -> NDArray[np.float64]:
    """(4, ...) coefficients ``(a, b, c, d)`` of ``x(s) = a + b s + c s^2 + d s^3``, the cubic Hermite with
    ``x(0) = 0``, ``x(1) = dx``, ``x'(0) = m0``, ``x'(1) = m1`` (``m = dt qd``)."""
    return np.stack([np.zeros_like(dx), m0, 3 * dx - 2 * m0 - m1, m0 + m1 - 2 * dx])


def hermite_at(coef: NDArray[np.float64], s: float | NDArray[np.float64]) -> NDArray[np.float64]:
    """``x(s)`` of :func:`hermite_coefficients`."""
    a, b, c, d = coef
    return a + s * (b + s * (c + s * d))


def hermite_range(coef: NDArray[np.float64], s0: float | NDArray[np.float64], s1: float | NDArray[np.float64]
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Least and largest ``x(s)`` over ``[s0, s1]``, in closed form: the values at the ends and at the roots
    of ``x'(s) = b + 2 c s + 3 d s^2`` inside."""
    return hermite_span(coef, *hermite_roots(coef), s0, s1)


def hermite_roots(coef: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(2, ...) the real roots of ``x'(s) = b + 2 c s + 3 d s^2`` (NaN where there is none) and ``x`` at them:
    the same whatever the span (:func:`hermite_span`)."""
    _, b, c, d = coef
    A, B, C = 3 * d, 2 * c, b
    disc = B * B - 4 * A * C
    root_disc = np.sqrt(np.maximum(disc, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        big = np.abs(A) > 1e-12 * (np.abs(B) + np.abs(C) + 1e-300)
        q = -0.5 * (B + np.copysign(root_disc, B))  # stable roots q / A and C / q
        roots = np.stack([np.where(big, q / A, -C / B), np.where(big, C / q, np.nan)])
        roots = np.where(np.isfinite(roots) & (disc >= 0), roots, np.nan)
        return roots, hermite_at(coef, roots)


def hermite_span(coef: NDArray[np.float64], roots: NDArray[np.float64], at_roots: NDArray[np.float64],
                 s0: float | NDArray[np.float64], s1: float | NDArray[np.float64]
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:func:`hermite_range` from the roots of ``x'`` and the values there (:func:`hermite_roots`)."""
    x0, x1 = hermite_at(coef, s0), hermite_at(coef, s1)
    with np.errstate(invalid="ignore"):
        inside = (roots > s0) & (roots < s1)  # NaN: no root
    mid = np.where(inside, at_roots, x0)
    return (np.minimum(np.minimum(x0, x1), np.minimum(mid[0], mid[1])),
            np.maximum(np.maximum(x0, x1), np.maximum(mid[0], mid[1])))


def interval_hermites(model: pin.Model, q: NDArray[np.float64], qd: NDArray[np.float64], t: NDArray[np.float64]
                      ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The Hermite of every interval of (..., K, nq) paths with (..., K, nv) rates at the (K,) times ``t`` [s],
    in the tangent coordinates of each interval's first sample (``pin.difference`` where q and v differ in size):
    its coefficients (4, ..., K-1, nv), the roots of its derivative and the values there (2, ..., K-1, nv)."""
    K = len(t)
    dt = np.diff(t)[:, None]
    if model.nq != model.nv:
        paths = q.reshape(-1, K, model.nq)
        dx = np.array([[pin.difference(model, qn[k], qn[k + 1]) for k in range(K - 1)] for qn in paths])
        dx = dx.reshape(q.shape[:-2] + (K - 1, model.nv))
    else:
        dx = np.diff(q, axis=-2)
    coef = hermite_coefficients(dx, dt * qd[..., :-1, :], dt * qd[..., 1:, :])
    roots, at_roots = hermite_roots(coef)
    return coef, roots, at_roots


def hermite_config(model: pin.Model, q0: NDArray[np.float64], coef: NDArray[np.float64], s: float
                   ) -> NDArray[np.float64]:
    """The configuration at ``s`` in [0, 1] of an interval of :func:`interval_hermites` (``coef`` (4, nv), its
    coefficients) from its first sample ``q0`` (nq,): ``pin.integrate`` where q and v differ in size."""
    x = hermite_at(coef, s)
    if model.nq != model.nv:
        return np.asarray(pin.integrate(model, q0, x), dtype=float)
    return np.asarray(q0 + x, dtype=float)


def prismatic_extent(chain: ChainMotion, q: NDArray[np.float64], lo: NDArray[np.float64],
                     hi: NDArray[np.float64]) -> NDArray[np.float64]:
    """(nj,) the largest ``|q|`` [m] of each prismatic joint over a (K, nq) path whose intervals' Hermite spans
    ``lo``, ``hi`` (K-1, nv) in tangent coordinates (0 for the other joints): :func:`geometry_weights`' extent."""
    extent = np.zeros(chain.njoints)
    for j in (np.flatnonzero(~chain.revolute[1:]) + 1).tolist():
        v, i = chain.idx_v[j], chain.idx_q[j]
        extent[j] = float(np.max(np.abs(np.concatenate([q[:-1, i] + lo[:, v], q[:-1, i] + hi[:, v]]))))
    return extent


def joint_placements(chain: ChainMotion, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """(K, nj, 4, 4) placement of every joint in the world at each of the (K, nq) configurations (the same as
    ``pin.forwardKinematics``' ``oMi``, batched). A revolute joint's motion ``exp(theta S)`` is ``I + sin(theta) S +
    (1 - cos(theta)) S^2`` (Rodrigues), so each joint's placement is three products of the (K, 4, 4) placements
    before it with one fixed 4 x 4 matrix each (one matrix product over all K), summed with the sine and cosine
    weights; a prismatic joint adds its axis times q to the translation."""
    K, nj = len(q), chain.njoints
    out = np.empty((K, nj, 4, 4))
    out[:, 0] = np.eye(4)
    for j in range(1, nj):
        i = chain.idx_q[j]
        value = np.arctan2(q[:, i + 1], q[:, i]) if chain.continuous[j] else q[:, i]
        before = (out[:, chain.parents[j]].reshape(4 * K, 4) @ chain.placement[j])  # (4K, 4): parent, then placement
        if chain.revolute[j]:
            S = np.zeros((4, 4))
            S[:3, :3] = _skew(chain.axis[j])
            turn = (before @ S).reshape(K, 4, 4) * np.sin(value)[:, None, None]
            turn += (before @ (S @ S)).reshape(K, 4, 4) * (1.0 - np.cos(value))[:, None, None]
            out[:, j] = before.reshape(K, 4, 4) + turn
        else:
            out[:, j] = before.reshape(K, 4, 4)
            out[:, j, :, 3] += value[:, None] * (out[:, j, :, :3] @ chain.axis[j])
    return out


def _skew(axis: NDArray[np.float64]) -> NDArray[np.float64]:
    """(3, 3) the cross-product matrix of ``axis``."""
    x, y, z = axis
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


__all__ = ["PRISMATIC", "REVOLUTE", "ChainMotion", "chain_motion", "geometry_weights", "hermite_at",
           "interval_hermites", "prismatic_extent", "hermite_coefficients", "hermite_range", "hermite_roots",
           "hermite_span", "joint_placements", "pair_weights", "by_velocity"]
