"""How far each collision geometry of one arm's pair path can move between two samples, for the check of
a scene's arms against each other inside the intervals (docs/method.md#arms-against-each-other).

The joint path between samples is the cubic Hermite of :mod:`mag.feasibility.motion_bound` (through the
samples' q and qd), and a geometry ``g`` carried by the arm moves over ``[s0, s1]`` of interval k by at most
``sum_i w_i(g) range_i``, ``w`` from :func:`~mag.feasibility.motion_bound.geometry_weights` and ``range_i``
the Hermite's range of joint i there. Two arms stand on separate chains (their bases are fixed to the world),
so two geometries of different arms come closer over the span by at most the sum of their two bounds.
Lengths in metres, angles in radians, times in seconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag.feasibility.motion_bound import (
    ChainMotion,
    by_velocity,
    geometry_weights,
    hermite_config,
    hermite_span,
    interval_hermites,
    prismatic_extent,
)


@dataclass(frozen=True)
class PathMotion:
    """One pair path of one arm between its K samples.

    Attributes:
        q: (K, nq) the samples' configurations.
        coef: (4, K-1, nv) the Hermite of each interval in the tangent coordinates of its first sample.
        roots, at_roots: (2, K-1, nv) the roots of its derivative and its values there.
        weights: (nv, G) each geometry's weight per joint [m per rad, or 1 for a prismatic joint].
        move: (K-1, G) how far each geometry can move over each whole interval [m].
    """

    q: NDArray[np.float64]
    coef: NDArray[np.float64]
    roots: NDArray[np.float64]
    at_roots: NDArray[np.float64]
    weights: NDArray[np.float64]
    move: NDArray[np.float64]

    def moves(self, k: int, s0: float, s1: float) -> NDArray[np.float64]:
        """(G,) how far each geometry can move over ``[s0, s1]`` of interval ``k`` [m]."""
        lo, hi = hermite_span(self.coef[:, k], self.roots[:, k], self.at_roots[:, k], s0, s1)
        return np.asarray((hi - lo) @ self.weights, dtype=float)

    def config(self, model: pin.Model, k: int, s: float) -> NDArray[np.float64]:
        """The configuration at ``s`` in [0, 1] of interval ``k`` (``pin.integrate`` from sample k)."""
        return hermite_config(model, self.q[k], self.coef[:, k], s)


def path_motion(chain: ChainMotion, model: pin.Model, joint: NDArray[np.int64], centre: NDArray[np.float64],
                radius: NDArray[np.float64], q: NDArray[np.float64], qd: NDArray[np.float64],
                t: NDArray[np.float64]) -> PathMotion:
    """The :class:`PathMotion` of one (K, nq) path with its (K, nv) rates at the (K,) times ``t``, for the
    geometries on joints ``joint`` (G,) with bounding spheres ``centre`` (G, 3) (joint frame) and ``radius``."""
    coef, roots, at_roots = interval_hermites(model, q, qd, t)
    lo, hi = hermite_span(coef, roots, at_roots, 0.0, 1.0)
    extent = prismatic_extent(chain, q, lo, hi)
    per_joint = geometry_weights(chain, joint, centre, radius, extent)  # (nj, G)
    weights = by_velocity(chain, per_joint)  # (nv, G)
    return PathMotion(q=q, coef=coef, roots=roots, at_roots=at_roots, weights=weights, move=(hi - lo) @ weights)


__all__ = ["PathMotion", "path_motion"]
