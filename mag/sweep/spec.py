"""The sweep file: lists of robots, objects, tasks, weights, bases and Lc, and the jobs they make.

Every error names the sweep file and the field (``robots[1].armature``, ``combinations[0].task``).
A job id is a hash of the job's resolved inputs: the bytes of every file it reads (the URDF, sidecar, SRDF and
collision meshes, the object and task files and the meshes and trajectories they name), the robot
overrides, base, weights, Lc, its keys and the mag version, so an edited input file gives a new id.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mag
from mag.exceptions import InputFileError, MagError
from mag.feasibility.collisions import arm_collisions
from mag.inputs._yaml import as_float, as_vector, load_yaml_mapping
from mag.inputs.data import data_root, resolve
from mag.inputs.pose import ORIENTATION_KEYS, POSITION_KEYS, Pose, read_pose
from mag.inputs.robot import (
    SIDECAR_FIELDS,
    Robot,
    RobotOptions,
    load_robot_by_name_or_path,
    option_key,
    options_from_mapping,
    sidecar_path,
)
from mag.inputs.robot_library import urdf_for
from mag.inputs.weights import parse_weights
from mag.physics.ik.select import choose_ik
from mag.scoring.indices import LcOption

TOP_FIELDS = ("name", "robots", "objects", "tasks", "weights", "bases", "lc", "combinations", "reject_saturated")
ROBOT_FIELDS = ("robot", "name", *SIDECAR_FIELDS)
FILE_FIELDS = ("path", "name")
COMBO_FIELDS = ("robot", "object", "task", "weights", "base", "lc")
DEFAULT_BASE = "default"
"""Key of the base entry used when the sweep lists no ``bases``: the robot's own (sidecar) base."""


@dataclass(frozen=True)
class Job:
    """One combination to evaluate, everything a worker needs (picklable, no loaded models).

    Attributes:
        job_id: Stable id (16 hex digits of a SHA-256, see the module docstring).
        robot, object, task, weights, base, lc: The job's keys (labels of the sweep's entries).
        robot_spec: Robot name or URDF path. robot_options: Overrides (sidecar fields, base pose).
        object_path, task_path: Input files.
        weights_value: (W1, W2, W3). lc_value: Lc in [m] or ``"unit"``.
        reject_saturated: Make saturated pairs infeasible.
        digests: (path, sha256) of every file read, checked again by the worker.
    """

    job_id: str
    robot: str
    object: str
    task: str
    weights: str
    base: str
    lc: str
    robot_spec: str
    robot_options: RobotOptions
    object_path: str
    task_path: str
    weights_value: tuple[float, float, float]
    lc_value: LcOption
    reject_saturated: bool
    digests: tuple[tuple[str, str], ...]

    def keys(self) -> dict[str, str]:
        """The job's keys, column name -> label."""
        return {"robot": self.robot, "object": self.object, "task": self.task, "weights": self.weights,
                "base": self.base, "lc": self.lc}


@dataclass(frozen=True)
class Sweep:
    """A parsed sweep file: its name, source and jobs (in file order)."""

    name: str
    source: Path
    jobs: tuple[Job, ...]


def file_digest(path: str | Path) -> str:
    """SHA-256 of a file's bytes, hex."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _fail(path: Path, field: str, message: str) -> InputFileError:
    return InputFileError(message, source=path, field=field)


def _check_keys(entry: dict[str, Any], allowed: tuple[str, ...], path: Path, field: str) -> None:
    for key in entry:
        if key not in allowed:
            raise _fail(path, f"{field}.{key}" if field else str(key),
                        f"unknown field; expected one of {', '.join(allowed)}")


def _as_list(data: dict[str, Any], key: str, path: Path, required: bool) -> list[Any]:
    if key not in data or data[key] is None:
        if required:
            raise _fail(path, key, "missing; expected a non-empty list")
        return []
    value = data[key]
    if not isinstance(value, list):
        value = [value]
    if not value:
        raise _fail(path, key, "empty; expected a non-empty list")
    return value


def _find_file(raw: Any, sweep: Path, field: str, folder: str) -> Path:
    """A sweep entry's file: relative to the sweep file, else the working directory or mag's data, else
    a bundled ``<folder>/<name>.yaml`` for a bare name (``l_shape``, ``paper_line``)."""
    if not isinstance(raw, str) or not raw.strip():
        raise _fail(sweep, field, f"got {raw!r}; expected a file path")
    p = Path(raw)
    candidates = [sweep.parent / p, resolve(p)]
    if not p.suffix and "/" not in raw:
        candidates.append(data_root() / folder / f"{raw}.yaml")
    for c in candidates:
        if c.is_file():
            return c.resolve()
    raise _fail(sweep, field, f"file {raw!r} not found (relative to {sweep.parent} or the working directory); "
                f"expected an existing {folder[:-1]} YAML")


def _label(raw: Any, path: Path, field: str) -> str:
    if not isinstance(raw, (str, int, float)) or isinstance(raw, bool) or not str(raw).strip():
        raise _fail(path, field, f"got {raw!r}; expected a non-empty name")
    return str(raw).strip()


def _unique(labels: list[str], path: Path, key: str) -> None:
    seen: dict[str, int] = {}
    for i, lab in enumerate(labels):
        if lab in seen:
            raise _fail(path, f"{key}[{i}]", f"name {lab!r} is also used by {key}[{seen[lab]}]; expected unique "
                        "names (add name: to one of them)")
        seen[lab] = i


@dataclass(frozen=True)
class _RobotEntry:
    label: str
    spec: str
    options: RobotOptions
    files: tuple[Path, ...]
    overrides: dict[str, Any]


def _robot(raw: Any, i: int, path: Path) -> _RobotEntry:

    field = f"robots[{i}]"
    entry = {"robot": raw} if isinstance(raw, str) else raw
    if not isinstance(entry, dict):
        raise _fail(path, field, f"got {raw!r}; expected a robot name, a URDF path or a mapping with robot:")
    _check_keys(entry, ROBOT_FIELDS, path, field)
    spec = entry.get("robot")
    if not isinstance(spec, str) or not spec.strip():
        raise _fail(path, f"{field}.robot", f"got {spec!r}; expected a robot name or a URDF path")
    local = path.parent / spec
    if local.is_file():
        spec = str(local.resolve())
    try:
        urdf, named = urdf_for(spec)
    except MagError as exc:
        raise _fail(path, f"{field}.robot", exc.detail) from None
    if not urdf.is_file():
        raise _fail(path, f"{field}.robot", f"file {spec!r} not found; expected a URDF path or a robot name")
    if named is None:
        spec = str(urdf.resolve())
    overrides = {k: v for k, v in entry.items() if k not in ("robot", "name")}
    try:
        options = options_from_mapping(overrides, path)
    except InputFileError as exc:
        raise _fail(path, f"{field}.{exc.field}" if exc.field else field, exc.detail) from None
    robot = _check_loads(spec, options, overrides, path, field)
    files = [urdf.resolve()]
    if sidecar_path(urdf).is_file():
        files.append(sidecar_path(urdf).resolve())
    files += _robot_files_read(robot)
    label = _label(entry["name"], path, f"{field}.name") if "name" in entry else \
        (named.name if named is not None else urdf.stem)
    return _RobotEntry(label, spec, options, tuple(files), overrides)


def _check_loads(spec: str, options: RobotOptions, overrides: dict[str, Any], path: Path, field: str) -> Robot:
    """Load the robot once with the entry's overrides, so that a value the robot refuses (a joint it has not, a
    lock outside its limits, an unknown frame, an IK solver the chain does not allow, fingers that cannot open as
    far as the gripper says) is this file's ``robots[i].<field>`` before any job runs; the
    URDF's and the sidecar's own faults keep naming their file."""
    try:
        robot = load_robot_by_name_or_path(spec, options)
        choose_ik(robot)  # an ik: the chain does not allow, too
        return robot
    except MagError as exc:
        key = option_key(exc.field, overrides)
        if key is None:
            raise
        sub = exc.field if exc.field and exc.field.startswith((f"{key}.", f"{key}[")) else key  # gripper.opening
        raise _fail(path, f"{field}.{sub}", exc.detail) from None


def _robot_files_read(robot: Robot) -> list[Path]:
    """The files a job reads for ``robot`` besides its URDF and sidecar: its SRDF and its collision meshes (their
    edits must give new job ids, as the URDF's do); none where they cannot be read now (the job says why)."""
    files = [Path(robot.srdf)] if robot.srdf is not None else []
    try:
        arm = arm_collisions(robot)
    except MagError:
        return [f.resolve() for f in files if f.is_file()]
    files += [Path(arm.srdf)] if arm.srdf is not None else []  # the one used: the sidecar's, or the one shipped
    files += [Path(str(go.meshPath)) for go in arm.geom_model.geometryObjects if str(go.meshPath)]
    return sorted({f.resolve() for f in files if f.is_file()})


def _files_read(file: Path, kind: str) -> list[Path]:
    """The files a job reads through an object or task file (``kind``): a mesh object's mesh; a task's trajectory
    file and its mesh obstacles. Their edits must give new job ids, as the YAML's own do (a resume kept the stale
    results); none where the file cannot be loaded now (the job says why)."""
    try:
        if kind == "objects":
            mesh = mag.load_object(file).mesh_file
            found = [] if mesh is None else [Path(mesh)]
        else:
            task = mag.load_task(file)
            source = getattr(task, "source", None)
            found = [Path(source)] if source is not None and Path(source).resolve() != file.resolve() else []
            found += [Path(o.mesh) for o in getattr(task, "environment", ()) if o.mesh is not None]
    except MagError:
        return []
    return sorted({f.resolve() for f in found if f.is_file()})


def _file_entry(raw: Any, i: int, path: Path, key: str, folder: str) -> tuple[str, Path]:
    field = f"{key}[{i}]"
    entry = {"path": raw} if isinstance(raw, str) else raw
    if not isinstance(entry, dict):
        raise _fail(path, field, f"got {raw!r}; expected a file path or a mapping with path: and name:")
    _check_keys(entry, FILE_FIELDS, path, field)
    file = _find_file(entry.get("path"), path, f"{field}.path" if isinstance(raw, dict) else field, folder)
    label = _label(entry["name"], path, f"{field}.name") if "name" in entry else file.stem
    return label, file


def _weights(raw: Any, i: int, path: Path) -> tuple[str, tuple[float, float, float]]:
    field = f"weights[{i}]"
    if isinstance(raw, list):
        values = as_vector(raw, 3, path, field)
        label = ",".join(f"{v:g}" for v in values)
        spec: Any = tuple(float(v) for v in values)
    elif isinstance(raw, str):
        label, spec = raw.strip().lower().replace(" ", ""), raw
    else:
        raise _fail(path, field, f"got {raw!r}; expected a preset (default, static, kinematic, dynamic), "
                    "'W1,W2,W3' or [W1, W2, W3]")
    try:
        w = parse_weights(spec)
    except MagError as exc:
        raise _fail(path, field, exc.detail) from None
    return label, w.as_tuple()


def _base(raw: Any, i: int, path: Path) -> tuple[str, Pose | None]:
    """A base entry: ``name`` and a pose (``xyz`` [m], ``rpy`` [rad], ... as in a robot sidecar's ``base``)."""
    field = f"bases[{i}]"
    if not isinstance(raw, dict):
        raise _fail(path, field, f"got {raw!r}; expected a mapping {{name, xyz: [m], rpy: [rad]}}")
    for key in raw:
        if key != "name" and key not in (*POSITION_KEYS, *ORIENTATION_KEYS, "matrix"):
            raise _fail(path, f"{field}.{key}", "unknown field; expected one of name, "
                        f"{', '.join((*POSITION_KEYS, *ORIENTATION_KEYS, 'matrix'))}")
    pose = read_pose({k: v for k, v in raw.items() if k != "name"}, path, field)
    label = _label(raw["name"], path, f"{field}.name") if "name" in raw else f"base{i}"
    return label, pose


def _lc(raw: Any, i: int, path: Path) -> tuple[str, LcOption]:
    field = f"lc[{i}]"
    if isinstance(raw, str) and raw.strip().lower() == "unit":
        return "unit", "unit"
    value = as_float(raw, path, field, "a positive length in m or 'unit'")
    if value <= 0:
        raise _fail(path, field, f"got {raw!r}; expected a positive length in m or 'unit'")
    return f"{value:g}", value


def _job_id(payload: dict[str, Any]) -> str:
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def load_sweep(path: str | Path) -> Sweep:
    """Read a sweep YAML file into its jobs (docs/cli.md, "Sweeps", for the schema).

    Raises:
        InputFileError: the file is missing or malformed, a field is unknown or has a bad value, an
            entry's file is missing, two entries share a name, or a combination names an unknown entry.
    """

    path = resolve(path)
    data = load_yaml_mapping(path)
    _check_keys(data, TOP_FIELDS, path, "")
    robots = [_robot(r, i, path) for i, r in enumerate(_as_list(data, "robots", path, True))]
    objects = [_file_entry(o, i, path, "objects", "objects") for i, o in enumerate(_as_list(data, "objects", path,
                                                                                             True))]
    tasks = [_file_entry(t, i, path, "tasks", "tasks") for i, t in enumerate(_as_list(data, "tasks", path, True))]
    weights = [_weights(w, i, path) for i, w in enumerate(_as_list(data, "weights", path, False) or ["default"])]
    bases = [_base(b, i, path) for i, b in enumerate(_as_list(data, "bases", path, False))] or \
        [(DEFAULT_BASE, None)]
    lcs = [_lc(v, i, path) for i, v in enumerate(_as_list(data, "lc", path, False) or [1.0])]
    for key, labels in (("robots", [r.label for r in robots]), ("objects", [o[0] for o in objects]),
                        ("tasks", [t[0] for t in tasks]), ("weights", [w[0] for w in weights]),
                        ("bases", [b[0] for b in bases]), ("lc", [c[0] for c in lcs])):
        _unique(labels, path, key)
    reject = data.get("reject_saturated", False)
    if not isinstance(reject, bool):
        raise _fail(path, "reject_saturated", f"got {reject!r}; expected true or false")
    axes: dict[str, list[Any]] = {"robot": robots, "object": objects, "task": tasks, "weights": weights,
                                  "base": bases, "lc": lcs}
    combos = _combinations(data.get("combinations", "product"), axes, path)

    version = mag.__version__
    read = {(f, kind): _files_read(f, kind) for kind, entries in (("objects", objects), ("tasks", tasks))
            for _, f in entries}
    jobs = []
    seen: dict[str, int] = {}
    for n, (r, (olab, ofile), (tlab, tfile), (wlab, wval), (blab, base), (clab, cval)) in enumerate(combos):
        options = r.options if base is None else dataclasses.replace(r.options, base=base)
        base_key = None if base is None else [base.position.tolist(), base.rotation.tolist()]
        files = (*r.files, ofile, *read[ofile, "objects"], tfile, *read[tfile, "tasks"])
        digests = tuple((str(f), file_digest(f)) for f in files)
        keys = {"robot": r.label, "object": olab, "task": tlab, "weights": wlab, "base": blab, "lc": clab}
        job_id = _job_id({"mag": version, "keys": keys, "robot": r.spec if not Path(r.spec).is_absolute() else "",
                          "overrides": r.overrides, "base": base_key, "files": [d for _, d in digests],
                          "weights": wval, "lc": cval, "reject_saturated": reject})
        if job_id in seen:
            raise _fail(path, "combinations", f"combination {n} repeats combination {seen[job_id]} ({keys}); "
                        "expected each combination once")
        seen[job_id] = n
        jobs.append(Job(job_id=job_id, robot_spec=r.spec, robot_options=options, object_path=str(ofile),
                        task_path=str(tfile), weights_value=wval, lc_value=cval, reject_saturated=reject,
                        digests=digests, **keys))
    name = _label(data["name"], path, "name") if "name" in data else path.stem
    return Sweep(name=name, source=path, jobs=tuple(jobs))


def _combinations(raw: Any, axes: dict[str, list[Any]], path: Path) -> list[tuple[Any, ...]]:
    """The full product (``combinations: product``, the default) or an explicit list of mappings that
    name one entry per axis (axes with a single entry may be left out)."""
    order = list(axes.values())
    if raw == "product":
        return list(itertools.product(*order))
    if not isinstance(raw, list) or not raw:
        raise _fail(path, "combinations", f"got {raw!r}; expected 'product' or a list of mappings "
                    f"{{{', '.join(COMBO_FIELDS)}}}")
    label_of = {"robot": lambda e: e.label, "object": lambda e: e[0], "task": lambda e: e[0],
                "weights": lambda e: e[0], "base": lambda e: e[0], "lc": lambda e: e[0]}
    plural = {"robot": "robots", "object": "objects", "task": "tasks", "weights": "weights", "base": "bases",
              "lc": "lc"}
    out = []
    for i, combo in enumerate(raw):
        field = f"combinations[{i}]"
        if not isinstance(combo, dict):
            raise _fail(path, field, f"got {combo!r}; expected a mapping {{{', '.join(COMBO_FIELDS)}}}")
        _check_keys(combo, COMBO_FIELDS, path, field)
        picked = []
        for axis, entries in axes.items():
            by_label = {label_of[axis](e): e for e in entries}
            if axis not in combo:
                if len(entries) > 1:
                    raise _fail(path, f"{field}.{axis}", f"missing; expected one of {', '.join(by_label)} (the "
                                f"sweep lists several {plural[axis]})")
                picked.append(entries[0])
                continue
            value = combo[axis]
            key = f"{value:g}" if axis == "lc" and isinstance(value, (int, float)) else str(value).strip()
            if axis == "weights":
                key = key.lower().replace(" ", "")
            if key not in by_label:
                raise _fail(path, f"{field}.{axis}", f"got {value!r}; expected one of {', '.join(by_label)}")
            picked.append(by_label[key])
        out.append(tuple(picked))
    return out
