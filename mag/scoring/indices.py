"""Per-sample grasp terms: grasp matrix and its normalisation, CN, D and P (paper eqs. 5-10).

Everything here takes plain arrays (no Pinocchio), batched over a leading axis.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mag._arrays import skew
from mag.inputs.space import TaskSpace
from mag.options import LcOption
from mag.tolerances import COM_RADIUS

__all__ = ["COM_RADIUS", "LcOption", "actuator_power", "grasp_matrix", "inverse_condition_number",
           "manipulability", "object_jacobian"]



def grasp_matrix(r: NDArray[np.float64], space: TaskSpace, lc: LcOption = 1.0) -> NDArray[np.float64]:
    """Grasp matrices of grasp points ``r`` (COM to grasp point, (..., 3), [m]), so that ``V_p = G^T V_CM``.

    Planar (eq. 20): ``[[1, 0, 0], [0, 1, 0], [-ry/Lc, rx/Lc, 1]]``; spatial (eq. 2 with
    ``S_obj = I``): ``[[I3, 0], [[r]x / Lc, I3]]``. ``lc=1.0`` gives the raw G.
    ``lc="unit"`` is eq. 5/6 literally: ``diag(|r| I, I) G diag(I/|r|, I/|r|)``, i.e. the moment
    block and the lower-right identity divided by |r|; it keeps G at the COM (|r| <= 1e-12 m).

    Returns:
        (..., 3, 3) planar or (..., 6, 6) spatial matrices.
    """
    r = np.asarray(r, dtype=float)
    if isinstance(lc, str):
        if lc != "unit":
            raise ValueError(f"lc must be a length in m or 'unit', got {lc!r}")
        norm = np.linalg.norm(r, axis=-1)
        scale = np.where(norm > COM_RADIUS, norm, 1.0)
        corner = 1.0 / scale
    else:
        if not lc > 0:
            raise ValueError(f"lc must be positive, got {lc!r}")
        scale = np.full(r.shape[:-1], float(lc))
        corner = np.ones(r.shape[:-1])
    rs = r / scale[..., None]
    if space is TaskSpace.PLANAR:
        G = np.zeros(r.shape[:-1] + (3, 3))
        G[..., 0, 0] = 1.0
        G[..., 1, 1] = 1.0
        G[..., 2, 0] = -rs[..., 1]
        G[..., 2, 1] = rs[..., 0]
        G[..., 2, 2] = corner
        return G
    G = np.zeros(r.shape[:-1] + (6, 6))
    G[..., :3, :3] = np.eye(3)
    G[..., 3:, :3] = skew(rs)
    G[..., 3:, 3:] = corner[..., None, None] * np.eye(3)
    return G


def inverse_condition_number(G_hat: NDArray[np.float64]) -> NDArray[np.float64]:
    """``CN = sigma_min / sigma_max`` of (..., m, n) matrices (eq. 7); 1 for a perfectly isotropic grasp."""
    sv = np.linalg.svd(G_hat, compute_uv=False)
    return sv[..., -1] / sv[..., 0]


def object_jacobian(r: NDArray[np.float64], J: NDArray[np.float64], space: TaskSpace) -> NDArray[np.float64]:
    """Object Jacobian ``J* = (G^T)^-1 J`` (eq. 9) with the raw grasp matrix of grasp point r.

    Uses the exact inverse ``(G(r)^T)^-1 = G(-r)^T`` (the moment block changes sign), so no
    decomposition is needed.

    Args:
        r: (..., 3) grasp points seen from the COM, world axes [m].
        J: (..., m, n) task Jacobians, world-aligned, rows of ``space``.
        space: Task space of G and J.
    """
    G_inv_T = np.swapaxes(grasp_matrix(-np.asarray(r, dtype=float), space), -1, -2)
    return G_inv_T @ J


def manipulability(J_star: NDArray[np.float64]) -> NDArray[np.float64]:
    """``D = sqrt(det(J* J*^T))`` (eq. 8), batched over leading axes (``|det J*|`` when J* is square)."""
    if J_star.shape[-1] == J_star.shape[-2]:
        return np.abs(np.linalg.det(J_star))
    det = np.linalg.det(J_star @ np.swapaxes(J_star, -1, -2))
    return np.sqrt(np.clip(det, 0.0, None))


def actuator_power(tau: NDArray[np.float64], qd: NDArray[np.float64]) -> NDArray[np.float64]:
    """``P = sum_k |tau_k qd_k|`` in [W] (eq. 10), summed over the last axis."""
    return np.abs(tau * qd).sum(axis=-1)
