"""Does the object fit between the fingers: its chord along the gripper's closing axis against the opening.

The chord of a candidate is the length of the line through the point the fingers close about (its tool point, or
the hand's frame where the tool frame was moved from it: ``r_p + R_g @ gripper.frame_p``), along the closing axis
(``R_g @ gripper.tool_axis``, object frame), that lies inside the object's collision shape
(:func:`mag.feasibility.shapes.object_shape`: a box, a cylinder, a mesh's convex hull, a polygon extruded).
The fingers, opened to the chord plus the margin, straddle it; a chord wider than the full opening, or
narrower than the least, makes the candidate infeasible with reason ``gripper`` (docs/method.md#the-gripper).
Lengths in metres, object frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import coal
import numpy as np
from numpy.typing import NDArray

from mag.feasibility.shapes import object_shape
from mag.inputs.candidates import Candidate, inside_outline
from mag.inputs.gripper import Gripper
from mag.inputs.objects import GraspObject
from mag.reasons import Reason, ReasonKind

INSIDE_TOLERANCE = 1e-9
"""[m] A tool point this close to the surface is on it (its chord is the surface's); the shape is grown by it
to find the line's ends, and the chord shrunk back by twice it."""


@dataclass(frozen=True)
class GraspFit:
    """Per candidate: the chord [m], the opening while holding [m] and the gripper reason (None: it fits)."""

    chord: NDArray[np.float64]
    opening: NDArray[np.float64]
    why: tuple[Reason | None, ...]


def chords(obj: GraspObject, points: NDArray[np.float64], directions: NDArray[np.float64]) -> NDArray[np.float64]:
    """(C,) length [m] of the lines through (C, 3) ``points`` along (C, 3) unit ``directions`` inside the
    object's collision shape (object frame); 0 where a line misses it."""
    lo, hi = chord_spans(obj, points, directions)
    return np.where(hi < lo, 0.0, np.maximum(hi - lo - 2 * INSIDE_TOLERANCE, 0.0))


def chord_spans(obj: GraspObject, points: NDArray[np.float64], directions: NDArray[np.float64]
                ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(C,) and (C,) where the lines p + s u through (C, 3) ``points`` along (C, 3) unit ``directions`` enter and
    leave the object's collision shape (grown by :data:`INSIDE_TOLERANCE`), ``s`` [m]; lo > hi where a line
    misses it."""
    shape, _ = object_shape(obj)
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    directions = np.asarray(directions, dtype=float).reshape(-1, 3)
    if isinstance(shape, coal.Cylinder):
        return _cylinder_spans(float(shape.radius), float(shape.halfLength), points, directions)
    normals, offsets = _facets(shape)
    return _convex_spans(normals, offsets, points, directions)


def centred_on_chords(gripper: Gripper | None, obj: GraspObject, candidates: Sequence[Candidate]
                      ) -> tuple[Candidate, ...]:
    """mag's default candidates for a gripper that opens, each tool point moved along its closing axis to the
    middle of its chord, so that the fingers, opening symmetrically about it, straddle the object (off the
    middle, one sank into it: the evenly sampled points of a mesh rarely are); a point whose line misses the
    object stays. Candidates that become the same pose are kept once, ids renumbered 1..N in order."""
    if gripper is None or not gripper.has_opening or not candidates:
        return tuple(candidates)
    return centred_along(obj, candidates, gripper.tool_axis, gripper.frame_p)


def centred_along(obj: GraspObject, candidates: Sequence[Candidate], axis: NDArray[np.float64],
                  centre: NDArray[np.float64] | None = None) -> tuple[Candidate, ...]:
    """:func:`centred_on_chords` along the unit ``axis`` of each candidate's grasp frame (the closing axis of a
    hand held at that frame: for an arm of a scene, its ``R_g`` times its gripper's closing axis), the chord
    through ``centre`` (3,) [m] in that frame (the point the fingers close about; default its origin)."""
    if not candidates:
        return ()
    points = np.array([c.r_p for c in candidates]).reshape(-1, 3)
    axes = np.array([c.R_g @ np.asarray(axis, dtype=float) for c in candidates]).reshape(-1, 3)
    offset = np.zeros_like(points) if centre is None else \
        np.array([c.R_g @ np.asarray(centre, dtype=float) for c in candidates]).reshape(-1, 3)
    lo, hi = chord_spans(obj, points + offset, axes)
    shift = np.where((hi >= lo)[:, None], 0.5 * (lo + hi)[:, None] * axes, 0.0)
    out: list[Candidate] = []
    seen: set[bytes] = set()
    for c, r in zip(candidates, points + shift, strict=True):
        key = (np.round(np.concatenate([r, c.R_g.ravel()]), 9) + 0.0).tobytes()  # + 0.0: -0.0 is 0.0
        if key not in seen:
            seen.add(key)
            out.append(Candidate.at(len(out) + 1, r, c.R_g))
    return tuple(out)


def hand_poses_in_tool(gripper: Gripper | None, candidates: Sequence[Candidate]) -> tuple[Candidate, ...]:
    """mag's default candidates, built for the hand's frame (the frame the gripper is given in: approach along
    the inward normal, the point at the finger depth), as tool poses: ``R_t = R_h frame_R^T`` and
    ``r_t = r_h - R_t frame_p``, so that the hand is where the defaults put it when the tool frame was moved from
    it (``--tcp``, ``--ee-frame``); unchanged otherwise."""
    if gripper is None or not gripper.moved:
        return tuple(candidates)
    out = []
    for c in candidates:
        R = c.R_g @ gripper.frame_R.T
        r = c.r_p - R @ gripper.frame_p
        out.append(Candidate.at(c.id, r, R))
    return tuple(out)


def _facets(shape: coal.CollisionGeometry) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Outward unit normals (F, 3) and offsets (F,) of a box or convex shape: inside is n . x <= d."""
    if isinstance(shape, coal.Box):
        h = np.asarray(shape.halfSide, dtype=float)
        eye = np.eye(3)
        return np.vstack([eye, -eye]), np.concatenate([h, h])
    vertices = np.asarray(shape.points(), dtype=float) if callable(getattr(shape, "points", None)) else \
        np.asarray(shape.points, dtype=float)
    from scipy.spatial import ConvexHull  # scipy.spatial: ~0.4 s to import, only for hull chords

    hull = ConvexHull(vertices)
    return hull.equations[:, :3], -hull.equations[:, 3]


def _convex_spans(normals: NDArray[np.float64], offsets: NDArray[np.float64], points: NDArray[np.float64],
                  directions: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Slab clipping of each line p + s u against every facet n . x <= d (+ tolerance)."""
    nu = directions @ normals.T  # (C, F)
    slack = offsets[None, :] + INSIDE_TOLERANCE - points @ normals.T  # >= 0 where p is inside the facet
    with np.errstate(divide="ignore", invalid="ignore"):
        s = slack / nu
    lo = np.where(nu < 0, s, -np.inf).max(axis=1)
    hi = np.where(nu > 0, s, np.inf).min(axis=1)
    parallel_out = ((np.abs(nu) <= 1e-15) & (slack < 0)).any(axis=1)
    return np.where(parallel_out, np.inf, lo), np.where(parallel_out, -np.inf, hi)


def _cylinder_spans(r: float, half: float, points: NDArray[np.float64], directions: NDArray[np.float64]
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Lines against the cylinder x^2 + y^2 <= r^2, |z| <= half (axis z)."""
    p, u = points, directions
    a = u[:, 0] ** 2 + u[:, 1] ** 2
    b = 2 * (p[:, 0] * u[:, 0] + p[:, 1] * u[:, 1])
    c = p[:, 0] ** 2 + p[:, 1] ** 2 - (r + INSIDE_TOLERANCE) ** 2
    disc = b * b - 4 * a * c
    with np.errstate(divide="ignore", invalid="ignore"):
        root = np.sqrt(np.maximum(disc, 0.0))
        lo = np.where(a > 1e-15, (-b - root) / (2 * a), np.where(c <= 0, -np.inf, np.inf))
        hi = np.where(a > 1e-15, (-b + root) / (2 * a), np.where(c <= 0, np.inf, -np.inf))
        zlo = np.where(np.abs(u[:, 2]) > 1e-15, (np.sign(u[:, 2]) * -(half + INSIDE_TOLERANCE) - p[:, 2]) / u[:, 2],
                       np.where(np.abs(p[:, 2]) <= half + INSIDE_TOLERANCE, -np.inf, np.inf))
        zhi = np.where(np.abs(u[:, 2]) > 1e-15, (np.sign(u[:, 2]) * (half + INSIDE_TOLERANCE) - p[:, 2]) / u[:, 2],
                       np.where(np.abs(p[:, 2]) <= half + INSIDE_TOLERANCE, np.inf, -np.inf))
    start, stop = np.maximum(lo, zlo), np.minimum(hi, zhi)
    missed = disc < 0
    return np.where(missed, np.inf, start), np.where(missed, -np.inf, stop)


def grasp_fit(gripper: Gripper | None, obj: GraspObject, candidates: Sequence[Candidate]) -> GraspFit:
    """The chord, holding opening and gripper reason of every candidate (module docstring).

    Without a gripper, or with one that does not open (a bare flange), every candidate fits with chord and
    opening NaN (nothing to check)."""
    C = len(candidates)
    if gripper is None or not gripper.has_opening or C == 0:
        return GraspFit(np.full(C, np.nan), np.full(C, np.nan), (None,) * C)
    points = np.array([c.r_p + c.R_g @ gripper.frame_p for c in candidates]).reshape(C, 3)
    axes = np.array([c.R_g @ gripper.tool_axis for c in candidates]).reshape(C, 3)
    chord = chords(obj, points, axes)
    lo, hi = gripper.opening
    why: list[Reason | None] = []
    for c in chord.tolist():
        if c <= 0.0:
            why.append(Reason(ReasonKind.GRIPPER, value=0.0, limit=(lo, hi),
                              detail="the point the fingers close about is outside the object: they close on nothing"))
        elif not gripper.fits(c):
            why.append(Reason(ReasonKind.GRIPPER, value=c, limit=(lo, hi),
                              detail=f"chord {c:.4g} m along the closing axis; opening {lo:.4g} .. {hi:.4g} m"))
        else:
            why.append(None)
    opening = np.array([gripper.holding_opening(c) for c in chord.tolist()])
    return GraspFit(chord, opening, tuple(why))




OFF_OBJECT = 1e-3
"""[m] How far outside its object's surface a grasp point may lie before :func:`off_object_notes` says so."""


def off_object_notes(obj: GraspObject, candidates: Sequence[Candidate]) -> tuple[str, ...]:
    """One-line notes on candidates whose grasp point lies outside ``obj`` by more than :data:`OFF_OBJECT` (coal's
    distance to the object's collision shape; a planar outline by the point-in-outline test, notches included), and
    on a planar object's candidates with ``rz`` off its plane (not used): they are scored as given, though a hand
    there holds nothing (found by a helper)."""
    if not candidates:
        return ()
    r = np.array([np.asarray(c.r_p, dtype=float).reshape(-1)[:3] for c in candidates], dtype=float)
    ids = np.array([c.id for c in candidates])
    notes = []
    if obj.shape == "polygon" and obj.outline is not None:
        out, gap = ~inside_outline(r[:, :2], obj.outline, tol=OFF_OBJECT), None
        lifted = np.abs(r[:, 2]) > OFF_OBJECT
        if lifted.any():
            notes.append(f"{_ids(ids[lifted], 'has', 'have')} rz off the planar object's plane: rz is not used")
    else:
        shape, point = object_shape(obj)[0], coal.Sphere(1e-12)
        request, at_origin = coal.DistanceRequest(), coal.Transform3s()
        gap = np.array([coal.distance(shape, at_origin, point, coal.Transform3s(np.eye(3), p), request,
                                      coal.DistanceResult()) for p in r])
        out = gap > OFF_OBJECT
    if out.any():
        far = "" if gap is None else f", up to {1000 * float(np.max(gap[out])):.3g} mm"
        notes.append(f"{_ids(ids[out], 'lies', 'lie')} outside the object{far}: scored as given (a hand there holds "
                     "nothing; a gripper's fit refuses them, a bare flange does not)")
    return tuple(notes)


def _ids(ids: NDArray[np.int64], one: str, many: str) -> str:
    """Candidate ids and their verb for a note (``one``/``many``: its singular and plural): the first five ids, then
    how many more."""
    shown = ", ".join(str(int(i)) for i in ids[:5]) + (f" and {len(ids) - 5} more" if len(ids) > 5 else "")
    return f"candidate {shown} {one}" if len(ids) == 1 else f"candidates {shown} {many}"


__all__ = ["OFF_OBJECT", "GraspFit", "centred_along", "centred_on_chords", "chord_spans", "chords", "grasp_fit",
           "hand_poses_in_tool", "off_object_notes"]
