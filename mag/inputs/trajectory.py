"""Sampled object trajectories from a planner: pose arrays, spline-fitted rates, CSV/NPZ/waypoint readers.

Poses are the object COM frame in the world. Twists and accelerations are world-aligned
``vx vy vz wx wy wz`` in [m/s, rad/s] and their time derivatives [m/s^2, rad/s^2], the linear
part being the COM velocity (``dp/dt``) and the angular part the angular velocity in world axes.

Missing rates come from a twice-differentiable fit through the samples (:class:`PoseSpline`):
scipy's :class:`~scipy.interpolate.CubicSpline` (not-a-knot ends) of the positions and of the
sign-continuous unit quaternions, with the angular rates in closed form. Given twists without
accelerations are differentiated with a cubic spline of the twists themselves.
"""

from __future__ import annotations

import csv
import math
import zipfile
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import numpy.lib.format as npformat
import pinocchio as pin
from numpy.typing import NDArray

from mag.budget import check_decompressed, check_file_size
from mag.exceptions import InputFileError, MagError, UsageError
from mag.inputs._yaml import as_float, as_vector, require

RIGID_TOLERANCE = 1e-6
"""Largest accepted ``|R^T R - I|`` entry, ``|det R - 1|`` and ``|‖q‖ - 1|`` of a pose."""

MIN_SAMPLES = 4
"""Fewest samples a trajectory may have (a cubic spline needs four for its not-a-knot ends)."""

CSV_POSE = ("t", "x", "y", "z", "qx", "qy", "qz", "qw")
CSV_TWIST = ("vx", "vy", "vz", "wx", "wy", "wz")
CSV_ACCEL = ("ax", "ay", "az", "alphax", "alphay", "alphaz")
CSV_HEADERS = (CSV_POSE, CSV_POSE + CSV_TWIST, CSV_POSE + CSV_TWIST + CSV_ACCEL)
"""Accepted trajectory CSV headers: pose [s, m, unit quaternion], then twist, then its rate."""


def _error(source: str | Path | None, field: str, message: str) -> MagError:
    """An InputFileError for data read from a file, a UsageError for arrays handed to the API."""
    if isinstance(source, Path):
        return InputFileError(message, source=source, field=field)
    return UsageError(message, source=source, field=field)


def quaternion_to_matrix(xyzw: NDArray[np.float64], source: str | Path | None, field: str) -> NDArray[np.float64]:
    """(K, 3, 3) rotations of (K, 4) unit quaternions ``qx, qy, qz, qw``; error if one is not unit."""
    norms = np.linalg.norm(xyzw, axis=1)
    bad = np.flatnonzero(np.abs(norms - 1.0) > RIGID_TOLERANCE)
    if bad.size:
        k = int(bad[0])
        raise _error(source, f"{field}[{k}]", f"quaternion norm {norms[k]:.9g}; expected a unit quaternion "
                     f"qx, qy, qz, qw (to {RIGID_TOLERANCE:g})")
    return np.array([pin.Quaternion(q[3], q[0], q[1], q[2]).normalized().toRotationMatrix() for q in xyzw])


def check_rotations(R: NDArray[np.float64], source: str | Path | None, field: str) -> None:
    """Raise unless every (3, 3) matrix of ``R`` is orthonormal with det +1 (to :data:`RIGID_TOLERANCE`)."""
    ortho = np.abs(np.einsum("kji,kjl->kil", R, R) - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(R)
    bad = np.flatnonzero((ortho > RIGID_TOLERANCE) | (np.abs(det - 1.0) > RIGID_TOLERANCE))
    if bad.size:
        k = int(bad[0])
        raise _error(source, f"{field}[{k}]", f"not a rigid transform (det R = {det[k]:.9g}, max |R^T R - I| = "
                     f"{ortho[k]:.3g}); expected a rotation, orthonormal with det 1 to {RIGID_TOLERANCE:g}")


def poses_to_arrays(poses: Any, source: str | Path | None = None,
                    field: str = "poses") -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Positions (K, 3) [m] and rotations (K, 3, 3) of K poses.

    Args:
        poses: (K, 4, 4) homogeneous transforms, a sequence of ``pinocchio.SE3``, or (K, 7)
            ``x, y, z, qx, qy, qz, qw`` rows (position [m], unit quaternion).
        source: Where the poses come from (file or task name), for error messages.
        field: Field name for error messages.

    Raises:
        MagError: wrong shape, non-finite values, or a pose that is not a rigid transform.
    """
    if isinstance(poses, Sequence) and len(poses) > 0 and all(isinstance(M, pin.SE3) for M in poses):
        p = np.array([M.translation for M in poses], dtype=float)
        R = np.array([M.rotation for M in poses], dtype=float)
    else:
        try:
            arr = np.asarray(poses, dtype=float)
        except (TypeError, ValueError):
            raise _error(source, field, "expected (K, 4, 4) transforms, (K, 7) x,y,z,qx,qy,qz,qw rows or a list of "
                         "pinocchio.SE3") from None
        if arr.ndim == 3 and arr.shape[1:] == (4, 4):
            if not np.all(np.isfinite(arr)):
                raise _error(source, field, "non-finite value; expected finite poses")
            bottom = np.abs(arr[:, 3, :] - np.array([0.0, 0.0, 0.0, 1.0])).max(axis=1)
            bad = np.flatnonzero(bottom > RIGID_TOLERANCE)
            if bad.size:
                raise _error(source, f"{field}[{int(bad[0])}]", "bottom row is not [0, 0, 0, 1]; expected a "
                             "homogeneous rigid transform")
            p, R = arr[:, :3, 3].copy(), arr[:, :3, :3].copy()
        elif arr.ndim == 2 and arr.shape[1] == 7:
            if not np.all(np.isfinite(arr)):
                raise _error(source, field, "non-finite value; expected finite poses")
            p, R = arr[:, :3].copy(), quaternion_to_matrix(arr[:, 3:], source, field)
        else:
            raise _error(source, field, f"shape {arr.shape}; expected (K, 4, 4) transforms, (K, 7) "
                         "x,y,z,qx,qy,qz,qw rows or a list of pinocchio.SE3")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(R))):
        raise _error(source, field, "non-finite value; expected finite poses")
    check_rotations(R, source, field)
    return p, R


def check_times(t: Any, source: str | Path | None, field: str = "t") -> NDArray[np.float64]:
    """(K,) sample times [s], finite, strictly increasing, K >= :data:`MIN_SAMPLES`."""
    try:
        t = np.asarray(t, dtype=float)
    except (TypeError, ValueError):
        raise _error(source, field, "expected a (K,) array of times in s") from None
    if t.ndim != 1:
        raise _error(source, field, f"shape {t.shape}; expected a (K,) array of times in s")
    if t.size < MIN_SAMPLES:
        raise _error(source, field, f"{t.size} samples; expected at least {MIN_SAMPLES} (a cubic spline through them)")
    if not np.all(np.isfinite(t)):
        raise _error(source, field, "non-finite time; expected finite times in s")
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        k = int(bad[0])
        raise _error(source, f"{field}[{k + 1}]", f"time {float(t[k + 1])!r} after {float(t[k])!r}; expected strictly "
                     "increasing times")
    return t


def check_rates(x: Any, K: int, source: str | Path | None, field: str) -> NDArray[np.float64]:
    """(K, 6) finite world-aligned twists or their rates."""
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise _error(source, field, f"expected a ({K}, 6) array vx,vy,vz,wx,wy,wz") from None
    if arr.shape != (K, 6):
        raise _error(source, field, f"shape {arr.shape}; expected ({K}, 6) world-aligned [linear, angular] rows")
    if not np.all(np.isfinite(arr)):
        raise _error(source, field, "non-finite value; expected finite numbers")
    return arr


def _vec_mul_conj(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Vector part of ``a ⊗ conj(b)`` for (K, 4) quaternions ``x, y, z, w``."""
    va, wa, vb, wb = a[:, :3], a[:, 3:], b[:, :3], b[:, 3:]
    return wb * va - wa * vb - np.cross(va, vb)


def _quaternion_product(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """``a ⊗ b`` for (K, 4) quaternions ``x, y, z, w``."""
    va, wa, vb, wb = a[:, :3], a[:, 3:], b[:, :3], b[:, 3:]
    return np.hstack([wa * vb + wb * va + np.cross(va, vb), wa * wb - np.sum(va * vb, axis=1, keepdims=True)])


def quaternion_rates(q: NDArray[np.float64], qd: NDArray[np.float64],
                     qdd: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """World angular velocity and acceleration (K, 3) of the unit quaternions ``q / |q|`` of a curve ``q(t)``.

    With ``s = |q|``: ``omega = 2 vec(q' ⊗ q*) / s^2`` and ``alpha = (2 vec(q'' ⊗ q*) - 2 (q · q') omega) / s^2``
    (the normalisation adds only a scalar part to ``q' ⊗ q*``, so it drops out of the vector part).
    """
    s2 = np.sum(q * q, axis=1)[:, None]
    omega = 2 * _vec_mul_conj(qd, q) / s2
    alpha = (2 * _vec_mul_conj(qdd, q) - 2 * np.sum(q * qd, axis=1)[:, None] * omega) / s2
    return omega, alpha


def _sign_continuous_quaternions(R: NDArray[np.float64]) -> NDArray[np.float64]:
    """(K, 4) unit quaternions ``x, y, z, w`` of (K, 3, 3) rotations, each on the side of its predecessor."""
    q = np.array([pin.Quaternion(np.asarray(Rk)).coeffs() for Rk in R])
    for k in range(1, len(q)):
        if q[k] @ q[k - 1] < 0:
            q[k] = -q[k]
    return q


def _unit_rotations(q: NDArray[np.float64]) -> NDArray[np.float64]:
    """(K, 3, 3) rotations of (K, 4) quaternions ``x, y, z, w`` after normalising them."""
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    return np.array([pin.Quaternion(qk[3], qk[0], qk[1], qk[2]).toRotationMatrix() for qk in q])


@dataclass(frozen=True)
class PathPoints:
    """The object COM path at M times: positions (M, 3) [m], rotations (M, 3, 3), world-aligned twists
    ``[v, omega]`` (M, 6) [m/s, rad/s] and accelerations ``[a, alpha]`` (M, 6) [m/s^2, rad/s^2]."""

    p: NDArray[np.float64]
    R: NDArray[np.float64]
    twists: NDArray[np.float64]
    accels: NDArray[np.float64]


class PathInterpolant(Protocol):
    """A sampled task's path between its samples (docs/method.md#between-samples)."""

    t: NDArray[np.float64]

    def evaluate(self, t: NDArray[np.float64]) -> PathPoints:
        """The path at times ``t`` [s] inside the sampled interval."""
        ...


_QUINTIC = np.array([  # rows: the six quintic Hermite basis polynomials in s, coefficients of s^0..s^5
    [1, 0, 0, -10, 15, -6],      # x0
    [0, 1, 0, -6, 8, -3],        # h x0'
    [0, 0, 0.5, -1.5, 1.5, -0.5],  # h^2 x0''
    [0, 0, 0, 10, -15, 6],       # x1
    [0, 0, 0, -4, 7, -3],        # h x1'
    [0, 0, 0, 0.5, -1, 0.5],     # h^2 x1''
])
"""Quintic Hermite basis on s in [0, 1]: value, first and second derivative given at both ends."""


def _quintic(x: NDArray[np.float64], xd: NDArray[np.float64], xdd: NDArray[np.float64], tk: NDArray[np.float64],
             t: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Value, first and second time derivative at ``t`` of the piecewise quintic Hermite through
    (K, n) values ``x``, rates ``xd`` and second rates ``xdd`` at the knots ``tk``."""
    k = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, len(tk) - 2)
    h = (tk[k + 1] - tk[k])[:, None]
    s = ((t - tk[k])[:, None]) / h
    ends = np.stack([x[k], h * xd[k], h * h * xdd[k], x[k + 1], h * xd[k + 1], h * h * xdd[k + 1]], axis=1)
    coeffs = np.einsum("bj,mbn->mjn", _QUINTIC, ends)  # (M, 6 powers, n)
    powers = np.arange(6)
    sp = s[:, :, None] ** powers  # (M, 1, 6)
    value = np.einsum("mxj,mjn->mn", sp, coeffs)
    d1 = np.einsum("mxj,mjn->mn", sp[:, :, :5] * powers[1:], coeffs[:, 1:]) / h
    d2 = np.einsum("mxj,mjn->mn", sp[:, :, :4] * (powers[2:] * powers[1:5]), coeffs[:, 2:]) / (h * h)
    return value, d1, d2


class QuinticHermitePath:
    """The path through given poses, twists and accelerations: a piecewise quintic Hermite per interval.

    Positions interpolate ``p, v, a`` at both ends of each interval; the sign-continuous unit
    quaternions interpolate ``q``, ``q' = 1/2 omega ⊗ q`` and ``q'' = 1/2 (alpha ⊗ q + omega ⊗ q')``
    component-wise and are normalised, with the rates in closed form (:func:`quaternion_rates`). At
    every sample the path takes the given pose, twist and acceleration exactly; between samples it is
    C2 (docs/method.md#between-samples).

    Args:
        t: (K,) strictly increasing times [s]. p: (K, 3) positions [m]. R: (K, 3, 3) rotations.
        twists, accels: (K, 6) world-aligned ``[v, omega]`` and ``[a, alpha]``.
    """

    def __init__(self, t: NDArray[np.float64], p: NDArray[np.float64], R: NDArray[np.float64],
                 twists: NDArray[np.float64], accels: NDArray[np.float64]) -> None:
        """Keep the knots (quaternions and their rates from the given rates)."""
        q = _sign_continuous_quaternions(R)
        zero = np.zeros((len(q), 1))
        w, al = np.hstack([twists[:, 3:], zero]), np.hstack([accels[:, 3:], zero])
        qd = 0.5 * _quaternion_product(w, q)
        qdd = 0.5 * (_quaternion_product(al, q) + _quaternion_product(w, qd))
        self.t = np.asarray(t, dtype=float)
        self._position = (np.asarray(p, dtype=float), twists[:, :3].copy(), accels[:, :3].copy())
        self._quaternion = (q, qd, qdd)

    def evaluate(self, t: NDArray[np.float64]) -> PathPoints:
        """Positions, rotations, twists and accelerations at times ``t`` [s]."""
        t = np.asarray(t, dtype=float)
        p, v, a = _quintic(*self._position, self.t, t)
        q, qd, qdd = _quintic(*self._quaternion, self.t, t)
        omega, alpha = quaternion_rates(q, qd, qdd)
        return PathPoints(p, _unit_rotations(q), np.hstack([v, omega]), np.hstack([a, alpha]))


class PoseSpline:
    """A C2 fit through K poses: not-a-knot cubic splines of the positions and of the unit quaternions.

    The quaternions are made sign-continuous, splined component-wise and normalised; the world
    angular velocity and acceleration follow in closed form from the spline ``q(t)`` (``s = |q|``):
    ``omega = 2 vec(q' ⊗ q*) / s^2`` and ``alpha = (2 vec(q'' ⊗ q*) - 2 (q · q') omega) / s^2``.
    Errors against a smooth path are O(h^3) for rates and O(h^2) for accelerations, up to the ends.
    (scipy's ``RotationSpline`` pins the end rates to the end chords, which makes its angular
    acceleration only first-order accurate at the ends; see docs/python-api.md.)

    Args:
        t: (K,) strictly increasing times [s], K >= 4.
        p: (K, 3) positions [m].
        R: (K, 3, 3) rotations.
    """

    def __init__(self, t: NDArray[np.float64], p: NDArray[np.float64], R: NDArray[np.float64]) -> None:
        """Fit the splines."""
        from scipy.interpolate import CubicSpline

        q = _sign_continuous_quaternions(R)  # x, y, z, w
        self.t = np.asarray(t, dtype=float)
        self.position = CubicSpline(t, p, axis=0)
        self.quaternion = CubicSpline(t, q, axis=0)

    def rotations(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        """(K, 3, 3) rotations at times ``t`` [s] (normalised spline quaternions)."""
        return _unit_rotations(self.quaternion(t))

    def rates(self, t: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World-aligned twists and accelerations (K, 6) at times ``t``: ``[v, omega]``, ``[a, alpha]``."""
        omega, alpha = quaternion_rates(self.quaternion(t), self.quaternion(t, 1), self.quaternion(t, 2))
        return (np.hstack([self.position(t, 1), omega]), np.hstack([self.position(t, 2), alpha]))

    def evaluate(self, t: NDArray[np.float64]) -> PathPoints:
        """Positions, rotations, twists and accelerations at times ``t`` [s] (the splines, C2)."""
        twists, accels = self.rates(t)
        return PathPoints(self.position(t), self.rotations(t), twists, accels)


def differentiate(t: NDArray[np.float64], x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Time derivative (K, n) of samples (K, n) through a cubic spline (not-a-knot)."""
    from scipy.interpolate import CubicSpline

    return CubicSpline(t, x, axis=0)(t, 1)


def read_trajectory_csv(path: Path) -> dict[str, NDArray[np.float64]]:
    """Arrays ``t``, ``poses`` (K, 7) and optionally ``twists``, ``accels`` (K, 6) of a trajectory CSV.

    Header: ``t,x,y,z,qx,qy,qz,qw`` [s, m, unit quaternion of the object in the world], optionally
    followed by ``vx,vy,vz,wx,wy,wz`` [m/s, rad/s] and then ``ax,ay,az,alphax,alphay,alphaz``
    [m/s^2, rad/s^2], all world-aligned.

    Raises:
        InputFileError: missing file, wrong header, a short row or a non-numeric value.
    """
    if not path.is_file():
        raise InputFileError.missing(path)
    try:
        with path.open(newline="", encoding="utf-8-sig") as fh:  # -sig: a spreadsheet's byte-order mark
            reader = csv.reader(fh)
            numbered = [(reader.line_num, r) for r in reader]
        rows = [r for _, r in numbered if len(r) > 1 or (r and r[0].strip())]  # blank lines only are skipped
        lines = [n for n, r in numbered if len(r) > 1 or (r and r[0].strip())]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputFileError(f"cannot read: {exc}", source=path) from None
    if not rows:
        raise InputFileError(f"empty file; expected a header {','.join(CSV_POSE)}[,{','.join(CSV_TWIST)}"
                             f"[,{','.join(CSV_ACCEL)}]]", source=path)
    header = tuple(c.strip().lower() for c in rows[0])
    if header not in CSV_HEADERS:
        raise InputFileError(f"header {','.join(rows[0])!r}; expected {','.join(CSV_POSE)} optionally followed by "
                             f"{','.join(CSV_TWIST)} and then {','.join(CSV_ACCEL)}", source=path, field="header")
    values = np.empty((len(rows) - 1, len(header)))
    for k, row in enumerate(rows[1:]):
        line = f"line {lines[k + 1]}"
        if len(row) != len(header):
            raise InputFileError(f"{len(row)} values; expected {len(header)}", source=path, field=line)
        blank = next((j for j, c in enumerate(row) if not c.strip()), None)
        if blank is not None:
            raise InputFileError("empty; expected a number", source=path, field=f"{line}, column {header[blank]}")
        try:
            values[k] = [float(c) for c in row]
        except ValueError:
            raise InputFileError(f"got {row!r}; expected numbers", source=path, field=line) from None
        if not all(math.isfinite(v) for v in values[k]):
            raise InputFileError(f"got {row!r}; expected finite numbers", source=path, field=line)
    out = {"t": values[:, 0], "poses": values[:, 1:8]}
    if len(header) >= 14:
        out["twists"] = values[:, 8:14]
    if len(header) == 20:
        out["accels"] = values[:, 14:20]
    return out


NPZ_ARRAYS = ("t", "poses", "twists", "accels", "gravity", "space")
"""Arrays a trajectory ``.npz`` may hold; ``t`` and ``poses`` are required."""

_NUMERIC_KINDS = "biuf"
"""numpy dtype kinds read as numbers (bool, int, unsigned, float); complex, text and objects are refused."""


def _npy_header(zf: zipfile.ZipFile, info: zipfile.ZipInfo, path: Path, name: str) -> tuple[tuple[int, ...],
                                                                                               np.dtype]:
    """Shape and dtype of one ``.npy`` member from its header alone, checked against the member's size."""
    with zf.open(info) as fh:
        version = npformat.read_magic(fh)
        if version == (1, 0):
            shape, _, dtype = npformat.read_array_header_1_0(fh)
        elif version == (2, 0):
            shape, _, dtype = npformat.read_array_header_2_0(fh)
        else:
            raise InputFileError(f".npy format {version[0]}.{version[1]}; expected 1.0 or 2.0 (numpy.savez)",
                                 source=path, field=name)
        header = fh.tell()
    if dtype.hasobject:
        raise InputFileError(f"dtype {dtype}; expected numbers (objects need pickle, which is not loaded)",
                             source=path, field=name)
    nbytes = math.prod(shape) * dtype.itemsize
    if nbytes > info.file_size - header:
        raise InputFileError(f"its header says shape {shape} of {dtype} ({nbytes} bytes) but it holds "
                             f"{max(info.file_size - header, 0)}; expected a complete array", source=path, field=name)
    return tuple(shape), dtype


def npz_members(path: Path) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """Shape and dtype of each array of a trajectory ``.npz``, read from the zip directory and the ``.npy``
    headers only (nothing is decompressed beyond the headers).

    Raises:
        InputFileError: not a zip archive, a member that is not one of :data:`NPZ_ARRAYS` (or twice), a
            required array missing, an unreadable header, or a header larger than its member.
    """
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
            names = [i.filename.removesuffix(".npy") for i in infos]
            extra = sorted(set(names) - set(NPZ_ARRAYS))
            if extra:
                raise InputFileError(f"unknown arrays {', '.join(extra)[:200]}; expected "
                                     f"{', '.join(sorted(NPZ_ARRAYS))}", source=path)
            twice = sorted({n for n in names if names.count(n) > 1})
            if twice:
                raise InputFileError(f"array {twice[0]!r} stored twice; expected each array once", source=path)
            for key in ("t", "poses"):
                if key not in names:
                    raise InputFileError(f"missing; expected an array {key!r} (have: {', '.join(names) or 'none'})",
                                         source=path, field=key)
            return {n: _npy_header(zf, i, path, n) for n, i in zip(names, infos, strict=True)}
    except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, EOFError, ValueError, NotImplementedError,
            RuntimeError, zlib.error) as exc:
        raise InputFileError(f"cannot read as .npz: {exc}", source=path) from None


def read_trajectory_npz(path: Path) -> dict[str, Any]:
    """Arrays ``t`` (K,), ``poses`` ((K, 4, 4) or (K, 7)) and optional ``twists``, ``accels`` (K, 6),
    ``gravity`` (3,) and ``space`` of a ``.npz`` file (loaded without pickle).

    The file is at most :data:`mag.budget.MAX_INPUT_BYTES`; before any array is read, the members' shapes
    and types (the zip directory and the ``.npy`` headers) are checked, and their decompressed size
    against :func:`mag.budget.check_decompressed` (an archive that inflates far beyond its size is refused).

    Raises:
        InputFileError: missing, unreadable or too large file (or arrays once decompressed), a required
            array missing, an unknown array, or an array of text where numbers are expected.
        BudgetError: reading the arrays would exceed the memory budget.
    """
    if not path.is_file():
        raise InputFileError.missing(path)
    check_file_size(path)
    members = npz_members(path)
    for name, (shape, dtype) in members.items():
        text = name == "space"
        if (dtype.kind in "US") != text or (not text and dtype.kind not in _NUMERIC_KINDS):
            raise InputFileError(f"dtype {dtype}; expected {'text' if text else 'numbers'}", source=path, field=name)
        if text and math.prod(shape) != 1:
            raise InputFileError(f"shape {shape}; expected one text 'spatial' or 'planar'", source=path, field=name)
    check_decompressed({n: math.prod(s) * d.itemsize for n, (s, d) in members.items()}, path)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        raise InputFileError(f"cannot read as .npz: {exc}", source=path) from None
    if "space" in arrays:
        value = arrays["space"].reshape(-1)[0]
        arrays["space"] = value.decode("utf-8", "replace") if isinstance(value, bytes) else str(value)
    return arrays


def waypoint_poses(waypoints: Any, path: Path) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                         NDArray[np.float64]]:
    """Times (W,) [s], positions (W, 3) [m] and rotations (W, 3, 3) of a task YAML's ``waypoints:``.

    Each waypoint is ``{t: s, position: [x, y, z] m, rpy_deg: [r, p, y]}`` (or ``quaternion: [x, y, z, w]``).
    """

    if not isinstance(waypoints, list) or len(waypoints) < MIN_SAMPLES:
        raise InputFileError(f"expected a list of at least {MIN_SAMPLES} waypoints {{t, position, rpy_deg}}",
                             source=path, field="waypoints")
    t, p, R = [], [], []
    for i, wp in enumerate(waypoints):
        field = f"waypoints[{i}]"
        if not isinstance(wp, dict):
            raise InputFileError("expected a mapping {t, position, rpy_deg}", source=path, field=field)
        t.append(as_float(require(wp, "t", path, f"{field}.t: a time in s"), path, f"{field}.t", "a time in s"))
        p.append(as_vector(require(wp, "position", path, f"{field}.position: [x, y, z] in m"), 3, path,
                           f"{field}.position"))
        if "quaternion" in wp:
            qv = as_vector(wp["quaternion"], 4, path, f"{field}.quaternion")
            R.append(quaternion_to_matrix(qv[None], path, f"{field}.quaternion")[0])
        else:
            rpy = as_vector(wp.get("rpy_deg", [0.0, 0.0, 0.0]), 3, path, f"{field}.rpy_deg")
            R.append(np.asarray(pin.rpy.rpyToMatrix(*np.deg2rad(rpy))))
    return check_times(t, path, "waypoints.t"), np.array(p), np.array(R)


def resample(t: NDArray[np.float64], p: NDArray[np.float64], R: NDArray[np.float64],
             samples: int) -> tuple[NDArray[np.float64], PathPoints, PoseSpline]:
    """Uniform samples (K = ``samples`` on [t0, tW]) of the :class:`PoseSpline` through waypoints.

    Returns the times (K,), the path there (world-aligned rates) and the spline itself (the path
    between the samples).
    """
    spline = PoseSpline(t, p, R)
    tk = np.linspace(t[0], t[-1], samples)
    return tk, spline.evaluate(tk), spline
