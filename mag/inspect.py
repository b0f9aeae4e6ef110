"""`mag inspect`: a robot's joints, frames, chain to the tool frame, mass and warnings."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pinocchio as pin

from mag.exceptions import InputFileError, MagError
from mag.ik.select import choose_ik
from mag.robot import Robot, RobotOptions, check_urdf_xml, load_robot_by_name_or_path
from mag.robot_library import urdf_for


def urdf_path_of(spec: str) -> Path:
    """The URDF file behind a path or a robot name."""
    path, entry = urdf_for(spec)
    if entry is None:
        check_urdf_xml(path)
    return path


def urdf_warnings(path: Path) -> list[str]:
    """Parse and validate a URDF with yourdfpy; warnings on inertials, joint kinds and the base.

    Raises:
        InputFileError: yourdfpy cannot parse the file (the message names the element when it can).
    """
    import yourdfpy  # here, not at the top: it pulls in trimesh (0.6 s) and only `mag inspect` needs it

    logging.getLogger("yourdfpy").setLevel(logging.CRITICAL)
    try:
        urdf = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False,
                                  build_collision_scene_graph=False, load_collision_meshes=False)
    except Exception as exc:  # yourdfpy and lxml raise many types
        raise InputFileError(f"yourdfpy cannot parse the URDF: {exc}", source=path) from None
    robot = urdf.robot
    out: list[str] = []
    children = {j.child for j in robot.joints}
    for link in robot.links:
        inertial = link.inertial
        moved = link.name in children
        if inertial is None:
            if moved:
                out.append(f"link {link.name!r} has no <inertial> (massless)")
        elif inertial.mass is not None and inertial.mass == 0.0 and moved:
            out.append(f"link {link.name!r} has zero mass")
    for joint in robot.joints:
        if joint.type == "continuous":
            out.append(f"joint {joint.name!r} is continuous (nq = 2: cos, sin)")
        if joint.type == "floating":
            out.append(f"joint {joint.name!r} is floating: a floating base is not a fixed-base arm")
        if joint.mimic is not None:
            out.append(f"joint {joint.name!r} mimics {joint.mimic.joint!r}: Pinocchio treats it as independent")
        if joint.type in ("revolute", "prismatic") and (joint.limit is None or not joint.limit.effort):
            out.append(f"joint {joint.name!r} has no effort limit: saturation is not checked for it")
    if not urdf.validate():
        out.append("yourdfpy validation reported problems (see its log)")
    return out


def describe(robot: Robot) -> list[str]:
    """Lines describing a loaded robot."""
    m = robot.model
    lines = [f"robot {robot.name} ({robot.source})", f"DoF: nq = {m.nq}, nv = {m.nv}"]
    lines.append(f"{'joint':<28} {'type':<28} {'lower':>9} {'upper':>9} {'effort':>9} {'velocity':>9} {'armature':>9}")
    for j in range(1, m.njoints):
        iq, iv = m.idx_qs[j], m.idx_vs[j]
        lo = m.lowerPositionLimit[iq] if m.nqs[j] == 1 else float("nan")
        hi = m.upperPositionLimit[iq] if m.nqs[j] == 1 else float("nan")
        lines.append(f"{m.names[j]:<28} {m.joints[j].shortname():<28} {lo:>9.4g} {hi:>9.4g} "
                     f"{m.effortLimit[iv]:>9.4g} {m.velocityLimit[iv]:>9.4g} {m.armature[iv]:>9.4g}")
    lines.append("  (limits in rad or m, effort in N m or N, velocity in rad/s or m/s, armature in kg m^2)")
    tool = m.frames[robot.ee_frame_id]
    chain = [str(m.names[j]) for j in m.supports[tool.parentJoint]][1:]
    lines.append(f"tool frame: {robot.ee_frame} on joint {m.names[tool.parentJoint]}")
    lines.append("chain to the tool frame: " + " -> ".join(["universe", *chain, robot.ee_frame]))
    total = sum(m.inertias[j].mass for j in range(1, m.njoints))
    lines.append(f"total moving mass: {total:.4g} kg")
    data = m.createData()
    pin.framesForwardKinematics(m, data, pin.neutral(m))
    p = data.oMf[robot.ee_frame_id].translation
    lines.append(f"tool frame at the neutral configuration: {(np.round(p, 4) + 0.0).tolist()} m")
    try:
        choice = choose_ik(robot)
        lines.append(f"IK: {choice.kind.value} (sidecar ik: {robot.ik.value}): {choice.why}")
    except MagError as exc:
        lines.append(f"IK: none applies: {exc.detail}")
    lines.append("frames: " + ", ".join(f.name for f in m.frames if f.name != "universe"))
    return lines


def inspect_robot(spec: str, options: RobotOptions | None = None) -> str:
    """The `mag inspect` report of a robot given by path or name.

    Raises:
        MagError: unknown name, bad file, unknown frame, floating base.
    """
    path = urdf_path_of(spec)
    warnings = urdf_warnings(path)
    robot = load_robot_by_name_or_path(spec, options)
    lines = describe(robot)
    all_warnings = warnings + robot.warnings
    lines.append("warnings:" if all_warnings else "warnings: none")
    lines += [f"  - {w}" for w in all_warnings]
    return "\n".join(lines)
