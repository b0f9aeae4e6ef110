"""Grasped objects: mass, inertia about the COM and outline, read from YAML."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mag import tolerances as tol
from mag._arrays import readonly
from mag.exceptions import InputFileError
from mag.inputs._yaml import as_float, as_vector, load_yaml_mapping, require
from mag.inputs.data import resolve_data
from mag.inputs.schemas import MAX_MASS, validate

SHAPES = ("polygon", "box", "cylinder", "mesh")


@dataclass(frozen=True)
class GraspObject:
    """A rigid object to be grasped.

    Attributes:
        name: Object name.
        mass: Mass in [kg] (> 0).
        inertia: 3x3 inertia about the COM, in the object frame, in [kg m^2].
        outline: (N, 2) planar outline polygon in the object frame (origin at the COM) in [m],
            or None for objects without a planar outline.
        com_in_drawing: (2,) position of the COM in the drawing frame of the outline in [m].
        source: File the object was read from, if any.
        note: Free text on where the values come from.
        shape: ``polygon`` (planar lamina), ``box``, ``cylinder`` (axis along z) or ``mesh``.
        size: Box (a, b, c) edge lengths along x, y, z; cylinder (radius, length) [m].
        mesh_file: Mesh file of a ``mesh`` object.
        mesh_offset: (3,) COM in the mesh file's coordinates [m] (object frame = mesh axes at the COM).
    """

    name: str
    mass: float
    inertia: NDArray[np.float64]
    outline: NDArray[np.float64] | None = None
    com_in_drawing: NDArray[np.float64] = field(default_factory=lambda: np.zeros(2))
    source: Path | None = None
    note: str = ""
    shape: str = "polygon"
    size: tuple[float, ...] = ()
    mesh_file: Path | None = None
    mesh_offset: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        """Check mass and inertia and make the arrays read-only."""
        where = self.source or self.name

        if isinstance(self.mass, bool) or not isinstance(self.mass, (int, float, np.floating, np.integer)) \
                or not np.isfinite(self.mass) or not 0.0 < self.mass <= MAX_MASS:
            raise InputFileError(f"got {self.mass!r}; expected a mass in kg in (0, {MAX_MASS:g}]", source=where,
                                 field="mass")
        inertia = np.asarray(self.inertia, dtype=float)
        check_inertia(inertia, where, "inertia")
        object.__setattr__(self, "inertia", readonly(inertia))
        if self.outline is not None:
            object.__setattr__(self, "outline", readonly(check_outline(self.outline, where)))
        com = _finite_array(self.com_in_drawing, (2,))
        if com is None:
            raise InputFileError(f"got {self.com_in_drawing!r}; expected 2 finite numbers in m", source=where,
                                 field="com_in_drawing")
        object.__setattr__(self, "com_in_drawing", readonly(com))


def _finite_array(value: Any, shape: tuple[int | None, ...]) -> NDArray[np.float64] | None:
    """``value`` as a finite float array of ``shape`` (None: any length on that axis), else None."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        return None
    if arr.ndim != len(shape) or any(n is not None and n != m for n, m in zip(shape, arr.shape, strict=True)):
        return None
    return arr if np.all(np.isfinite(arr)) else None


def check_outline(outline: Any, source: str | Path | None) -> NDArray[np.float64]:
    """The (N, 2) outline [m] as a float array: at least 3 finite vertices enclosing a positive area.

    Raises:
        InputFileError: another shape, a non-finite vertex, fewer than 3 vertices or a zero area.
    """
    arr = _finite_array(outline, (None, 2))
    if arr is None or len(arr) < 3:
        raise InputFileError(f"got {np.array2string(np.asarray(outline, dtype=object).ravel()[:6])}; expected at "
                             "least 3 finite [x, y] vertices in m", source=source, field="outline")
    x, y = arr[:, 0], arr[:, 1]
    if abs(0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))) < tol.DEGENERATE_AREA:
        raise InputFileError("degenerate polygon (zero area); expected a simple polygon", source=source,
                             field="outline")
    return arr


def check_inertia(inertia: NDArray[np.float64], source: str | Path | None, field_name: str) -> None:
    """Raise unless ``inertia`` is a symmetric positive-definite, physically consistent 3x3 matrix."""
    if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)):
        raise InputFileError("expected a finite 3x3 inertia matrix in kg m^2", source=source, field=field_name)
    if not np.allclose(inertia, inertia.T, atol=tol.INERTIA_SYMMETRY):
        raise InputFileError("expected a symmetric inertia matrix", source=source, field=field_name)
    eig = np.linalg.eigvalsh(inertia)
    if eig[0] <= 0.0:
        raise InputFileError(
            f"principal moments {np.round(eig, 6).tolist()}; expected a positive-definite inertia",
            source=source,
            field=field_name,
        )
    if eig[0] + eig[1] < eig[2] * (1.0 - tol.TRIANGLE_INEQUALITY):
        raise InputFileError(
            f"principal moments {np.round(eig, 6).tolist()} break the triangle inequality "
            "I1 + I2 >= I3; expected a physical inertia",
            source=source,
            field=field_name,
        )


def polygon_centroid(outline: NDArray[np.float64]) -> NDArray[np.float64]:
    """Centroid of a simple polygon (uniform lamina), (N, 2) vertices in [m]."""
    x, y = outline[:, 0], outline[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = 0.5 * cross.sum()
    if abs(area) < tol.DEGENERATE_AREA:
        raise ValueError("degenerate polygon (zero area)")
    cx = ((x + xn) * cross).sum() / (6.0 * area)
    cy = ((y + yn) * cross).sum() / (6.0 * area)
    return np.array([cx, cy])


def inertia_from_mapping(value: Any, path: Path, field_name: str = "inertia") -> NDArray[np.float64]:
    """Read an inertia given as ``{ixx, iyy, izz[, ixy, ixz, iyz]}`` or a 3x3 list, in [kg m^2]."""
    if isinstance(value, dict):
        unknown = set(value) - {"ixx", "iyy", "izz", "ixy", "ixz", "iyz"}
        if unknown:
            raise InputFileError(
                f"unknown keys {sorted(unknown)}; expected ixx, iyy, izz, ixy, ixz, iyz", source=path, field=field_name
            )
        get = {k: as_float(value.get(k, 0.0), path, f"{field_name}.{k}") for k in ("ixy", "ixz", "iyz")}
        diag = {k: as_float(require(value, k, path, "a moment of inertia in kg m^2"), path, f"{field_name}.{k}")
                for k in ("ixx", "iyy", "izz")}
        return np.array(
            [
                [diag["ixx"], get["ixy"], get["ixz"]],
                [get["ixy"], diag["iyy"], get["iyz"]],
                [get["ixz"], get["iyz"], diag["izz"]],
            ]
        )
    if isinstance(value, list) and len(value) == 3:
        return np.array([as_vector(row, 3, path, f"{field_name}[{i}]") for i, row in enumerate(value)])
    raise InputFileError(
        f"got {value!r}; expected {{ixx, iyy, izz}} or a 3x3 list in kg m^2", source=path, field=field_name
    )


def box_inertia(mass: float, size: tuple[float, float, float]) -> NDArray[np.float64]:
    """Inertia about the COM of a uniform box with edges (a, b, c) along x, y, z [kg m^2]."""
    a, b, c = size
    return mass / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])


def cylinder_inertia(mass: float, radius: float, length: float) -> NDArray[np.float64]:
    """Inertia about the COM of a uniform solid cylinder, axis along z [kg m^2]."""
    lateral = mass * (3 * radius**2 + length**2) / 12.0
    return np.diag([lateral, lateral, 0.5 * mass * radius**2])


def _mass_inertia(data: dict[str, Any], path: Path, volume: float,
                  unit_inertia: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
    """Mass and inertia given, or computed from ``density`` [kg/m^3] for a uniform solid."""
    if "mass" in data:
        mass = as_float(data["mass"], path, "mass")
        if "inertia" in data:
            return mass, inertia_from_mapping(data["inertia"], path)
        return mass, mass * unit_inertia
    if "density" in data:
        rho = as_float(data["density"], path, "density")
        if rho <= 0:
            raise InputFileError(f"got {rho!r}; expected a positive density in kg/m^3", source=path, field="density")
        mass = rho * volume
        return mass, mass * unit_inertia
    raise InputFileError("missing; expected mass [kg] (and optionally inertia) or density [kg/m^3]", source=path,
                         field="mass")


def _positive_sizes(value: Any, count: int, path: Path, field_name: str) -> tuple[float, ...]:
    sizes = tuple(as_vector(value, count, path, field_name))
    if min(sizes) <= 0:
        raise InputFileError(f"got {list(sizes)}; expected positive sizes in m", source=path, field=field_name)
    return sizes


def _load_solid(data: dict[str, Any], path: Path, shape: str) -> GraspObject:
    name = str(data.get("name", path.stem))
    note = str(data.get("note", ""))
    if shape == "box":
        size = _positive_sizes(require(data, "size", path, "[a, b, c] edge lengths in m"), 3, path, "size")
        mass, inertia = _mass_inertia(data, path, float(np.prod(size)), box_inertia(1.0, size))  # type: ignore[arg-type]
        a, b = size[0] / 2, size[1] / 2
        outline = np.array([[-a, -b], [a, -b], [a, b], [-a, b]])
        return GraspObject(name=name, mass=mass, inertia=inertia, outline=outline, source=path, note=note,
                           shape="box", size=size)
    if shape == "cylinder":
        r = _positive_sizes([require(data, "radius", path, "a radius in m")], 1, path, "radius")[0]
        length = _positive_sizes([require(data, "length", path, "a length in m")], 1, path, "length")[0]
        mass, inertia = _mass_inertia(data, path, float(np.pi * r * r * length), cylinder_inertia(1.0, r, length))
        return GraspObject(name=name, mass=mass, inertia=inertia, outline=None, source=path, note=note,
                           shape="cylinder", size=(r, length))
    # mesh
    import trimesh  # here, not at the top: 0.7 s of import time, needed only for mesh objects

    rel = Path(str(require(data, "file", path, "a mesh file path (relative to the YAML file)")))
    mesh_path = rel if rel.is_absolute() else path.parent / rel
    if not mesh_path.is_file():
        what = "is a directory, not a file" if mesh_path.is_dir() else "not found"
        raise InputFileError(f"mesh file {str(mesh_path)!r} {what}; expected an existing STL/OBJ/PLY file",
                             source=path, field="file")
    try:
        mesh = trimesh.load_mesh(mesh_path, force="mesh")
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise InputFileError(f"cannot read mesh {str(mesh_path)!r}: {exc}", source=path, field="file") from None
    if len(getattr(mesh, "faces", ())) == 0:  # trimesh reads a file it cannot parse as an empty mesh
        raise InputFileError(f"cannot read mesh {str(mesh_path)!r}: no triangles in it; expected an STL/OBJ/PLY "
                             "triangle mesh", source=path, field="file")
    scale = as_float(data.get("scale", 1.0), path, "scale")
    mesh.apply_scale(scale)
    if not mesh.is_watertight or mesh.volume <= 0:
        raise InputFileError("mesh is not a closed solid; expected a watertight mesh to compute its inertia",
                             source=path, field="file")
    com = np.asarray(mesh.center_mass, dtype=float)
    unit = np.asarray(mesh.moment_inertia, dtype=float) / float(mesh.mass)  # trimesh: density 1 -> mass = volume
    mass, inertia = _mass_inertia(data, path, float(mesh.volume), unit)
    if "mass" in data and "inertia" not in data:
        inertia = mass * unit
    return GraspObject(name=name, mass=mass, inertia=inertia, outline=None, source=path, note=note,
                       shape="mesh", mesh_file=mesh_path, mesh_offset=com, size=(scale,))


def load_object(path: GraspObject | str | Path) -> GraspObject:
    """Read an object YAML file (see ``objects/*.yaml`` and ``objects/README.md``), a bundled object
    by name (``"rectangle"``, ``"box"``, ...) or return a loaded :class:`GraspObject` as is.

    Shapes: ``polygon`` (outline, mass, inertia), ``box`` (size), ``cylinder`` (radius, length,
    axis z) and ``mesh`` (file, through trimesh); solids take ``mass`` [kg] with an optional
    ``inertia``, or a ``density`` [kg/m^3] from which both are computed (uniform solid).

    Raises:
        InputFileError: the file is missing or malformed, or a field has a bad value.
    """

    if isinstance(path, GraspObject):
        return path
    path = resolve_data(path, "objects")
    data = load_yaml_mapping(path)
    validate("object", data, path)
    shape = data.get("shape", "polygon")
    if shape not in SHAPES:
        raise InputFileError(f"got {shape!r}; expected one of {', '.join(SHAPES)}", source=path, field="shape")
    if shape != "polygon":
        return _load_solid(data, path, shape)
    mass = as_float(require(data, "mass", path, "a positive mass in kg"), path, "mass")
    inertia = inertia_from_mapping(require(data, "inertia", path, "{ixx, iyy, izz} in kg m^2"), path)
    raw = require(data, "outline", path, "a list of [x, y] vertices in m")
    if not isinstance(raw, list) or len(raw) < 3:
        raise InputFileError("expected a list of at least 3 [x, y] vertices in m", source=path, field="outline")
    outline = np.array([as_vector(v, 2, path, f"outline[{i}]") for i, v in enumerate(raw)])
    try:
        com = polygon_centroid(outline)
    except ValueError as exc:
        raise InputFileError(f"{exc}; expected a simple polygon", source=path, field="outline") from None
    return GraspObject(
        name=str(data.get("name", path.stem)),
        mass=mass,
        inertia=inertia,
        outline=outline - com,
        com_in_drawing=com,
        source=path,
        note=str(data.get("note", "")),
    )
