"""Compiled kernels of :mod:`mag.scoring.measures`: every measure of S states at once (numba, compiled on
first use and cached beside this file).

The matrices are small (m <= 6 task rows, nv joints), so LAPACK's per-matrix set-up costs more than its
arithmetic. The kernels instead run each algorithm in lockstep over a block of states, the state index
innermost in memory (arrays (rows, cols, S)), so that every step is one vectorisable loop over the states:

- one-sided Jacobi (Hestenes): the rows of ``B`` (m, n) are rotated in pairs until orthogonal. The row
  norms are the singular values of ``B`` to full accuracy (backward stable, as LAPACK's SVD), and the
  product Q of the rotations is its left singular vectors (a column carried along becomes ``Q^T x``). A
  pair is left alone once its rows are orthogonal to :data:`TOLERANCE` relative, so converged states are
  not changed by the others' sweeps;
- Cholesky ``M = L L^T`` for the solves with the joint-space inertia;
- modified Gram-Schmidt for a product of singular values alone (the force ellipsoid's volume).

With the rows of J rotated, ``J = U R`` with ``R = S V^T`` (orthogonal rows, norms s), J^+ = V S^-1 U^T and
Asada's ``Mx = J^+T M J^+`` has the eigenvalues of ``S^-1 V^T M V S^-1 = K K^T`` with ``K = S^-2 R L``: the
squared singular values of K. The acceleration ellipsoid's matrix is ``A = J M^-1 W`` (W = diag(tau_max)),
its centre's shift ``J M^-1 g``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

TOLERANCE = 1e-13
"""Cosine of the angle between two rows above which one-sided Jacobi rotates them."""
SWEEPS = 40
"""Most one-sided Jacobi sweeps (five to seven are enough for these sizes)."""
ROOT_ITERATIONS = 60
"""Most safeguarded Newton steps of the inscribed radius (five to thirteen; about forty near degenerate)."""
kernel: Any = njit(cache=True, error_model="numpy")
"""numba's compilation: the compiled code cached beside this file; IEEE results (inf, NaN), not exceptions."""


@kernel
def _jacobi(B: NDArray[np.float64], used: int) -> None:
    """Rotate the rows of each ``B[:, :, s]`` (m, n, S) in pairs until their first ``used`` columns are
    orthogonal, in place; the columns after those are carried along (the rotated rows' coordinates of a
    vector, for one kept as the last column: ``Q^T x`` with Q the left singular vectors)."""
    m, n, S = B.shape
    cs, sn, off = np.empty(S), np.empty(S), np.empty(S)
    a, b, c = np.empty(S), np.empty(S), np.empty(S)
    for _sweep in range(SWEEPS):
        worst = 0.0
        for i in range(m - 1):
            for j in range(i + 1, m):
                a[:] = 0.0
                b[:] = 0.0
                c[:] = 0.0
                for k in range(used):
                    _dots(B[i, k], B[j, k], a, b, c)
                _rotation(a, b, c, cs, sn, off)
                largest = off.max()
                if largest == 0.0:  # this pair is orthogonal in every state of the block
                    continue
                worst = max(worst, largest)
                for k in range(n):
                    _rotate(B[i, k], B[j, k], cs, sn)
        if worst <= TOLERANCE:
            return


@kernel
def _dots(x: NDArray[np.float64], y: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64],
          c: NDArray[np.float64]) -> None:
    """Add ``x*x``, ``y*y`` and ``x*y`` (one term of each row pair's inner products, per state) to a, b, c."""
    for s in range(x.shape[0]):
        a[s] += x[s] * x[s]
        b[s] += y[s] * y[s]
        c[s] += x[s] * y[s]


@kernel
def _rotation(a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64], cs: NDArray[np.float64],
              sn: NDArray[np.float64], off: NDArray[np.float64]) -> None:
    """Per state, the rotation (cs, sn) making two rows with norms^2 a, b and inner product c orthogonal
    (Demmel and Veselic's formulas), or none (off = 0) when their cosine is at most :data:`TOLERANCE`."""
    for s in range(a.shape[0]):
        cosine = abs(c[s]) / math.sqrt(a[s] * b[s])
        rotate = cosine > TOLERANCE  # False for NaN: a zero row
        zeta = (b[s] - a[s]) / (2.0 * c[s])
        t = math.copysign(1.0, zeta) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
        t = t if rotate else 0.0
        r = 1.0 / math.sqrt(1.0 + t * t)
        cs[s] = r
        sn[s] = r * t
        off[s] = cosine if rotate else 0.0


@kernel
def _rotate(x: NDArray[np.float64], y: NDArray[np.float64], cs: NDArray[np.float64], sn: NDArray[np.float64]) -> None:
    """Per state, ``(x, y) := (cs x - sn y, sn x + cs y)``: one column of two rows rotated, in place."""
    for s in range(x.shape[0]):
        u, v = x[s], y[s]
        x[s] = cs[s] * u - sn[s] * v
        y[s] = sn[s] * u + cs[s] * v


@kernel
def _row_norms(B: NDArray[np.float64], used: int) -> NDArray[np.float64]:
    """(m, S) the norms of the rows (their first ``used`` columns) of each B[:, :, s]."""
    m, _, S = B.shape
    out = np.zeros((m, S))
    for i in range(m):
        acc = out[i]
        for k in range(used):
            x = B[i, k]
            for s in range(S):
                acc[s] += x[s] * x[s]
    return np.sqrt(out)


@kernel
def _gram_schmidt_volume(B: NDArray[np.float64]) -> NDArray[np.float64]:
    """(S,) ``sqrt(det(B B^T))`` of each B[:, :, s] (m, n, S): the product of the row norms left by modified
    Gram-Schmidt (its triangular factor is backward stable, as Householder's); B is overwritten."""
    m, n, S = B.shape
    volume, norm, dot = np.ones(S), np.empty(S), np.empty(S)
    for i in range(m):
        norm[:] = 0.0
        for k in range(n):
            _subtract_product(norm, B[i, k], -B[i, k])
        norm[:] = np.sqrt(norm)
        volume *= norm
        scale = np.where(norm > 0.0, 1.0 / norm, 0.0)  # a zero row stays zero: nothing to project on
        for k in range(n):
            B[i, k] *= scale
        for j in range(i + 1, m):
            dot[:] = 0.0
            for k in range(n):
                _subtract_product(dot, B[i, k], -B[j, k])
            for k in range(n):
                _subtract_product(B[j, k], dot, B[i, k])
    return volume


@kernel
def _cholesky(M: NDArray[np.float64]) -> NDArray[np.float64]:
    """(n, n, S) lower L with L L^T = M[:, :, s] (lower triangles read); NaN where M is not positive definite."""
    n, _, S = M.shape
    L = np.zeros((n, n, S))
    d = np.empty(S)
    for j in range(n):
        d[:] = M[j, j]
        for k in range(j):
            _subtract_product(d, L[j, k], L[j, k])
        diagonal = L[j, j]
        for s in range(S):
            diagonal[s] = math.sqrt(d[s]) if d[s] > 0.0 else math.nan
        for i in range(j + 1, n):
            column = L[i, j]
            column[:] = M[i, j]
            for k in range(j):
                _subtract_product(column, L[i, k], L[j, k])
            for s in range(S):
                column[s] /= diagonal[s]
    return L


@kernel
def _subtract_product(x: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]) -> None:
    """Per state, ``x -= a b``."""
    for s in range(x.shape[0]):
        x[s] -= a[s] * b[s]


@kernel
def _solve_rows(L: NDArray[np.float64], B: NDArray[np.float64]) -> NDArray[np.float64]:
    """(m, n, S) the rows of B times (L L^T)^-1: each row b solved as x = (L L^T)^-1 b."""
    m, n, S = B.shape
    X = B.copy()
    for r in range(m):
        for i in range(n):  # L y = b
            for k in range(i):
                _subtract_product(X[r, i], L[i, k], X[r, k])
            X[r, i] /= L[i, i]
        for i in range(n - 1, -1, -1):  # L^T x = y
            for k in range(i + 1, n):
                _subtract_product(X[r, i], L[k, i], X[r, k])
            X[r, i] /= L[i, i]
    return X


@kernel
def inscribed_radius(s: NDArray[np.float64], z: NDArray[np.float64]) -> float:
    """Radius of the largest ball about ``z`` inside ``sum x_i^2 / s_i^2 <= 1`` (s ascending; 0 outside,
    NaN for NaN input).

    The nearest boundary point is ``x_i = z_i s_i^2 / (s_i^2 - mu)``, ``mu`` in ``[0, s_min^2)`` the root
    of ``F(mu) = sum z_i^2 s_i^2 / (s_i^2 - mu)^2 = 1`` (Eberly), by Newton steps kept inside a bisection
    bracket: on ``F^-1/2 - 1`` (nearly linear near the pole at s_min^2: five to thirteen steps for a point
    off the shortest axis' plane, up to about forty, mostly halving, for one within round-off of it), on
    ``F - 1`` where that one leaves the bracket, halving where both do. The other coordinates come from mu
    and the shortest axis' one from the constraint, ``x_0 = sign(z_0) s_min sqrt(1 - sum_{i>0} x_i^2/s_i^2)``:
    it needs no precision in ``s_min^2 - mu``, which a root a few ulps below the pole does not have (when z
    has no component along that axis the root is the pole itself).
    """
    return _inscribed(s * s, z * z, z)


@kernel
def _inscribed(s2: NDArray[np.float64], zz: NDArray[np.float64], z: NDArray[np.float64]) -> float:
    """:func:`inscribed_radius` from the squared semi-axes ``s2``, the squared point ``zz`` and the point ``z``
    (the caller's scratch arrays: no allocation per state)."""
    m = s2.shape[0]
    level = 0.0
    for i in range(m):
        if s2[i] > 0.0 or math.isnan(s2[i]):
            level += zz[i] / s2[i]
    if math.isnan(level):
        return math.nan
    if not (level < 1.0 and s2[0] > 0.0):
        return 0.0
    if level == 0.0:  # the centre itself: the shortest semi-axis
        return math.sqrt(s2[0])
    lo, hi = 0.0, s2[0]
    mu = 0.5 * hi
    for _ in range(ROOT_ITERATIONS):
        F, dF = -1.0, 0.0
        for i in range(m):
            d = s2[i] - mu
            term = zz[i] * s2[i] / (d * d)
            F += term
            dF += 2.0 * term / d
        if F < 0.0:
            lo = mu
        if F > 0.0:
            hi = mu
        sharp = mu + 2.0 * (F + 1.0) * (1.0 - math.sqrt(F + 1.0)) / dF  # Newton on F^-1/2: near-linear at the pole
        plain = mu - F / dF  # Newton on F: monotone from above the root
        tol = 1e-15 * max(hi, 1e-300)
        if abs(sharp - mu) <= tol or abs(plain - mu) <= tol:  # converged (also onto a bracket's end)
            break
        if lo < sharp < hi:
            mu = sharp
        elif lo < plain < hi:
            mu = plain
        else:
            mu = 0.5 * (lo + hi)
    dist2, rest = 0.0, 1.0
    for i in range(1, m):  # the other axes from mu; the shortest one from the constraint (next line)
        x = z[i] * s2[i] / (s2[i] - mu) if s2[i] - mu > 0.0 else 0.0
        rest -= x * x / s2[i] if s2[i] > 0.0 else 0.0
        dist2 += (x - z[i]) ** 2
    x0 = math.copysign(math.sqrt(s2[0] * max(rest, 0.0)), z[0])  # needs no precision in s2[0] - mu
    return math.sqrt(dist2 + (x0 - z[0]) ** 2)


@kernel
def inscribed_radii(s: NDArray[np.float64], z: NDArray[np.float64], out: NDArray[np.float64]) -> None:
    """:func:`inscribed_radius` of each row of ``s`` and ``z`` (S, m) into ``out`` (S,)."""
    for k in range(s.shape[0]):
        out[k] = inscribed_radius(s[k], z[k])


@kernel
def _asada(R: NDArray[np.float64], s: NDArray[np.float64], L: NDArray[np.float64]) -> NDArray[np.float64]:
    """(S,) ``asada`` from J's rotated rows R (m, nv, S) with norms s (m, S) and M's Cholesky L."""
    m, nv, S = R.shape
    K = np.zeros((m, nv, S))
    for i in range(m):
        w = 1.0 / (s[i] * s[i])
        for c in range(nv):
            kc = K[i, c]
            for k in range(c, nv):
                r, lk = R[i, k], L[k, c]
                for t in range(S):
                    kc[t] += r[t] * lk[t]
            for t in range(S):
                kc[t] *= w[t]
    _jacobi(K, nv)
    norms = _row_norms(K, nv)
    out = np.empty(S)
    for t in range(S):
        lo, hi = norms[0, t], norms[0, t]
        for i in range(1, m):
            lo, hi = min(lo, norms[i, t]), max(hi, norms[i, t])
        out[t] = (lo / hi) ** 2 if s[:, t].min() > 0.0 else 0.0
    return out


@kernel
def _dynamic(J: NDArray[np.float64], L: NDArray[np.float64], g: NDArray[np.float64],
             tau: NDArray[np.float64]) -> NDArray[np.float64]:
    """(2, S) ``dynamic, dynamic_gravity`` from J (m, nv, S), M's Cholesky L, g (nv, S), tau (nv,).

    The rows of ``[A | J M^-1 g]`` are rotated together: the last column becomes the centre's shift in the
    ellipsoid's axes."""
    m, nv, S = J.shape
    X = _solve_rows(L, J)  # J M^-1
    A = np.zeros((m, nv + 1, S))
    for i in range(m):
        shift = A[i, nv]
        for k in range(nv):
            x, a, gk, w = X[i, k], A[i, k], g[k], tau[k]
            for t in range(S):
                shift[t] += x[t] * gk[t]
                a[t] = x[t] * w
    _jacobi(A, nv)
    axes = _row_norms(A, nv)
    a, z, a2, z2, out = np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty((2, S))
    for t in range(S):
        product = 1.0
        for i in range(m):  # insertion sort of the semi-axes, ascending, with their shifts
            value, shift = axes[i, t], A[i, nv, t]
            product *= value
            j = i
            while j > 0 and a[j - 1] > value:
                a[j], z[j] = a[j - 1], z[j - 1]
                j -= 1
            a[j], z[j] = value, shift
        out[0, t] = product
        for i in range(m):
            a2[i], z2[i] = a[i] * a[i], z[i] * z[i]
        out[1, t] = _inscribed(a2, z2, z)
    return out


@kernel
def measure_block(J: NDArray[np.float64], M: NDArray[np.float64], g: NDArray[np.float64],
                  M_fused: NDArray[np.float64], g_fused: NDArray[np.float64], tau: NDArray[np.float64],
                  ball: float, out: NDArray[np.float64]) -> None:
    """Every measure (:data:`mag.scoring.measures.MEASURES` order) of S states into ``out`` (10, S).

    J (m, nv, S) with m <= nv, M and M_fused (nv, nv, S), g and g_fused (nv, S), tau (nv,), ``ball`` the
    unit m-ball's volume. Without finite positive limits the measures that use them are NaN.
    """
    m, nv, S = J.shape
    limited = True
    for r in range(nv):
        limited &= math.isfinite(tau[r]) and tau[r] > 0.0
    R = J.copy()
    _jacobi(R, nv)
    s = _row_norms(R, nv)
    F = J.copy()
    for k in range(nv):
        F[:, k, :] /= tau[k]
    volume = _gram_schmidt_volume(F)
    for t in range(S):
        lo, hi = s[:, t].min(), s[:, t].max()
        out[0, t], out[1, t], out[2, t] = np.prod(s[:, t]), lo / hi, lo
        out[3, t] = ball / volume[t] if limited else np.nan
    out[4:7] = _inertial(J, R, s, M, g, tau, limited)
    out[7:10] = _inertial(J, R, s, M_fused, g_fused, tau, limited)


@kernel
def _inertial(J: NDArray[np.float64], R: NDArray[np.float64], s: NDArray[np.float64], M: NDArray[np.float64],
              g: NDArray[np.float64], tau: NDArray[np.float64], limited: bool) -> NDArray[np.float64]:
    """(3, S) ``asada, dynamic, dynamic_gravity`` for one inertia M (nv, nv, S) and gravity g (nv, S)."""
    L = _cholesky(M)
    out = np.full((3, J.shape[2]), np.nan)
    out[0] = _asada(R, s, L)
    if limited:
        out[1:3] = _dynamic(J, L, g, tau)
    return out

__all__ = ["inscribed_radii", "inscribed_radius", "measure_block"]
