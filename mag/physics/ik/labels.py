"""Branch labels from the arm's posture: shoulder, elbow and wrist, the same on every candidate.

For an arm of n >= 6 revolute joints (world frame, Pinocchio forward kinematics at the branch's
start ``q[0]``), with joint origins ``o_j`` and axes ``z_j`` (docs/method.md#branch-labels):

- shoulder ``R``/``L``: the wrist point ``w`` lies on the ``+(z_2 x z_1)`` side of joint 1's axis
  (``(w - o_1) . (z_2 x z_1) > 0``) or not (the arm reaches forward or over its base);
- elbow ``U``/``D``: the elbow point ``e = o_m`` (``m = ceil(n / 2)``: joint 3 of a 6R arm, 4 of a 7R
  arm) lies above the line from the shoulder ``o_2`` to ``w`` along joint 1's axis, or below;
- wrist ``N``/``F``: the wrist bends one way or the other, ``(z_n-2 x z_n) . z_n-1 > 0`` (no flip)
  or ``< 0`` (flip).

The wrist point is the point of axis ``n - 2`` nearest axis ``n - 1`` (the wrist centre of a
spherical wrist), or ``o_n-2`` where they are parallel. A sign within 1e-9 of zero (a singular
posture) is written ``0``. A 7R arm with a held joint adds its value: ``RUN@+0.52`` (rad). Two
branches of one candidate with one label (an arm these signs do not separate) get ``#2``, ``#3``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag.physics.ik.axes import joint_axis

LETTERS = (("L", "R"), ("D", "U"), ("F", "N"))
"""Per sign (shoulder, elbow, wrist): the letter for negative and for positive."""

ZERO = 1e-9
"""A sign value within this of zero [m or 1] is written ``0`` (a singular posture)."""


def _axis_points(model: pin.Model, data: pin.Data) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(n, 3) world origins and unit axes of the model's joints (after forward kinematics)."""
    origins, axes = [], []
    for j in range(1, model.njoints):
        M = data.oMi[j]
        local = joint_axis(model.joints[j])
        origins.append(np.asarray(M.translation))
        axes.append(np.asarray(M.rotation) @ (local if local is not None else np.array([0.0, 0.0, 1.0])))
    return np.array(origins), np.array(axes)


def _nearest_on_axis(p1: NDArray[np.float64], d1: NDArray[np.float64], p2: NDArray[np.float64],
                     d2: NDArray[np.float64]) -> NDArray[np.float64]:
    """The point of line (p1, d1) nearest line (p2, d2); p1 where they are parallel."""
    w = p1 - p2
    b = float(d1 @ d2)
    denom = 1.0 - b * b
    if denom < 1e-12:
        return p1
    s = (b * float(d2 @ w) - float(d1 @ w)) / denom
    return p1 + s * d1


def posture_signs(model: pin.Model, data: pin.Data, q: NDArray[np.float64]) -> tuple[float, float, float]:
    """Shoulder, elbow and wrist sign values (module docstring) of configuration ``q``."""
    pin.forwardKinematics(model, data, q)
    o, z = _axis_points(model, data)
    n = len(o)
    w = _nearest_on_axis(o[n - 3], z[n - 3], o[n - 2], z[n - 2])
    shoulder = float((w - o[0]) @ np.cross(z[1], z[0]))
    s, e = o[1], o[math.ceil(n / 2) - 1]
    line = w - s
    u = line / max(float(np.linalg.norm(line)), 1e-300)
    off = (e - s) - float((e - s) @ u) * u
    elbow = float(off @ z[0])
    wrist = float(np.cross(z[n - 3], z[n - 1]) @ z[n - 2])
    return shoulder, elbow, wrist


def posture_label(model: pin.Model, data: pin.Data, q: NDArray[np.float64]) -> str:
    """The three letters of ``q``'s posture, e.g. ``RUN``."""
    return "".join("0" if abs(v) < ZERO else pair[v > 0]
                   for v, pair in zip(posture_signs(model, data, q), LETTERS, strict=True))


def labels_apply(model: pin.Model) -> bool:
    """True for arms the labels describe: at least six joints, every one a 1-DoF revolute joint."""
    kinds = [model.joints[j].shortname() for j in range(1, model.njoints)]
    return len(kinds) >= 6 and all(k.startswith("JointModelR") for k in kinds) and model.nv == len(kinds)


def _label(model: pin.Model, data: pin.Data, q: NDArray[np.float64], held: Sequence[int]) -> str:
    """The posture label of ``q`` with the values of its held joints (velocity indices ``held``) appended."""
    label = posture_label(model, data, q)
    for v in held:
        j = int(np.flatnonzero(np.array(model.idx_vs[1:]) == v)[0]) + 1  # the joint of velocity index v
        i = model.idx_qs[j]
        value = math.atan2(q[i + 1], q[i]) if model.nqs[j] == 2 else float(q[i])
        label += f"@{value:+.2f}"
    return label


def branch_labels(model: pin.Model, starts: NDArray[np.float64], held: Sequence[int] = ()) -> list[str]:
    """Labels of one candidate's B branches from their (B, nq) start configurations, in order;
    ``held``: velocity indices of held joints, whose values are appended (``@+0.52`` rad)."""
    data = model.createData()
    return _numbered([_label(model, data, q, held) for q in np.asarray(starts, dtype=float)])


def name_branches(model: pin.Model, owner: Sequence[int], starts: NDArray[np.float64],
                  held: Sequence[Sequence[int]]) -> list[str]:
    """Names of B branches of several candidates (``owner[b]`` the candidate of branch b, in order within
    each): posture labels from their (B, nq) start configurations where :func:`labels_apply`, else
    ``b1, b2, ...`` per candidate; ``held[b]``: branch b's held joints (velocity indices)."""
    names = [""] * len(owner)
    rows_of: dict[int, list[int]] = {}
    for b, c in enumerate(owner):
        rows_of.setdefault(int(c), []).append(b)
    labelled = labels_apply(model)
    data = model.createData() if labelled else None  # one Data for every branch of the batch
    q = np.asarray(starts, dtype=float)
    for rows in rows_of.values():
        given = (_numbered([_label(model, data, q[b], held[b]) for b in rows]) if data is not None
                 else [f"b{k + 1}" for k in range(len(rows))])
        for b, name in zip(rows, given, strict=True):
            names[b] = name
    return names


def _numbered(labels: list[str]) -> list[str]:
    """Labels with ``#2``, ``#3`` appended to repeats."""
    seen: dict[str, int] = {}
    out = []
    for label in labels:
        seen[label] = seen.get(label, 0) + 1
        out.append(label if seen[label] == 1 else f"{label}#{seen[label]}")
    return out


def branch_index(name: str) -> int:
    """A stable index of a branch name: 1..8 from a posture label's letters (``R`` before ``L``, ``U``
    before ``D``, ``N`` before ``F``: ``RUN`` is 1, ``LDF`` is 8), ``bN`` -> N, the 3R's ``positive`` 1 and
    ``negative`` 2; 0 for any other name."""
    if name.startswith("b") and name[1:].isdigit():
        return int(name[1:])
    if name in ("positive", "negative"):
        return 1 if name == "positive" else 2
    head = name.split("@")[0].split("#")[0]
    if len(head) == 3 and all(c in pair for c, pair in zip(head, LETTERS, strict=True)):
        return 1 + 4 * (head[0] == "L") + 2 * (head[1] == "D") + (head[2] == "F")
    return 0


__all__ = ["LETTERS", "branch_index", "branch_labels", "labels_apply", "name_branches", "posture_label",
           "posture_signs"]
