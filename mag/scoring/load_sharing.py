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
from mag.scoring.indices import grasp_matrix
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

    Args:
        series: Each arm's series (kept Jacobians and torques). tuples: (Tc, n) pair indices.
        r_world: (C, K, 3) grasp points from the COM, world axes [m]. wrench: (K, 6) [N; N m].
    """
    rows = list(space.rows)
    w = wrench[:, rows]
    Gs = []
    for a, s in enumerate(series):
        cand = s.candidate_index[tuples[:, a]]
        Gs.append(grasp_matrix(r_world[cand], space))  # (Tc, K, m, m)
    GGt = np.sum([G @ np.swapaxes(G, -1, -2) for G in Gs], axis=0)
    y = np.linalg.solve(GGt, np.broadcast_to(w, GGt.shape[:-1])[..., None])  # (Tc, K, m, 1)
    out = []
    for a, s in enumerate(series):
        p = tuples[:, a]
        f = np.swapaxes(Gs[a], -1, -2) @ y  # (Tc, K, m, 1)
        out.append(s.tau[p] + (np.swapaxes(s.J[p], -1, -2) @ f)[..., 0])
    return out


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
