"""Grasped objects: mass, inertia about the COM and outline, read from YAML."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mag._yaml import as_float, as_vector, load_yaml_mapping, require
from mag.exceptions import InputFileError

SHAPES = ("polygon",)


def _readonly(a: NDArray[np.float64]) -> NDArray[np.float64]:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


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
    """

    name: str
    mass: float
    inertia: NDArray[np.float64]
    outline: NDArray[np.float64] | None = None
    com_in_drawing: NDArray[np.float64] = field(default_factory=lambda: np.zeros(2))
    source: Path | None = None
    note: str = ""

    def __post_init__(self) -> None:
        """Check mass and inertia and make the arrays read-only."""
        where = self.source or self.name
        if not np.isfinite(self.mass) or self.mass <= 0.0:
            raise InputFileError(f"got {self.mass!r}; expected a positive mass in kg", source=where, field="mass")
        inertia = np.asarray(self.inertia, dtype=float)
        check_inertia(inertia, where, "inertia")
        object.__setattr__(self, "inertia", _readonly(inertia))
        if self.outline is not None:
            object.__setattr__(self, "outline", _readonly(self.outline))
        object.__setattr__(self, "com_in_drawing", _readonly(self.com_in_drawing))


def check_inertia(inertia: NDArray[np.float64], source: object, field_name: str) -> None:
    """Raise unless ``inertia`` is a symmetric positive-definite, physically consistent 3x3 matrix."""
    if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)):
        raise InputFileError("expected a finite 3x3 inertia matrix in kg m^2", source=source, field=field_name)
    if not np.allclose(inertia, inertia.T, atol=1e-12):
        raise InputFileError("expected a symmetric inertia matrix", source=source, field=field_name)
    eig = np.linalg.eigvalsh(inertia)
    if eig[0] <= 0.0:
        raise InputFileError(
            f"principal moments {np.round(eig, 6).tolist()}; expected a positive-definite inertia",
            source=source,
            field=field_name,
        )
    if eig[0] + eig[1] < eig[2] * (1.0 - 1e-9):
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
    if abs(area) < 1e-12:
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


def load_object(path: str | Path) -> GraspObject:
    """Read an object YAML file (see ``objects/*.yaml``).

    Raises:
        InputFileError: the file is missing or malformed, or a field has a bad value.
    """
    path = Path(path)
    data = load_yaml_mapping(path)
    shape = data.get("shape", "polygon")
    if shape not in SHAPES:
        raise InputFileError(f"got {shape!r}; expected one of {', '.join(SHAPES)}", source=path, field="shape")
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
