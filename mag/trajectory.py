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
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag._yaml import as_float, as_vector, require
from mag.exceptions import InputFileError, MagError, UsageError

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


class PoseSpline:
    """A C2 fit through K poses: not-a-knot cubic splines of the positions and of the unit quaternions.

    The quaternions are made sign-continuous, splined component-wise and normalised; the world
    angular velocity and acceleration follow in closed form from the spline ``q(t)`` (``s = |q|``):
    ``omega = 2 vec(q' ⊗ q*) / s^2`` and ``alpha = (2 vec(q'' ⊗ q*) - 2 (q · q') omega) / s^2``.
    Errors against a smooth path are O(h^3) for rates and O(h^2) for accelerations, up to the ends.
    (scipy's ``RotationSpline`` pins the end rates to the end chords, which makes its angular
    acceleration only first-order accurate at the ends; see the README.)

    Args:
        t: (K,) strictly increasing times [s], K >= 4.
        p: (K, 3) positions [m].
        R: (K, 3, 3) rotations.
    """

    def __init__(self, t: NDArray[np.float64], p: NDArray[np.float64], R: NDArray[np.float64]) -> None:
        """Fit the splines."""
        from scipy.interpolate import CubicSpline

        q = np.array([pin.Quaternion(np.asarray(Rk)).coeffs() for Rk in R])  # x, y, z, w
        for k in range(1, len(q)):
            if q[k] @ q[k - 1] < 0:
                q[k] = -q[k]
        self.position = CubicSpline(t, p, axis=0)
        self.quaternion = CubicSpline(t, q, axis=0)

    def rotations(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        """(K, 3, 3) rotations at times ``t`` [s] (normalised spline quaternions)."""
        q = self.quaternion(t)
        q = q / np.linalg.norm(q, axis=1, keepdims=True)
        return np.array([pin.Quaternion(qk[3], qk[0], qk[1], qk[2]).toRotationMatrix() for qk in q])

    def rates(self, t: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World-aligned twists and accelerations (K, 6) at times ``t``: ``[v, omega]``, ``[a, alpha]``."""
        q, qd, qdd = self.quaternion(t), self.quaternion(t, 1), self.quaternion(t, 2)
        s2 = np.sum(q * q, axis=1)[:, None]
        omega = 2 * _vec_mul_conj(qd, q) / s2
        alpha = (2 * _vec_mul_conj(qdd, q) - 2 * np.sum(q * qd, axis=1)[:, None] * omega) / s2
        return (np.hstack([self.position(t, 1), omega]), np.hstack([self.position(t, 2), alpha]))


def fit_rates(t: NDArray[np.float64], p: NDArray[np.float64],
              R: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Spline-fitted world-aligned twists and accelerations (K, 6) at the sample times (:class:`PoseSpline`)."""
    return PoseSpline(t, p, R).rates(t)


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
        raise InputFileError("file not found", source=path)
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = [r for r in csv.reader(fh) if r and any(c.strip() for c in r)]
    except (OSError, UnicodeDecodeError) as exc:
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
        line = f"line {k + 2}"
        if len(row) != len(header):
            raise InputFileError(f"{len(row)} values; expected {len(header)}", source=path, field=line)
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


def read_trajectory_npz(path: Path) -> dict[str, Any]:
    """Arrays ``t`` (K,), ``poses`` ((K, 4, 4) or (K, 7)) and optional ``twists``, ``accels`` (K, 6),
    ``gravity`` (3,) and ``space`` of a ``.npz`` file (loaded without pickle).

    Raises:
        InputFileError: missing or unreadable file, or a required array missing.
    """
    if not path.is_file():
        raise InputFileError("file not found", source=path)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError) as exc:
        raise InputFileError(f"cannot read as .npz: {exc}", source=path) from None
    for key in ("t", "poses"):
        if key not in arrays:
            raise InputFileError(f"missing; expected an array {key!r} (have: {', '.join(arrays) or 'none'})",
                                 source=path, field=key)
    known = {"t", "poses", "twists", "accels", "gravity", "space"}
    extra = sorted(set(arrays) - known)
    if extra:
        raise InputFileError(f"unknown arrays {', '.join(extra)}; expected {', '.join(sorted(known))}", source=path)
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
             samples: int) -> tuple[NDArray[np.float64], ...]:
    """Uniform samples (K = ``samples`` on [t0, tW]) of the :class:`PoseSpline` through waypoints.

    Returns ``t (K,), p (K, 3), R (K, 3, 3), twists (K, 6), accels (K, 6)``, world-aligned.
    """
    spline = PoseSpline(t, p, R)
    tk = np.linspace(t[0], t[-1], samples)
    twists, accels = spline.rates(tk)
    return tk, spline.position(tk), spline.rotations(tk), twists, accels
