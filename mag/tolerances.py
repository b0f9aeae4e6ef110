"""Every numerical tolerance of mag in one place, with its unit and meaning.

A tolerance belongs here when it decides a result (feasible or not, COM or not, zero or not)
or the acceptance of an input. Each is documented in ``docs/method.md``; change one only with
the test named there.
"""

from __future__ import annotations

# --- the method (docs/method.md) -----------------------------------------------------------------

COM_RADIUS = 1e-12
"""[m] A grasp point at most this far from the object COM is the COM: the ``unit`` normalisation keeps
the raw G there and a CSV row there is marked as the COM (docs/method.md#normalised-grasp-matrix)."""

NORMALISER_ZERO = 1e-12
"""D_max(t) [m or m/rad products] or P_max(t) [W] at or below this counts as zero in the per-instant
normalisation: d = 0, p = 1 (docs/method.md#normalisation-over-pairs)."""

SINGULAR_RATIO = 1e-9
"""A task Jacobian with sigma_min / sigma_max below this is singular; the pair is infeasible
(docs/method.md#feasibility)."""

PATH_JUMP = 1e-2
"""Largest gap [rad or m] between a joint path's step over one interval and the step its rates give
(the Hermite rule, error O(dt^5)); a larger gap means the branch jumps between samples
(docs/method.md#peaks-between-samples)."""

JOINT_LIMIT_SLACK = 1e-12
"""[rad or m] A joint value beyond its limit by at most this is within the limit (rounding of the
IK and unwrapping) (docs/method.md#joint-paths-and-limits)."""

GRID_ROUNDING = 1e-9
"""Subtracted from extent / pitch before ``ceil`` so that an extent that is a multiple of the pitch up
to rounding (0.4 / 0.1 = 4.000000000000001) gives the pitch exactly (docs/method.md#candidate-grid)."""

EDGE_TOLERANCE = 1e-9
"""[m] A grid point within this distance of the outline's boundary is on the outline (kept)
(docs/method.md#candidate-grid)."""

# --- accepting input ---------------------------------------------------------------------------

WEIGHT_SUM = 1e-6
"""The MAG weights must sum to 1 within this (docs/method.md#the-index)."""

ROTATION = 1e-9
"""A given rotation matrix R is accepted when |R^T R - I| <= this elementwise and det R > 0."""

UNIT_QUATERNION = 1e-6
"""A given quaternion is accepted when its norm is 1 within this (it is then normalised)."""

PLANAR = 1e-12
"""[m] or [-]: a planar task's z coordinate, and 1 - R[2, 2] of its orientations, must be within this of 0."""

INERTIA_SYMMETRY = 1e-12
"""[kg m^2] An object inertia matrix must be symmetric within this."""

TRIANGLE_INEQUALITY = 1e-9
"""Relative slack of the triangle inequality I1 + I2 >= I3 (1 - this) of an object inertia."""

URDF_INERTIA_EIGEN = 1e-12
"""[kg m^2] A URDF link inertia with a principal moment below -this is rejected; one at or below +this
(with a positive mass) is accepted as singular with a warning."""

DEGENERATE_AREA = 1e-12
"""[m^2] An object outline with an area below this is degenerate (rejected)."""

CSV_POSITION_DECIMALS = 12
"""Grasp-point coordinates in the output CSVs are rounded to this many decimals of a metre."""
