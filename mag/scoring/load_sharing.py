"""Min-norm load sharing: the object wrench spread over the arms by ``G^+`` (docs/method.md#cooperating-arms).

Under equal sharing each arm carries 1/n of the object fused to its last link, inside its own
series (:mod:`mag.scoring.series`); nothing here is needed. Under min-norm sharing the arms' series carry no
payload, and each tuple's torques add ``J_i^T f_i`` with ``f = G^T (G G^T)^-1 w``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from mag.inputs.space import TaskSpace
from mag.inputs.task import ObjectTrajectory
from mag.scoring.series import PairSeries

CHUNK = 4096
"""Tuples whose min-norm torques are formed per batch (bounds the (T, K, m, m) temporaries)."""


def object_wrench(obj_mass: float, inertia: NDArray[np.float64], path: ObjectTrajectory,
                  gravity: NDArray[np.float64]) -> NDArray[np.float64]:
    """(K, 6) wrench the arms must apply at the COM, world axes: ``[m (a - g); I_w alpha + w x I_w w]``."""
    Iw = path.R @ inertia @ np.swapaxes(path.R, 1, 2)
    Iw_w = np.einsum("kij,kj->ki", Iw, path.omega)
    moment = np.einsum("kij,kj->ki", Iw, path.alpha) + np.cross(path.omega, Iw_w)
    return np.hstack([obj_mass * (path.a - gravity), moment])


def min_norm_torques(series: Sequence[PairSeries], tuples: NDArray[np.int64], r_world: NDArray[np.float64],
                     wrench: NDArray[np.float64], space: TaskSpace) -> list[NDArray[np.float64]]:
    """Per arm (Tc, K, nv) torques ``RNEA_i (no payload) + J_i^T f_i`` with ``f = G^+ w`` (no internal force).

    ``G = [G_1 ... G_n]`` with ``G_i = [[I, 0], [[r_i]x, I]]`` (raw, eq. 2), so ``G^+ w = G^T (G G^T)^-1 w``
    in closed form: with ``d_i = r_i - r_mean`` and ``y`` the moment part of ``(G G^T)^-1 w``,
    ``(n I + sum_i (|d_i|^2 I - d_i d_i^T)) y = w_m - r_mean x w_f`` (planar: a scalar equation), and
    ``f_i = [w_f / n - d_i x y; y]`` (docs/method.md#cooperating-arms). The matrix is ``n I`` plus a
    positive semi-definite sum: it is never singular.

    Args:
        series: Each arm's series (kept Jacobians and torques). tuples: (Tc, n) pair indices.
        r_world: (C, K, 3) grasp points from the COM, world axes [m]. wrench: (K, 6) [N; N m].
    """
    n = len(series)
    r = np.stack([r_world[s.candidate_index[tuples[:, a]]] for a, s in enumerate(series)])  # (n, Tc, K, 3)
    mean = r.mean(axis=0)
    d = r - mean
    w_f, w_m = wrench[:, :3], wrench[:, 3:]
    rhs = w_m - np.cross(mean, w_f)  # (Tc, K, 3)
    if space is TaskSpace.PLANAR:  # y along z only: the spread of the points in the plane
        y = np.zeros(rhs.shape)
        y[..., 2] = rhs[..., 2] / (n + np.sum(d[..., 0] ** 2 + d[..., 1] ** 2, axis=0))
    else:
        spread = np.einsum("a...i,a...i->...", d, d)[..., None, None] * np.eye(3)
        y = _solve_sym3(n * np.eye(3) + spread - np.einsum("a...i,a...j->...ij", d, d), rhs)
    rows = list(space.rows)
    out = []
    for a, s in enumerate(series):
        f = np.concatenate([w_f / n - np.cross(d[a], y), y], axis=-1)[..., rows]  # (Tc, K, m)
        p = tuples[:, a]
        out.append(s.tau[p] + np.einsum("tkmv,tkm->tkv", s.J[p], f))
    return out


def _solve_sym3(M: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """``M^-1 b`` of (..., 3, 3) symmetric positive definite ``M`` and (..., 3) ``b`` by the adjugate (rows of
    the inverse: cross products of M's columns over the determinant)."""
    c0, c1, c2 = M[..., 0], M[..., 1], M[..., 2]
    a0, a1, a2 = np.cross(c1, c2), np.cross(c2, c0), np.cross(c0, c1)
    det = np.einsum("...i,...i->...", c0, a0)
    return np.stack([np.einsum("...i,...i->...", a, b) for a in (a0, a1, a2)], axis=-1) / det[..., None]


def min_norm_powers(series: Sequence[PairSeries], ft: NDArray[np.int64], r_world: NDArray[np.float64],
                    wrench: NDArray[np.float64], space: TaskSpace) -> list[NDArray[np.float64]]:
    """Per arm (len(ft), K) actuator power ``sum_j |tau_j qd_j|`` of tuples ``ft`` under min-norm sharing [W]."""
    K = series[0].qd.shape[1]
    powers = [np.empty((len(ft), K)) for _ in series]
    for s0 in range(0, len(ft), CHUNK):
        block = ft[s0:s0 + CHUNK]
        taus = min_norm_torques(series, block, r_world, wrench, space)
        for a, tau in enumerate(taus):
            powers[a][s0:s0 + CHUNK] = np.abs(tau * series[a].qd[block[:, a]]).sum(axis=-1)
    return powers
