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


def _axis_points(model: pin.Model, data: pin.Data, q: NDArray[np.float64]
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(B, n, 3) world origins and unit axes of the model's joints at (B, nq) configurations (one forward
    kinematics each)."""
    local = np.array([a if (a := joint_axis(model.joints[j])) is not None else (0.0, 0.0, 1.0)
                      for j in range(1, model.njoints)], dtype=float)
    n = model.njoints - 1
    origins, rotations = np.empty((len(q), n, 3)), np.empty((len(q), n, 3, 3))
    for b, qb in enumerate(q):
        pin.forwardKinematics(model, data, qb)
        for j in range(n):
            M = data.oMi[j + 1]
            origins[b, j], rotations[b, j] = M.translation, M.rotation
    return origins, np.einsum("bnij,nj->bni", rotations, local)


def _nearest_on_axis(p1: NDArray[np.float64], d1: NDArray[np.float64], p2: NDArray[np.float64],
                     d2: NDArray[np.float64]) -> NDArray[np.float64]:
    """(B, 3) the points of lines (p1, d1) nearest lines (p2, d2), rows of (B, 3); p1 where they are parallel."""
    w = p1 - p2
    b = np.einsum("bi,bi->b", d1, d2)
    denom = 1.0 - b * b
    parallel = denom < 1e-12
    with np.errstate(invalid="ignore", divide="ignore"):
        s = (b * np.einsum("bi,bi->b", d2, w) - np.einsum("bi,bi->b", d1, w)) / denom
    return p1 + np.where(parallel, 0.0, s)[:, None] * d1


def posture_signs_many(model: pin.Model, data: pin.Data, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """(B, 3) shoulder, elbow and wrist sign values (module docstring) of (B, nq) configurations."""
    o, z = _axis_points(model, data, np.asarray(q, dtype=float).reshape(-1, model.nq))
    n = o.shape[1]
    w = _nearest_on_axis(o[:, n - 3], z[:, n - 3], o[:, n - 2], z[:, n - 2])
    shoulder = np.einsum("bi,bi->b", w - o[:, 0], np.cross(z[:, 1], z[:, 0]))
    s, e = o[:, 1], o[:, math.ceil(n / 2) - 1]
    line = w - s
    u = line / np.maximum(np.linalg.norm(line, axis=1), 1e-300)[:, None]
    off = (e - s) - np.einsum("bi,bi->b", e - s, u)[:, None] * u
    elbow = np.einsum("bi,bi->b", off, z[:, 0])
    wrist = np.einsum("bi,bi->b", np.cross(z[:, n - 3], z[:, n - 1]), z[:, n - 2])
    return np.stack([shoulder, elbow, wrist], axis=1)


def posture_signs(model: pin.Model, data: pin.Data, q: NDArray[np.float64]) -> tuple[float, float, float]:
    """Shoulder, elbow and wrist sign values (module docstring) of configuration ``q``."""
    shoulder, elbow, wrist = posture_signs_many(model, data, np.asarray(q, dtype=float)[None])[0].tolist()
    return shoulder, elbow, wrist


def _letters(signs: NDArray[np.float64]) -> str:
    """The three letters of one configuration's (3,) sign values, e.g. ``RUN``."""
    return "".join("0" if abs(v) < ZERO else pair[v > 0] for v, pair in zip(signs.tolist(), LETTERS, strict=True))


def posture_label(model: pin.Model, data: pin.Data, q: NDArray[np.float64]) -> str:
    """The three letters of ``q``'s posture, e.g. ``RUN``."""
    return _letters(posture_signs_many(model, data, np.asarray(q, dtype=float)[None])[0])


def labels_apply(model: pin.Model) -> bool:
    """True for arms the labels describe: at least six joints, every one a 1-DoF revolute joint."""
    kinds = [model.joints[j].shortname() for j in range(1, model.njoints)]
    return len(kinds) >= 6 and all(k.startswith("JointModelR") for k in kinds) and model.nv == len(kinds)


def _held_values(model: pin.Model, q: NDArray[np.float64], held: Sequence[int]) -> str:
    """The values of ``q``'s held joints (velocity indices ``held``) as the label's suffix, ``@+0.52`` [rad]."""
    label = ""
    for v in held:
        j = int(np.flatnonzero(np.array(model.idx_vs[1:]) == v)[0]) + 1  # the joint of velocity index v
        i = model.idx_qs[j]
        value = math.atan2(q[i + 1], q[i]) if model.nqs[j] == 2 else float(q[i])
        label += f"@{round(value, 2) + 0.0:+.2f}"  # + 0.0: a value that rounds to -0.00 reads +0.00
    return label


def _labels(model: pin.Model, data: pin.Data, q: NDArray[np.float64], held: Sequence[Sequence[int]]) -> list[str]:
    """The posture labels of (B, nq) configurations with the values of each one's held joints appended."""
    signs = posture_signs_many(model, data, q)
    return [_letters(signs[b]) + _held_values(model, q[b], held[b]) for b in range(len(q))]


def branch_labels(model: pin.Model, starts: NDArray[np.float64], held: Sequence[int] = ()) -> list[str]:
    """Labels of one candidate's B branches from their (B, nq) start configurations, in order;
    ``held``: velocity indices of held joints, whose values are appended (``@+0.52`` rad)."""
    q = np.asarray(starts, dtype=float).reshape(-1, model.nq)
    return _numbered(_labels(model, model.createData(), q, [held] * len(q)))


def name_branches(model: pin.Model, owner: Sequence[int], starts: NDArray[np.float64],
                  held: Sequence[Sequence[int]]) -> list[str]:
    """Names of B branches of several candidates (``owner[b]`` the candidate of branch b, in order within
    each): posture labels from their (B, nq) start configurations where :func:`labels_apply`, else
    ``b1, b2, ...`` per candidate; ``held[b]``: branch b's held joints (velocity indices)."""
    names = [""] * len(owner)
    rows_of: dict[int, list[int]] = {}
    for b, c in enumerate(owner):
        rows_of.setdefault(int(c), []).append(b)
    q = np.asarray(starts, dtype=float).reshape(-1, model.nq)
    labels = _labels(model, model.createData(), q, held) if labels_apply(model) and len(q) else None
    for rows in rows_of.values():
        given = (_numbered([labels[b] for b in rows]) if labels is not None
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
