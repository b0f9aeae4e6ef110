"""Normalisation over candidates, time averages and the MAG index (docs/method.md#normalisation-over-pairs).

The weights are :mod:`mag.inputs.weights` (re-exported here).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mag import tolerances as tol
from mag.inputs.weights import Weights

ZERO = tol.NORMALISER_ZERO
"""D_max or P_max at or below this counts as zero (alias of :data:`mag.tolerances.NORMALISER_ZERO`)."""


def normalise_over_pairs(D: NDArray[np.float64], P: NDArray[np.float64],
                         feasible: NDArray[np.bool_]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per-instant normalisation over the feasible pairs.

    ``d = D / D_max(t)`` (0 if D_max <= 1e-12), ``p = 1 - P / P_max(t)`` (1 if P_max <= 1e-12),
    with the maxima over feasible pairs only; rows of infeasible pairs are NaN.

    Args:
        D: (N, K) manipulability per pair and sample.
        P: (N, K) actuator power per pair and sample [W].
        feasible: (N,) pair mask.
    """
    d = np.full(D.shape, np.nan)
    p = np.full(P.shape, np.nan)
    if not feasible.any():
        return d, p
    d[feasible] = dexterity_term(D[feasible], D[feasible].max(axis=0))
    p[feasible] = energy_term(P[feasible], P[feasible].max(axis=0))
    return d, p


def dexterity_term(D: NDArray[np.float64], D_max: NDArray[np.float64]) -> NDArray[np.float64]:
    """``d = D / D_max(t)``, 0 where ``D_max <= 1e-12`` (the zero rule, docs/method.md#normalisation-over-pairs).

    The one normaliser of single-arm and cooperative scoring. Args: D (..., K); D_max (K,).
    """
    Dz = D_max <= ZERO
    return np.where(Dz, 0.0, D / np.where(Dz, 1.0, D_max))


def energy_term(P: NDArray[np.float64], P_max: NDArray[np.float64]) -> NDArray[np.float64]:
    """``p = 1 - P / P_max(t)``, 1 where ``P_max <= 1e-12`` (both ends of a rest-to-rest task). Args: P (..., K) [W]."""
    Pz = P_max <= ZERO
    return np.where(Pz, 1.0, 1.0 - P / np.where(Pz, 1.0, P_max))


def time_average(y: NDArray[np.float64], t: NDArray[np.float64]) -> NDArray[np.float64]:
    """Trapezoidal integral over [t0, tK] divided by the duration, along the last axis."""
    return np.trapezoid(y, t, axis=-1) / (t[-1] - t[0])


def rank_feasible(feasible: NDArray[np.bool_], values: NDArray[np.float64]) -> NDArray[np.int64]:
    """Indices of the feasible entries, highest value first (ties: lower index first)."""
    idx = np.flatnonzero(feasible)
    return idx[np.lexsort((idx, -values[idx]))]


def mag_index(C: NDArray[np.float64], D: NDArray[np.float64], R: NDArray[np.float64],
              weights: Weights) -> NDArray[np.float64]:
    """``MAG = W1 C + W2 D + W3 R`` (eq. 11)."""
    return weights.w1 * C + weights.w2 * D + weights.w3 * R
