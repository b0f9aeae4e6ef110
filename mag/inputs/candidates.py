"""Grasp candidates: the default grid over an object's outline, or an explicit CSV list."""

from __future__ import annotations

import csv
import functools
import logging
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag import budget
from mag import tolerances as tol
from mag._arrays import readonly
from mag.budget import check_file_size
from mag.exceptions import InputFileError, UsageError
from mag.inputs.objects import GraspObject
from mag.inputs.pose import rotation_from_quaternion, rotation_from_rpy
from mag.inputs.schemas import validate_rows
from mag.inputs.trajectory import poses_to_arrays

DEFAULT_PITCH = 0.1
"""Default grid pitch h in [m] (docs/method.md#candidate-grid)."""

EDGE_TOLERANCE = tol.EDGE_TOLERANCE
"""A grid point within this distance of the outline [m] counts as inside."""


@dataclass(frozen=True)
class Candidate:
    """A grasp candidate: a grasp frame in the object frame.

    Attributes:
        id: 1-based id (grid row-major order, or file order).
        r_p: (3,) vector from the object COM to the grasp point, object frame, in [m] (paper eq. 2).
        R_g: (3, 3) orientation of the EE frame relative to the object frame (identity by default;
            docs/method.md#end-effector-path).
        is_com: True for the candidate at the COM.
    """

    id: int
    r_p: NDArray[np.float64]
    R_g: NDArray[np.float64] = field(default_factory=lambda: np.eye(3))
    is_com: bool = False

    def __post_init__(self) -> None:
        """Check the grasp point (finite, (3,)) and orientation (a rotation), make the arrays read-only."""

        try:
            r = np.asarray(self.r_p, dtype=float)
            R = np.asarray(self.R_g, dtype=float)
        except (TypeError, ValueError):
            raise UsageError(f"got r_p={self.r_p!r}, R_g={self.R_g!r}; expected numbers", field="candidate") from None
        if r.shape != (3,) or not np.all(np.isfinite(r)):
            raise UsageError(f"got {np.array2string(r.ravel()[:6])} of shape {r.shape}; expected 3 finite numbers in m",
                             field=f"candidate {self.id}: r_p")
        if R.shape != (3, 3) or not _is_rotation(R):
            raise UsageError("expected a rotation matrix (orthonormal, det +1)", field=f"candidate {self.id}: R_g")
        object.__setattr__(self, "r_p", readonly(r))
        object.__setattr__(self, "R_g", readonly(R))

    @classmethod
    def at(cls, cid: int, r_p: NDArray[np.float64], R_g: NDArray[np.float64] | None = None) -> Candidate:
        """Candidate ``cid`` at ``r_p`` [m] with orientation ``R_g`` (identity), the COM when ``|r_p|`` is within
        :data:`mag.tolerances.COM_RADIUS`."""
        r = np.asarray(r_p, dtype=float)
        return cls(id=cid, r_p=r, R_g=np.eye(3) if R_g is None else R_g,
                   is_com=bool(np.linalg.norm(r) <= tol.COM_RADIUS))


_EYE = np.eye(3)


def _is_rotation(R: NDArray[np.float64], tol: float = 1e-6) -> bool:
    """True for a finite orthonormal 3x3 matrix with det +1 (NaN fails every comparison)."""
    if (R == _EYE).all():
        return True
    if not float(np.abs(R.T @ R - _EYE).max()) <= tol:
        return False
    det = (R[0, 0] * (R[1, 1] * R[2, 2] - R[1, 2] * R[2, 1]) - R[0, 1] * (R[1, 0] * R[2, 2] - R[1, 2] * R[2, 0])
           + R[0, 2] * (R[1, 0] * R[2, 1] - R[1, 1] * R[2, 0]))
    return bool(det > 0)


def distance_to_outline(points: NDArray[np.float64], outline: NDArray[np.float64]) -> NDArray[np.float64]:
    """(P,) distance [m] of (P, 2) points to the nearest edge of a closed polygon (N, 2)."""
    a = outline[None, :, :]
    b = np.roll(outline, -1, axis=0)[None, :, :]
    ab = b - a
    ap = points[:, None, :] - a
    t = np.clip(np.sum(ap * ab, axis=-1) / np.maximum(np.sum(ab * ab, axis=-1), 1e-300), 0.0, 1.0)
    closest = a + t[..., None] * ab
    return np.min(np.linalg.norm(points[:, None, :] - closest, axis=-1), axis=1)


def inside_outline(points: NDArray[np.float64], outline: NDArray[np.float64],
                   tol: float = EDGE_TOLERANCE) -> NDArray[np.bool_]:
    """(P,) True where (P, 2) points are inside the polygon (even-odd rule) or within ``tol`` [m] of its edge."""
    points = np.atleast_2d(np.asarray(points, dtype=float))
    x, y = points[:, 0:1], points[:, 1:2]
    x1, y1 = outline[None, :, 0], outline[None, :, 1]
    x2, y2 = np.roll(outline[:, 0], -1)[None], np.roll(outline[:, 1], -1)[None]
    crosses = (y1 > y) != (y2 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
    inside = (np.sum(crosses & (xc > x), axis=1) % 2) == 1
    return inside | (distance_to_outline(points, outline) <= tol)


def inside_polygon(point: NDArray[np.float64], outline: NDArray[np.float64], tol: float = EDGE_TOLERANCE) -> bool:
    """True if one (2,) ``point`` is inside the polygon or within ``tol`` [m] of its edge."""
    return bool(inside_outline(np.asarray(point, dtype=float)[None], outline, tol)[0])


def grid_candidates(obj: GraspObject, pitch: float = DEFAULT_PITCH) -> tuple[Candidate, ...]:
    """Default candidates (docs/method.md#candidate-grid).

    Per axis ``ceil(extent / h) + 1`` evenly spaced points over the outline's bounding box
    (edges included, pitch at most h), kept where inside the outline or within 1e-9 m of its
    edge, except a point on the COM; then the COM itself, last. Ids are 1-based, row-major
    (rows by increasing y, then x).

    Args:
        obj: Object with a planar outline (object frame).
        pitch: Maximum grid pitch h in [m].
    """
    if obj.outline is None:
        raise InputFileError("the object has no planar outline to place grid candidates on", source=obj.source)
    if not pitch > 0.0:
        raise InputFileError(f"got {pitch!r}; expected a positive grid pitch in m", field="pitch")

    lo, hi = obj.outline.min(axis=0), obj.outline.max(axis=0)
    counts = [math.ceil((hi[k] - lo[k]) / pitch - tol.GRID_ROUNDING) + 1 for k in range(2)]
    budget.check(budget.grid_bytes(counts[0] * counts[1], len(obj.outline)),
                 f"a grid of {counts[0]} x {counts[1]} candidates (pitch {pitch:g} m)", source=obj.source)
    axes = [np.linspace(lo[k], hi[k], counts[k]) for k in range(2)]
    X, Y = np.meshgrid(axes[0], axes[1])  # rows by increasing y, then x
    points = np.column_stack([X.ravel(), Y.ravel()])
    keep = inside_outline(points, obj.outline) & (np.hypot(points[:, 0], points[:, 1]) > EDGE_TOLERANCE)
    out = [Candidate(id=i + 1, r_p=np.array([x, y, 0.0])) for i, (x, y) in enumerate(points[keep])]
    out.append(Candidate(id=len(out) + 1, r_p=np.zeros(3), is_com=True))
    return tuple(out)


def approach_frame(inward_normal: NDArray[np.float64]) -> NDArray[np.float64]:
    """EE orientation in the object frame with its approach axis z along ``inward_normal``.

    x is the object's z axis (or its x axis when z is nearly parallel to the normal) made
    orthogonal to the approach axis; y = z cross x.
    """
    z = np.asarray(inward_normal, dtype=float)
    z = z / np.linalg.norm(z)
    ref = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = ref - ref.dot(z) * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _cells(extent: float, pitch: float) -> NDArray[np.float64]:
    """Centres of ceil(extent / h) equal cells over [-extent/2, extent/2] (pitch at most h)."""
    n = max(1, math.ceil(extent / pitch - tol.GRID_ROUNDING))
    return np.asarray((np.arange(n) + 0.5) * (extent / n) - extent / 2, dtype=np.float64)


def surface_candidates(obj: GraspObject, pitch: float = DEFAULT_PITCH, seed: int = 0, *, depth: float = 0.0,
                       rolls: int = 1) -> tuple[Candidate, ...]:
    """Candidates on the surface of a box, cylinder or mesh, approach axis along the inward normal.

    Box: the centres of a grid of cells of at most ``pitch`` on each face (+x, -x, +y, -y, +z, -z).
    Cylinder (axis z): rings on the lateral surface, then grids on both caps. Mesh: points sampled
    evenly on the surface (trimesh, ``seed``), about one per pitch^2 of area. Ids in that order, each point's
    ``rolls`` orientations in a row: the approach frame turned about its z by 2 pi k / rolls (k = 0 ..
    rolls - 1). The tool point lies ``depth`` [m] inside the surface along the approach axis (a gripper's
    finger depth: the fingers straddle the object), docs/method.md#the-gripper.
    """
    if not pitch > 0.0:
        raise InputFileError(f"got {pitch!r}; expected a positive pitch in m", field="pitch")
    points, normals = _surface_points(obj, pitch, seed)
    turns = [np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
             for a in 2 * np.pi * np.arange(rolls) / rolls]
    return tuple(Candidate(id=i * rolls + k + 1, r_p=p - depth * n, R_g=approach_frame(-n) @ turn)
                 for i, (p, n) in enumerate(zip(points, normals, strict=True)) for k, turn in enumerate(turns))


def _surface_points(obj: GraspObject, pitch: float, seed: int) -> tuple[list[NDArray[np.float64]],
                                                                        list[NDArray[np.float64]]]:
    """Surface points and outward normals of :func:`surface_candidates` (object frame, metres)."""

    dims = [float(s) for s in obj.size[:3]] if obj.shape != "mesh" else []
    area = (2 * (dims[0] * dims[1] + dims[1] * dims[2] + dims[0] * dims[2]) if obj.shape == "box"
            else 2 * np.pi * dims[0] * (dims[0] + dims[1]) if obj.shape == "cylinder" else 0.0)
    budget.check(2000.0 * (area / pitch**2 + 6), f"surface candidates at pitch {pitch:g} m", source=obj.source)
    points: list[NDArray[np.float64]] = []
    normals: list[NDArray[np.float64]] = []
    if obj.shape == "box":
        half = np.asarray(obj.size) / 2
        for axis in range(3):
            u, v = [k for k in range(3) if k != axis]
            for sign in (1.0, -1.0):
                for b in _cells(2 * half[v], pitch):
                    for a in _cells(2 * half[u], pitch):
                        p = np.zeros(3)
                        p[axis], p[u], p[v] = sign * half[axis], a, b
                        n = np.zeros(3)
                        n[axis] = sign
                        points.append(p)
                        normals.append(n)
    elif obj.shape == "cylinder":
        r, length = obj.size
        n_ring = max(3, math.ceil(2 * np.pi * r / pitch - tol.GRID_ROUNDING))
        for z in _cells(length, pitch):
            for k in range(n_ring):
                ang = 2 * np.pi * k / n_ring
                n = np.array([np.cos(ang), np.sin(ang), 0.0])
                points.append(np.array([r * n[0], r * n[1], z]))
                normals.append(n)
        for sign in (1.0, -1.0):
            for y in _cells(2 * r, pitch):
                for x in _cells(2 * r, pitch):
                    if x * x + y * y <= r * r:
                        points.append(np.array([x, y, sign * length / 2]))
                        normals.append(np.array([0.0, 0.0, sign]))
    elif obj.shape == "mesh":
        import trimesh  # here, not at the top: 0.7 s of import time, needed only for mesh objects

        mesh = _mesh_of(obj)
        count = max(1, math.ceil(mesh.area / pitch**2))
        log = logging.getLogger("trimesh")
        level = log.level
        log.setLevel(logging.ERROR)  # even sampling rejects points closer than the radius, by design: no warning
        try:
            pts, faces = trimesh.sample.sample_surface_even(mesh, count, radius=0.5 * pitch, seed=seed)
        finally:
            log.setLevel(level)
        for p, f in zip(pts, faces, strict=True):
            points.append(np.asarray(p) - obj.mesh_offset)
            normals.append(np.asarray(mesh.face_normals[f]))
    else:
        raise InputFileError(f"shape {obj.shape!r} has no surface; expected box, cylinder or mesh",
                             source=obj.source, field="shape")
    return points, normals


def default_candidates(obj: GraspObject, spatial: bool, pitch: float = DEFAULT_PITCH, *, depth: float = 0.0,
                       rolls: int = 1) -> tuple[Candidate, ...]:
    """The grid over the outline (+ COM) for planar tasks, surface candidates for spatial ones (``depth`` [m]
    inside the surface, ``rolls`` turns about the approach axis: :func:`surface_candidates`)."""
    if isinstance(rolls, bool) or not isinstance(rolls, (int, np.integer)) or not 1 <= rolls <= MAX_ROLLS:
        raise UsageError(f"got {rolls!r}; expected a whole number of rolls from 1 to {MAX_ROLLS}", field="rolls")
    if spatial and obj.shape != "polygon":
        return surface_candidates(obj, pitch, depth=depth, rolls=int(rolls))
    return grid_candidates(obj, pitch)


MAX_ROLLS = 72
"""Most rolls about the approach axis per surface point (every 5 degrees)."""


HEADERS = (
    ["rx", "ry"],
    ["rx", "ry", "rz"],
    ["rx", "ry", "rz", "qx", "qy", "qz", "qw"],
    ["rx", "ry", "rz", "roll", "pitch", "yaw"],
)


def read_candidates_csv(path: str | Path) -> tuple[Candidate, ...]:
    """Read candidates from a CSV (object frame): grasp point ``rx,ry[,rz]`` [m], optionally the EE
    orientation relative to the object as a unit quaternion ``qx,qy,qz,qw`` or as roll-pitch-yaw
    ``roll,pitch,yaw`` [rad] (R = Rz(yaw) Ry(pitch) Rx(roll)); identity when absent.

    Ids follow file order (1-based). A row at the COM (|r_p| <= 1e-12 m) is marked as the COM.

    Raises:
        InputFileError: missing file, wrong header, non-numeric value or an empty list.
    """
    return _read_csv(path)[1]


def read_candidate_points_or_poses(path: str | Path) -> tuple[Candidate, ...] | NDArray[np.float64]:
    """:func:`read_candidates_csv`, except that a file of grasp points alone (``rx,ry[,rz]``) gives their (N, 3)
    array [m]: an evaluation then orients them as its default candidates at those points (the approach along the
    inward normal on a solid in a spatial task, identity otherwise), as (N, 3) points passed to
    :func:`mag.evaluate` are; ids follow the file order either way.

    Raises:
        InputFileError: as :func:`read_candidates_csv`.
    """
    header, cands = _read_csv(path)
    if len(header) <= 3:
        return np.array([c.r_p for c in cands])
    return cands


def _read_csv(path: str | Path) -> tuple[list[str], tuple[Candidate, ...]]:
    """The header (lower case) and the candidates of a candidates CSV (:func:`read_candidates_csv`)."""
    path = Path(path)
    if not path.is_file():
        raise InputFileError.missing(path)
    check_file_size(path)
    numbered = _non_empty_rows(path)
    rows = [r for _, r in numbered]
    if not rows:
        raise InputFileError("empty candidate list; expected a header rx,ry[,rz] and at least one row", source=path)
    header = [c.strip().lower() for c in rows[0]]
    ids: list[int] | None = None
    if header[:5] == ["id", "rx", "ry", "rz", "branch"] and set(RESULT_POSE) <= set(header):
        header, numbered, ids = _from_results(header, numbered, path)
    if header not in HEADERS:
        raise InputFileError(f"header {','.join(rows[0])!r}; expected 'rx,ry' or 'rx,ry,rz' (the latter optionally "
                             "followed by qx,qy,qz,qw or roll,pitch,yaw: an orientation needs rz, 0 for a planar "
                             "object)", source=path, field="header")
    parsed: list[tuple[int, list[float]]] = []
    for line_no, row in numbered[1:]:
        if len(row) != len(header):
            raise InputFileError(f"{len(row)} values; expected {len(header)}", source=path, field=f"line {line_no}")
        blank = next((j for j, c in enumerate(row) if not c.strip()), None)
        if blank is not None:
            raise InputFileError("empty; expected a number", source=path,
                                 field=f"line {line_no}, column {header[blank]}")
        try:
            vals = [float(c) for c in row]
        except ValueError:
            raise InputFileError(f"got {row!r}; expected numbers in m", source=path, field=f"line {line_no}") from None
        if not all(math.isfinite(v) for v in vals):
            raise InputFileError(f"got {row!r}; expected finite numbers", source=path, field=f"line {line_no}")
        parsed.append((line_no, vals))
    validate_rows("candidates", [dict(zip(header, vals, strict=True)) for _, vals in parsed], path,
                  [f"line {n}" for n, _ in parsed], joiner=", column ")
    out = [_candidate(i if ids is None else ids[i - 1], vals, path, line_no)
           for i, (line_no, vals) in enumerate(parsed, start=1)]
    if not out:
        raise InputFileError("empty candidate list; expected at least one row after the header", source=path)
    return header, tuple(out)


RESULT_POSE = ("rx", "ry", "rz", "grasp_qx", "grasp_qy", "grasp_qz", "grasp_qw")
"""The columns of ``mag evaluate --out`` that give a row's grasp pose: a results CSV read as candidates."""


def _from_results(header: list[str], numbered: list[tuple[int, list[str]]], path: Path
                  ) -> tuple[list[str], list[tuple[int, list[str]]], list[int]]:
    """A ``mag evaluate --out`` CSV as candidates: each candidate id's grasp pose once (its first row; a candidate
    has a row per branch), as the columns ``rx,ry,rz,qx,qy,qz,qw``, with the ids it had (a planner re-ranks the
    rows it kept)."""
    cols, at = [header.index(c) for c in RESULT_POSE], header.index("id")
    kept: list[tuple[int, list[str]]] = [(numbered[0][0], ["rx", "ry", "rz", "qx", "qy", "qz", "qw"])]
    ids: list[int] = []
    for line_no, row in numbered[1:]:
        if len(row) != len(header):
            raise InputFileError(f"{len(row)} values; expected {len(header)}", source=path, field=f"line {line_no}")
        try:
            cid = int(row[at])
        except ValueError:
            raise InputFileError(f"id {row[at]!r}; expected a whole number", source=path,
                                 field=f"line {line_no}") from None
        if cid not in ids:
            ids.append(cid)
            kept.append((line_no, [row[j] for j in cols]))
    return kept[0][1], kept, ids


def _non_empty_rows(path: Path) -> list[tuple[int, list[str]]]:
    """(line number, cells) of the CSV's rows, blank lines left out (a row of empty fields such as ``,`` is
    kept, to be refused); UTF-8, with or without the byte-order mark spreadsheets write."""
    try:
        with path.open(newline="", encoding="utf-8-sig") as fh:
            reader = csv.reader(fh)
            numbered = [(reader.line_num, r) for r in reader]
    except UnicodeDecodeError as exc:
        raise InputFileError(f"not UTF-8 text (byte {exc.start}); expected a UTF-8 CSV file", source=path) from None
    except (OSError, csv.Error) as exc:
        raise InputFileError(f"cannot read: {exc}", source=path) from None
    return [(n, r) for n, r in numbered if len(r) > 1 or (r and r[0].strip())]


def _candidate(cid: int, vals: list[float], path: Path, line_no: int) -> Candidate:
    """The candidate of one parsed row ``rx, ry[, rz[, quaternion | rpy]]``; the COM when |r_p| <= 1e-12 m."""
    r = np.array(vals[:3] + [0.0] * (3 - len(vals[:3])))
    R_g = np.eye(3)
    if len(vals) == 7:
        try:
            R_g = rotation_from_quaternion(vals[3:])
        except ValueError:
            raise InputFileError(f"quaternion {vals[3:]}; expected a unit quaternion qx,qy,qz,qw", source=path,
                                 field=f"line {line_no}") from None
    elif len(vals) == 6:
        R_g = rotation_from_rpy(vals[3:])
    return Candidate.at(cid, r, R_g)


def outward_normal(obj: GraspObject, point: NDArray[np.float64]) -> NDArray[np.float64]:
    """(3,) outward unit normal of a solid's surface nearest to ``point`` (object frame [m]).

    Box: the face with the smallest distance to the point (ties: +x, -x, +y, -y, +z, -z order);
    cylinder (axis z): the lateral surface or a cap, whichever is nearer; mesh: the face of the
    closest surface point (trimesh).
    """
    r = np.asarray(point, dtype=float)
    if obj.shape == "box":
        half = np.asarray(obj.size) / 2
        gaps = [(half[axis] - sign * r[axis], axis, sign) for axis in range(3) for sign in (1.0, -1.0)]
        _, axis, sign = min(gaps, key=lambda g: g[0])
        n = np.zeros(3)
        n[axis] = sign
        return n
    if obj.shape == "cylinder":
        radius, length = obj.size
        rho = math.hypot(r[0], r[1])
        cap = length / 2 - abs(r[2])
        if radius - rho <= cap and rho > 1e-12:
            return np.array([r[0] / rho, r[1] / rho, 0.0])
        return np.array([0.0, 0.0, 1.0 if r[2] >= 0 else -1.0])
    import trimesh

    mesh = _mesh_of(obj)
    _, _, face = trimesh.proximity.closest_point(mesh, (r + obj.mesh_offset)[None])
    return np.asarray(mesh.face_normals[int(face[0])], dtype=float)


def _mesh_of(obj: GraspObject) -> Any:
    """A mesh object's surface (trimesh), scaled: loaded once per file, scale and modification time."""
    path = Path(str(obj.mesh_file))
    return _scaled_mesh(str(path), float(obj.size[0]) if obj.size else 1.0, path.stat().st_mtime_ns)


@functools.lru_cache(maxsize=8)
def _scaled_mesh(path: str, scale: float, mtime_ns: int) -> Any:
    """A mesh object's file loaded (trimesh) and scaled, once per file, scale and modification time: every point
    of a candidates list looks up its nearest face in it (it was loaded again for each)."""
    import trimesh

    mesh = trimesh.load_mesh(path, force="mesh")
    mesh.apply_scale(scale)
    return mesh


def default_orientation(obj: GraspObject, point: NDArray[np.float64], spatial: bool) -> NDArray[np.float64]:
    """The EE orientation (3, 3) relative to the object that the default candidates use at ``point``.

    Planar tasks and polygon objects: identity (docs/method.md#frames-and-units). Solids in spatial tasks: the approach
    axis z along the inward normal of the nearest surface, as :func:`surface_candidates` does.
    """
    if spatial and obj.shape != "polygon":
        return approach_frame(-outward_normal(obj, point))
    return np.eye(3)


def as_candidates(candidates: object, obj: GraspObject, spatial: bool) -> tuple[Candidate, ...]:
    """Candidates from any accepted form, ids 1..N in the given order (Candidate lists keep their ids).

    Args:
        candidates: A sequence of :class:`Candidate`; (N, 3) grasp points ``r_p`` in the object frame
            [m] (orientation: :func:`default_orientation`); (N, 4, 4) grasp poses or (N, 7) rows
            ``x, y, z, qx, qy, qz, qw`` (EE frame in the object frame, [m] and a unit quaternion);
            or a sequence of ``pinocchio.SE3`` (same meaning); or a candidates CSV's path
            (:func:`read_candidate_points_or_poses`).
        obj: The object (its kind sets the default orientation of bare points).
        spatial: True for a spatial task.

    Raises:
        UsageError: empty, wrong shape, mixed types, non-finite values or a non-rigid pose.
    """

    forms = "a list of Candidate or pinocchio.SE3, an (N, 3), (N, 4, 4) or (N, 7) array, or a candidates CSV's path"
    if isinstance(candidates, (str, os.PathLike)):  # as --candidates: a file of points alone is (N, 3) points
        return as_candidates(read_candidate_points_or_poses(Path(candidates)), obj, spatial)
    if isinstance(candidates, bytes) or not hasattr(candidates, "__len__"):
        raise UsageError(f"got {type(candidates).__name__}; expected {forms}", field="candidates")
    if isinstance(candidates, (list, tuple)):
        for i, c in enumerate(candidates):
            if not isinstance(c, (Candidate, pin.SE3, list, tuple, np.ndarray)):
                raise UsageError(f"got {type(c).__name__}; expected a Candidate, a pinocchio.SE3 or a row of numbers",
                                 field=f"candidates[{i}]")
    if isinstance(candidates, (list, tuple)) and candidates and all(isinstance(c, Candidate) for c in candidates):
        return tuple(candidates)
    if isinstance(candidates, (list, tuple)) and candidates and any(isinstance(c, (Candidate, pin.SE3))
                                                                    for c in candidates):
        if not all(isinstance(c, pin.SE3) for c in candidates):
            raise UsageError(f"mixed types; expected {forms}", field="candidates")
        p, R = poses_to_arrays(list(candidates), None, "candidates")
    else:
        try:
            arr = np.asarray(candidates, dtype=float)
        except (TypeError, ValueError):
            raise UsageError(f"got {type(candidates).__name__}; expected {forms}", field="candidates") from None
        if arr.size == 0:
            raise UsageError("empty candidate list; expected at least one grasp candidate", field="candidates")
        if arr.ndim == 2 and arr.shape[1] == 3:
            if not np.all(np.isfinite(arr)):
                raise UsageError("non-finite grasp point; expected finite numbers in m", field="candidates")
            return tuple(Candidate.at(i + 1, r, default_orientation(obj, r, spatial)) for i, r in enumerate(arr))
        if not ((arr.ndim == 3 and arr.shape[1:] == (4, 4)) or (arr.ndim == 2 and arr.shape[1] == 7)):
            raise UsageError(f"shape {arr.shape}; expected (N, 3) grasp points, (N, 4, 4) or (N, 7) grasp poses in "
                             "the object frame", field="candidates")
        p, R = poses_to_arrays(arr, None, "candidates")
    return tuple(Candidate.at(i + 1, p[i], R[i]) for i in range(len(p)))

