"""A parallel gripper on the tool frame: opening range, closing axis, finger depth, fingers and touch links.

Read from a robot sidecar's ``gripper:`` block (the named ``panda`` gets the Franka hand from
``robots/named/panda.yaml``). Lengths in metres, directions in the tool frame (docs/method.md#the-gripper).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mag._arrays import readonly
from mag.exceptions import ModelError, UsageError

OPENING_TOLERANCE = 1e-9
"""[m] A chord up to this much wider than the full opening still fits (the boundary is holdable)."""


@dataclass(frozen=True)
class Gripper:
    """A parallel gripper.

    Attributes:
        opening: (min, max) distance between the finger pads [m].
        closing_axis: (3,) unit direction the fingers close along, in the tool frame.
        finger_depth: How far mag's default candidates put the tool point inside the object's surface [m],
            so that the fingers straddle it.
        finger_joints: The fingers' prismatic joints (locked, off the chain); each moves opening / their number.
        touch_links: Links that may touch the held object (the fingers); the others are checked against it.
        margin: Opening beyond the object's chord while holding [m] (capped at the full opening).
        frame_R, frame_p: The frame these values are given in (the hand's: the sidecar's tool frame), in the tool
            frame: (3, 3) rotation and (3,) origin [m]; identity unless the tool frame was moved from it (a
            ``--tcp`` or ``--ee-frame`` of the caller's, :meth:`in_tool`). The closing axis and the point the
            fingers close about are then :attr:`tool_axis` and ``frame_p`` in the tool frame.
    """

    opening: tuple[float, float]
    closing_axis: NDArray[np.float64]
    finger_depth: float = 0.0
    finger_joints: tuple[str, ...] = ()
    touch_links: tuple[str, ...] = ()
    margin: float = 0.01
    frame_R: NDArray[np.float64] = field(default_factory=lambda: np.eye(3))
    frame_p: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        """Normalise the closing axis (read-only); each finger joint once.

        Raises:
            UsageError: a finger joint named twice (the other finger would stay shut).
        """
        axis = np.asarray(self.closing_axis, dtype=float).reshape(3)
        object.__setattr__(self, "closing_axis", readonly(axis / np.linalg.norm(axis)))
        object.__setattr__(self, "frame_R", readonly(np.asarray(self.frame_R, dtype=float).reshape(3, 3)))
        object.__setattr__(self, "frame_p", readonly(np.asarray(self.frame_p, dtype=float).reshape(3)))
        twice = sorted({j for j in self.finger_joints if self.finger_joints.count(j) > 1})
        if twice:
            raise UsageError(f"{', '.join(map(repr, twice))} named twice; expected each finger joint once",
                             field="gripper.finger_joints")

    @property
    def tool_axis(self) -> NDArray[np.float64]:
        """(3,) the closing axis in the tool frame."""
        return np.asarray(self.frame_R @ self.closing_axis)

    @property
    def tool_approach(self) -> NDArray[np.float64]:
        """(3,) the hand's approach axis (z of the frame the gripper is given in) in the tool frame."""
        return np.asarray(self.frame_R[:, 2])

    @property
    def moved(self) -> bool:
        """True when the tool frame is not the frame the gripper is given in (:attr:`frame_R`, :attr:`frame_p`)."""
        return not (np.allclose(self.frame_R, np.eye(3), rtol=0.0, atol=1e-12)
                    and np.allclose(self.frame_p, 0.0, rtol=0.0, atol=1e-12))

    def in_tool(self, R: NDArray[np.float64], p: NDArray[np.float64]) -> Gripper:
        """This gripper with its frame at rotation ``R`` (3, 3) and origin ``p`` (3,) [m] in the tool frame."""
        return replace(self, frame_R=np.asarray(R, dtype=float), frame_p=np.asarray(p, dtype=float))

    @property
    def has_opening(self) -> bool:
        """False for a gripper that cannot open (a bare flange: collisions only)."""
        return self.opening[1] > 0.0

    def fits(self, chord: float) -> bool:
        """True when a chord [m] fits between the fingers: min opening <= chord <= max opening (+ tolerance)."""
        return self.opening[0] - OPENING_TOLERANCE <= chord <= self.opening[1] + OPENING_TOLERANCE

    def holding_opening(self, chord: float) -> float:
        """The opening while holding a chord [m]: the chord plus the margin, at most the full opening."""
        return float(min(max(chord + self.margin, self.opening[0]), self.opening[1]))


DEFAULT_ROLLS = 4
"""Rolls about the approach axis of mag's default candidates for an arm with an opening gripper (every 90
degrees: a box's thin side lies along the closing axis in one of them); 1 for a bare flange."""


def check_finger_travel(name: str, need: float, fingers: int, limits: tuple[float, float],
                        where: Path | str | None) -> None:
    """A finger joint must reach ``need`` [m] (the full opening's share: mag opens each finger from 0 along +axis).

    Raises:
        ModelError: limits that do not cover [0, need] (``where``: the file of the gripper block, or the URDF).
    """
    lo, hi = limits
    if not lo < hi or (lo <= 1e-9 and need <= hi + 1e-9):  # lo == hi: limits not given
        return
    advice = (f"an opening of at most {fingers * hi:g} m" if lo <= 1e-9 and hi > 0.0 else
              "finger joints that open from 0 towards positive values (mag opens each finger by the opening / "
              f"{fingers} along its axis)")
    raise ModelError(f"the fingers open to {need * fingers:g} m: finger joint {name!r} would move from 0 to "
                     f"{need:g} m, outside its limits [{lo:g}, {hi:g}] [m]; expected {advice}", source=where,
                     field="gripper.opening")


def default_rolls(gripper: Gripper | None) -> int:
    """:data:`DEFAULT_ROLLS` for a gripper that opens, else 1."""
    return DEFAULT_ROLLS if gripper is not None and gripper.has_opening else 1


def finger_depth(gripper: Gripper | None) -> float:
    """How far mag's default candidates put the tool point inside the surface [m] (0 without a gripper)."""
    return 0.0 if gripper is None else gripper.finger_depth


def gripper_from_mapping(data: dict[str, Any], source: Path | str | None = None) -> Gripper:
    """A :class:`Gripper` from a sidecar's validated ``gripper:`` mapping."""
    del source  # validated by the sidecar schema already
    return Gripper(
        opening=(float(data["opening"][0]), float(data["opening"][1])),
        closing_axis=np.asarray(data["closing_axis"], dtype=float),
        finger_depth=float(data.get("finger_depth", 0.0)),
        finger_joints=tuple(str(j) for j in data.get("finger_joints", ())),
        touch_links=tuple(str(n) for n in data.get("touch_links", ())),
        margin=float(data.get("margin", 0.01)),
    )


__all__ = ["DEFAULT_ROLLS", "OPENING_TOLERANCE", "Gripper", "default_rolls", "finger_depth", "gripper_from_mapping"]
