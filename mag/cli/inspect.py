"""`mag inspect`: a robot's joints, frames, chain to the tool frame, mass and warnings."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pinocchio as pin

from mag.exceptions import InputFileError, MagError
from mag.inputs.robot import IKKind, Robot, RobotOptions, check_urdf_xml, load_robot_by_name_or_path
from mag.inputs.robot_library import urdf_for
from mag.physics.ik.labels import labels_apply
from mag.physics.ik.select import choose_ik


def urdf_path_of(spec: str) -> Path:
    """The URDF file behind a path or a robot name."""
    path, entry = urdf_for(spec)
    if entry is None:
        check_urdf_xml(path)
    return path


SHOWN_PROBLEMS = 3
"""How many of yourdfpy's problems a warning quotes."""


class _Collect(logging.Handler):
    """Keeps the messages logged to it (yourdfpy's warnings), in order, once each."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:  # noqa: D102 - logging hook
        message = record.getMessage().strip()
        if message and message not in self.messages:
            self.messages.append(message)


def _message(error: Exception) -> str:
    """A yourdfpy error's text without its class name and final full stop."""
    text = str(error).strip()
    prefix = f"{type(error).__name__}: "
    return (text[len(prefix):] if text.startswith(prefix) else text).rstrip(".")


def _problems_line(problems: list[str]) -> str:
    """The one warning quoting the first :data:`SHOWN_PROBLEMS` of yourdfpy's problems."""
    shown = "; ".join(problems[:SHOWN_PROBLEMS])
    more = len(problems) - SHOWN_PROBLEMS
    return f"yourdfpy validation reported problems: {shown}" + (f" (and {more} more)" if more > 0 else "")


def urdf_warnings(path: Path) -> list[str]:
    """Parse and validate a URDF with yourdfpy; warnings on inertials, joint kinds, the base and what
    yourdfpy's validation and log report (effort limits are the loaded robot's warnings).

    Raises:
        InputFileError: yourdfpy cannot parse the file (the message names the element when it can).
    """
    import yourdfpy  # here, not at the top: it pulls in trimesh (0.6 s) and only `mag inspect` needs it

    logger = logging.getLogger("yourdfpy")
    collect = _Collect()
    saved = logger.level, logger.propagate
    logger.setLevel(logging.WARNING)
    logger.propagate = False  # to `collect` only, never to stderr
    logger.addHandler(collect)
    problems: list[str] = []
    try:
        try:
            urdf = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False,
                                      build_collision_scene_graph=False, load_collision_meshes=False)
        except Exception as exc:  # yourdfpy and lxml raise many types
            raise InputFileError(f"yourdfpy cannot parse the URDF: {exc}", source=path) from None

        def keep(errors: list[Exception]) -> bool:
            problems.extend(_message(e) for e in errors)
            return not errors

        urdf.validate(validation_fn=keep)
    finally:
        logger.removeHandler(collect)
        logger.setLevel(saved[0])
        logger.propagate = saved[1]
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
    problems = list(dict.fromkeys(problems + collect.messages))
    if problems:
        out.append(_problems_line(problems))
    return out


def describe(robot: Robot) -> list[str]:
    """Lines describing a loaded robot."""
    m = robot.model
    lines = [f"robot {robot.name} ({robot.source})", f"DoF: nq = {m.nq}, nv = {m.nv}"]
    lines.append(f"{'joint':<28} {'type':<28} {'lower':>9} {'upper':>9} {'effort':>9} {'velocity':>9} {'armature':>9}")
    for j in range(1, m.njoints):
        iq, iv = m.idx_qs[j], m.idx_vs[j]
        lo = f"{m.lowerPositionLimit[iq]:>9.4g}" if m.nqs[j] == 1 else f"{'none':>9}"  # continuous: (cos, sin)
        hi = f"{m.upperPositionLimit[iq]:>9.4g}" if m.nqs[j] == 1 else f"{'none':>9}"
        lines.append(f"{m.names[j]:<28} {m.joints[j].shortname():<28} {lo} {hi} "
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
    lines.append(gripper_line(robot))
    try:
        choice = choose_ik(robot)
        lines.append(f"IK: {choice.kind.value} (sidecar ik: {robot.ik.value}): {choice.why}")
        lines.append("branch names: " + branch_naming(robot, choice.kind))
    except MagError as exc:
        lines.append(f"IK: none applies: {exc.detail}")
    lines.append("frames: " + ", ".join(f.name for f in m.frames if f.name != "universe"))
    return lines


def branch_naming(robot: Robot, kind: IKKind) -> str:
    """How the arm's branches are named (docs/method.md#branch-labels), one line."""
    if kind is IKKind.ANALYTIC_3R:
        return "positive, negative (the sign of the elbow angle)"
    if not labels_apply(robot.model):
        return "b1, b2, ... per candidate (posture labels need six or more revolute joints)"
    held = " and the held joint's value in rad (e.g. RUN@+0.52)" if robot.nv > 6 else ""
    return (f"posture labels, the same on every candidate: shoulder R/L, elbow U/D, wrist N/F (e.g. RUN){held}; "
            "spatial tasks")


def gripper_line(robot: Robot) -> str:
    """One line on the gripper (docs/method.md#the-gripper) and the mount plane."""
    mount = "the plane z = 0 of the base is an obstacle" if robot.mount != "none" else "no mount plane"
    g = robot.gripper
    if g is None:
        return f"gripper: none (a bare flange: collisions only); {mount}"
    axis = (np.round(g.tool_axis, 4) + 0.0).tolist()
    moved = "" if not g.moved else \
        f" (the hand's frame at {(np.round(g.frame_p, 4) + 0.0).tolist()} m in the tool frame)"
    fingers = ", ".join(g.finger_joints) or "none"
    return (f"gripper: opening {g.opening[0]:g} .. {g.opening[1]:g} m along {axis} (tool frame){moved}, finger depth "
            f"{g.finger_depth:g} m, margin {g.margin:g} m, locked joints: {fingers} (opened for the checks), "
            f"touch links: {', '.join(g.touch_links) or 'none'}; {mount}")


def inspect_robot(spec: str, options: RobotOptions | None = None) -> str:
    """The `mag inspect` report of a robot given by path or name.

    Raises:
        MagError: unknown name, bad file, unknown frame, floating base.
    """
    path = urdf_path_of(spec)
    warnings = urdf_warnings(path)
    robot = load_robot_by_name_or_path(spec, options)
    lines = describe(robot)
    all_warnings = list(dict.fromkeys(warnings + robot.warnings))  # each once, in order
    lines.append("warnings:" if all_warnings else "warnings: none")
    lines += [f"  - {w}" for w in all_warnings]
    return "\n".join(lines)
