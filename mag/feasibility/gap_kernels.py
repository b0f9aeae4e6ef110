"""The first lower bounds of a path check in one compiled pass (numba, compiled on first use and cached beside
this file): every pair's bounding-sphere gap at every sample of B paths, the gap of a box to the other
geometry's sphere, and the exact distance of a vertex shape (mesh hull, box) to a plane obstacle.

The same arithmetic as :meth:`mag.feasibility.path_check.PathCollisions._gaps` documents, per (path, sample),
without the (B, K, G, 4, 4) temporaries numpy needs (they cost 80 ms of the UR5's box task):

- sphere centre ``c = R x + t`` of each geometry from its joint's placement and its local centre;
- two spheres: ``|c_a - c_b| - r_a - r_b``; a sphere and a plane: ``n . c_a - offset - r_a``;
- a box g and the other geometry's sphere: the distance of its centre to the box (in the box's axes, the
  excess over each half side clipped at 0) less its radius, the box placed at ``oM_joint * placement_g``;
- a vertex shape and a plane: ``min_v n . (R p_v) + n . t - offset`` over its points (exact: each face is
  the hull of its vertices), placed as the box.

Lengths in metres, world frame.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

kernel: Any = njit(cache=True, error_model="numpy")
"""numba's compilation: the compiled code cached beside this file; IEEE results (inf, NaN), not exceptions."""


@kernel
def _centres(joints: NDArray[np.float64], gjoint: NDArray[np.int64], local: NDArray[np.float64]
             ) -> NDArray[np.float64]:
    """(B, K, G, 3) sphere centres [m] from (B, K, nj, 4, 4) joint placements and (B, G, 3) local centres."""
    B, K, G = joints.shape[0], joints.shape[1], len(gjoint)
    out = np.empty((B, K, G, 3))
    for b in range(B):
        for k in range(K):
            for g in range(G):
                M, x = joints[b, k, gjoint[g]], local[b, g]
                for i in range(3):
                    out[b, k, g, i] = (M[i, 0] * x[0] + M[i, 2] * x[2]) + M[i, 1] * x[1] + M[i, 3]
    return out


@kernel
def _placed(M: NDArray[np.float64], P: NDArray[np.float64], out: NDArray[np.float64]) -> None:
    """``out = M @ P`` of two 4 x 4 rigid placements (the last row kept)."""
    for i in range(3):
        for j in range(4):
            out[i, j] = M[i, 0] * P[0, j] + M[i, 1] * P[1, j] + M[i, 2] * P[2, j] + M[i, 3] * P[3, j]
    out[3, 0], out[3, 1], out[3, 2], out[3, 3] = 0.0, 0.0, 0.0, 1.0


@kernel
def sample_gaps(joints: NDArray[np.float64], gjoint: NDArray[np.int64], local: NDArray[np.float64],
                radius: NDArray[np.float64], pairs: NDArray[np.int64], plane: NDArray[np.bool_],
                normal: NDArray[np.float64], offset: NDArray[np.float64], placement: NDArray[np.float64],
                box_pair: NDArray[np.int64], box_geom: NDArray[np.int64], box_other: NDArray[np.int64],
                half: NDArray[np.float64], plane_pair: NDArray[np.int64], plane_geom: NDArray[np.int64],
                points: NDArray[np.float64], first: NDArray[np.int64]
                ) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.float64]]:
    """(B, K, P) lower bounds, where they are exact, and box gaps (-inf for pairs without a box) (module
    docstring).

    Args:
        joints: (B, K, nj, 4, 4) joint placements. gjoint: (G,) each geometry's joint. local: (B, G, 3) sphere
            centres in the joints' frames. radius: (G,) sphere radii. pairs: (P, 2) geometry pairs, a plane
            second. plane: (G,) half-space obstacles, their (G, 3) world normals and (G,) offsets.
        placement: (B, G, 4, 4) each geometry's placement in its joint's frame, per path.
        box_pair, box_geom, box_other: (Q,) a pair with a box, the box, the other geometry; half: (Q, 3) the
            box's half sides.
        plane_pair, plane_geom: (R,) a pair of a vertex shape and a plane, the shape; its points are
            ``points[first[r]:first[r + 1]]`` (its own frame).
    """
    centres = _centres(joints, gjoint, local)
    B, K, P = joints.shape[0], joints.shape[1], len(pairs)
    gap, exact = np.empty((B, K, P)), np.zeros((B, K, P), dtype=np.bool_)
    box_gap = np.full((B, K, P), -np.inf)
    M = np.empty((4, 4))
    for b in range(B):
        for k in range(K):
            c = centres[b, k]
            for p in range(P):
                a, o = pairs[p, 0], pairs[p, 1]
                if plane[o]:
                    n = normal[o]
                    gap[b, k, p] = c[a, 0] * n[0] + c[a, 1] * n[1] + c[a, 2] * n[2] - offset[o] - radius[a]
                else:
                    dx, dy, dz = c[a, 0] - c[o, 0], c[a, 1] - c[o, 1], c[a, 2] - c[o, 2]
                    gap[b, k, p] = math.sqrt(dx * dx + dy * dy + dz * dz) - radius[a] - radius[o]
            for q in range(len(box_pair)):
                g, other = box_geom[q], box_other[q]
                _placed(joints[b, k, gjoint[g]], placement[b, g], M)
                s = 0.0
                for i in range(3):
                    r = (M[0, i] * (c[other, 0] - M[0, 3]) + M[1, i] * (c[other, 1] - M[1, 3])
                         + M[2, i] * (c[other, 2] - M[2, 3]))
                    e = max(abs(r) - half[q, i], 0.0)
                    s += e * e
                box_gap[b, k, box_pair[q]] = math.sqrt(s) - radius[other]
            for r in range(len(plane_pair)):
                p, g = plane_pair[r], plane_geom[r]
                n, M0 = normal[pairs[p, 1]], joints[b, k, gjoint[g]]
                _placed(M0, placement[b, g], M)
                n0 = M[0, 0] * n[0] + M[1, 0] * n[1] + M[2, 0] * n[2]
                n1 = M[0, 1] * n[0] + M[1, 1] * n[1] + M[2, 1] * n[2]
                n2 = M[0, 2] * n[0] + M[1, 2] * n[1] + M[2, 2] * n[2]
                low = np.inf
                for v in range(first[r], first[r + 1]):
                    low = min(low, n0 * points[v, 0] + n1 * points[v, 1] + n2 * points[v, 2])
                gap[b, k, p] = low + (M[0, 3] * n[0] + M[1, 3] * n[1] + M[2, 3] * n[2]) - offset[pairs[p, 1]]
                exact[b, k, p] = True
    return gap, exact, box_gap
