"""Named robots: the bundled paper arm and the fixed-base arms shipped by example-robot-data (offline).

Not listed: ``so100`` (Pinocchio's buildReducedModel rejects its duplicated frame name
"gripper"), and the legged, humanoid and flying models (floating bases).
"""

from __future__ import annotations

import importlib.metadata
from dataclasses import dataclass
from pathlib import Path

from mag.exceptions import UsageError
from mag.inputs.data import data_root, resolve


@dataclass(frozen=True)
class NamedRobot:
    """Where a named robot's URDF lives and how to use it.

    Attributes:
        name: Short name (``panda``, ``ur5``, ...).
        relative: URDF path relative to example-robot-data's ``robots/`` folder (or to mag's data).
        ee_frame: Default tool frame.
        bundled: True for robots shipped in mag's own ``robots/`` folder.
        settings: mag's sidecar for a robot whose URDF has none beside it (relative to mag's data), or None.
    """

    name: str
    relative: str
    ee_frame: str
    bundled: bool = False
    settings: str | None = None


NAMED_ROBOTS: dict[str, NamedRobot] = {r.name: r for r in (
    NamedRobot("planar_3r", "robots/planar_3r.urdf", "ee", bundled=True),
    NamedRobot("panda", "panda_description/urdf/panda.urdf", "panda_hand_tcp", settings="robots/named/panda.yaml"),
    NamedRobot("ur3", "ur_description/urdf/ur3_robot.urdf", "tool0"),
    NamedRobot("ur5", "ur_description/urdf/ur5_robot.urdf", "tool0"),
    NamedRobot("ur10", "ur_description/urdf/ur10_robot.urdf", "tool0"),
    NamedRobot("ur3_limited", "ur_description/urdf/ur3_joint_limited_robot.urdf", "tool0"),
    NamedRobot("ur5_limited", "ur_description/urdf/ur5_joint_limited_robot.urdf", "tool0"),
    NamedRobot("ur10_limited", "ur_description/urdf/ur10_joint_limited_robot.urdf", "tool0"),
    NamedRobot("xarm7", "xarm_description/urdf/xarm7.urdf", "link_eef"),
    NamedRobot("kinova", "kinova_description/robots/kinova.urdf", "j2s6s200_end_effector"),
    NamedRobot("z1", "z1_description/urdf/z1.urdf", "link06"),
    NamedRobot("so101", "so_arm_description/urdf/so101.urdf", "gripper_frame_link"),
    NamedRobot("talos_left_arm", "talos_data/robots/talos_left_arm.urdf", "gripper_left_base_link"),
    NamedRobot("double_pendulum", "double_pendulum_description/urdf/double_pendulum.urdf", "link2"),
    NamedRobot("twodof", "asr_twodof_description/urdf/TwoDofs.urdf", "Tip"),
    NamedRobot("finger_edu", "finger_edu_description/robots/finger_edu.urdf", "finger_tip_link"),
)}


def example_robot_data_root() -> Path | None:
    """The installed example-robot-data ``robots/`` folder, found offline from the package's files."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        return None
    for rel in ("cmeel.prefix/share/example-robot-data/robots", "share/example-robot-data/robots"):
        root = Path(str(dist.locate_file(rel)))
        if root.is_dir():
            return root
    for f in dist.files or []:
        if str(f).endswith(".urdf") and "/robots/" in str(f):
            path = Path(str(dist.locate_file(f)))
            parts = path.parts
            return Path(*parts[: len(parts) - 1 - parts[::-1].index("robots")])
    return None


def urdf_for(spec: str | Path) -> tuple[Path, NamedRobot | None]:
    """The URDF behind ``spec`` and its named-robot record (None for a path).

    ``spec`` is a path when it exists (relative to the working directory, then to mag's data),
    ends in ``.urdf`` or contains a ``/``; otherwise it is a robot name.
    """
    path = resolve(spec)
    if path.is_file() or str(spec).lower().endswith(".urdf") or "/" in str(spec):
        return path, None
    return resolve_named_robot(str(spec))


def resolve_named_robot(name: str) -> tuple[Path, NamedRobot]:
    """URDF path and record of a named robot.

    Raises:
        UsageError: unknown name (the message lists the valid names) or example-robot-data missing.
    """
    key = name.strip().lower()
    if key not in NAMED_ROBOTS:
        raise UsageError(f"unknown robot {name!r}; expected a URDF path or one of: {', '.join(NAMED_ROBOTS)}",
                         field="robot")
    entry = NAMED_ROBOTS[key]
    if entry.bundled:
        return data_root() / entry.relative, entry
    root = example_robot_data_root()
    if root is None:
        raise UsageError("example-robot-data is not installed; expected `pip install example-robot-data`",
                         field="robot")
    path = root / entry.relative
    if not path.is_file():
        raise UsageError(f"{path} is missing from the installed example-robot-data", field="robot")
    return path, entry
