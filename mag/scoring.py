"""Normalisation over candidates, time averages, weights and the MAG index (docs/method.md#normalisation-over-pairs)."""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mag import tolerances as tol
from mag.exceptions import UsageError

ZERO = tol.NORMALISER_ZERO
"""D_max or P_max at or below this counts as zero (alias of :data:`mag.tolerances.NORMALISER_ZERO`)."""


class Preset(str, enum.Enum):
    """Weight presets of the paper's Table 1."""

    DEFAULT = "default"
    STATIC = "static"
    KINEMATIC = "kinematic"
    DYNAMIC = "dynamic"


PRESETS: dict[Preset, tuple[float, float, float]] = {
    Preset.DEFAULT: (0.33, 0.33, 0.34),
    Preset.STATIC: (0.50, 0.25, 0.25),
    Preset.KINEMATIC: (0.25, 0.50, 0.25),
    Preset.DYNAMIC: (0.25, 0.25, 0.50),
}


@dataclass(frozen=True)
class Weights:
    """MAG weights (W1 on C, W2 on D, W3 on R): non-negative, summing to 1 within 1e-6 (eq. 11)."""

    w1: float
    w2: float
    w3: float

    def __post_init__(self) -> None:
        """Check sign and sum."""
        ws = (self.w1, self.w2, self.w3)
        if not all(np.isfinite(w) for w in ws) or min(ws) < 0.0:
            raise UsageError(f"got {ws}; expected non-negative weights", field="weights")
        if abs(sum(ws) - 1.0) > tol.WEIGHT_SUM:
            raise UsageError(f"got {ws} summing to {sum(ws):.6g}; expected weights summing to 1 (within 1e-6)",
                             field="weights")

    def as_tuple(self) -> tuple[float, float, float]:
        """(W1, W2, W3)."""
        return (self.w1, self.w2, self.w3)


def parse_weights(spec: str | Preset | Weights | tuple[float, float, float] | list[float]) -> Weights:
    """Weights from a preset name, ``"W1,W2,W3"``, a 3-sequence or a :class:`Weights`."""
    if isinstance(spec, Weights):
        return spec
    if isinstance(spec, Preset):
        return Weights(*PRESETS[spec])
    if isinstance(spec, str):
        key = spec.strip().lower()
        if key in {p.value for p in Preset}:
            return Weights(*PRESETS[Preset(key)])
        parts = key.split(",")
        try:
            values = [float(x) for x in parts]
        except ValueError:
            values = []
        if len(values) != 3:
            raise UsageError(f"got {spec!r}; expected default, static, kinematic, dynamic or W1,W2,W3",
                             field="weights")
        return Weights(*values)
    if not isinstance(spec, (tuple, list, np.ndarray)):
        raise UsageError(f"got {type(spec).__name__}; expected a preset name, 'W1,W2,W3' or three numbers",
                         field="weights")
    try:
        values = [float(x) for x in spec if not isinstance(x, (bool, str))]
    except (TypeError, ValueError):
        values = []
    if len(values) != 3 or len(spec) != 3:
        raise UsageError(f"got {spec!r}; expected three weights", field="weights")
    return Weights(*values)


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
