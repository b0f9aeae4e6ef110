"""The approach: from the grasp back to the pre-grasp pose on the same IK branch, fingers open, object not held.

The pre-grasp pose is the grasp's tool pose moved back by ``distance`` [m] along the tool's approach axis
(the tool frame's z, which points into the object; the hand's z where the tool frame was moved from the frame
the gripper is given in): ``p_pre = p_grasp - distance * z_tool``, same orientation. :func:`approach_path`
follows that straight line from the grasp configuration in Cartesian steps of at most :data:`STEP` with
damped-least-squares Newton corrections on the Robot's frame Jacobian (``LOCAL_WORLD_ALIGNED``), so the
branch is kept by continuity; :func:`approach_check` checks each step's configuration, and the motion between
two steps (:func:`first_contact`), for collisions with the gripper fully open and the object resting at its
world pose.
Lengths in metres, poses in the world frame (docs/method.md#the-approach).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mag import tolerances as tol
from mag.exceptions import UsageError
from mag.feasibility.motion_bound import geometry_weights, pair_weights
from mag.feasibility.path_check import MAX_BISECTIONS, REASON_SLACK, RESOLUTION, PathCollisions
from mag.inputs.robot import Robot
from mag.reasons import Reason, ReasonKind

STEP = 0.005
"""[m] Largest Cartesian step along the approach line (the line is cut into equal steps no longer than this)."""

NEWTON_TOLERANCE = 1e-9
"""[m, rad] Each step's configuration puts the tool within this of its target (position and rotation)."""

NEWTON_ITERATIONS = 30
"""Newton corrections allowed per step before the target counts as out of reach."""

DAMPING = 1e-6
"""Damping ``lambda`` of the least-squares step ``dq = J^T (J J^T + lambda^2 I)^-1 e`` [m or rad]."""


class ApproachPath(NamedTuple):
    """The walked-back approach.

    Attributes:
        q: (S + 1, nq) configurations, the grasp's first, each within :data:`NEWTON_TOLERANCE` of its target
            pose; only those reached when the walk stopped.
        s: (S + 1,) distance back from the grasp of each configuration [m].
        failure: Why the walk stopped before the pre-grasp pose ("" when it reached it).
    """

    q: NDArray[np.float64]
    s: NDArray[np.float64]
    failure: str


def pre_grasp_pose(grasp: pin.SE3, distance: float, approach: NDArray[np.float64] | None = None) -> pin.SE3:
    """The tool pose ``distance`` [m] back from ``grasp`` (world) along the approach axis (``approach`` (3,) in the
    tool frame: the hand's, :attr:`mag.inputs.gripper.Gripper.tool_approach`; default the tool's z), same
    orientation."""
    axis = grasp.rotation[:, 2] if approach is None else grasp.rotation @ np.asarray(approach, dtype=float)
    return pin.SE3(grasp.rotation, grasp.translation - distance * axis)


def approach_path(robot: Robot, q_grasp: NDArray[np.float64], distance: float, step: float = STEP) -> ApproachPath:
    """Walk the tool from the grasp at ``q_grasp`` back to the pre-grasp pose ``distance`` [m] behind it.

    The line is cut into ``ceil(distance / step)`` equal steps; each step starts from the previous
    configuration and is corrected by damped-least-squares Newton iterations on the tool frame's
    ``LOCAL_WORLD_ALIGNED`` Jacobian (:func:`_newton`) until the position and rotation errors are below
    :data:`NEWTON_TOLERANCE`. The walk stops when a step does not converge within
    :data:`NEWTON_ITERATIONS` (out of reach, or out of reach with the joints a step would take past their
    position limits held on them) or the Jacobian it inverts is singular
    (``sigma_min / sigma_max < tolerances.SINGULAR_RATIO``).

    Args:
        robot: The arm (its model, data and tool frame; ``robot.data`` is overwritten).
        q_grasp: (nq,) the pair's configuration at the grasp.
        distance: Pre-grasp offset [m] (non-negative).
        step: Largest Cartesian step [m].

    Returns:
        The configurations reached, their distances back and the failure ("" when the pose is reached).

    Raises:
        UsageError: ``distance`` negative or not finite, or ``step`` not positive.
    """
    if not (math.isfinite(distance) and distance >= 0.0) or not step > 0.0:
        raise UsageError(f"pre-grasp distance {distance!r} m and step {step!r} m; expected a finite distance >= 0 "
                         "and a step > 0", field="approach")
    model, data, frame = robot.model, robot.data, robot.ee_frame_id
    q = np.asarray(q_grasp, dtype=float).copy()
    pin.framesForwardKinematics(model, data, q)
    grasp = data.oMf[frame].copy()
    n = math.ceil(distance / step - 1e-9) if distance > 0.0 else 0
    limits = _limits(model)
    approach = None if robot.gripper is None else robot.gripper.tool_approach
    qs, ss = [q.copy()], [0.0]
    for k in range(1, n + 1):
        s = distance * k / n
        q, failure = _newton(robot, q, pre_grasp_pose(grasp, s, approach), limits)
        if failure:
            return ApproachPath(np.array(qs), np.array(ss), f"{failure} at {s:.3g} m back")
        qs.append(q.copy())
        ss.append(s)
    return ApproachPath(np.array(qs), np.array(ss), "")


def _damped_inverse(robot: Robot, q: NDArray[np.float64], held: NDArray[np.bool_]) -> tuple[NDArray[np.float64], str]:
    """The damped least-squares inverse ``J^T (J J^T + lambda^2 I)^-1`` of the tool's LOCAL_WORLD_ALIGNED
    Jacobian at ``q`` with the ``held`` (nv,) joints' columns removed (from one SVD), and "" or why it is
    singular."""
    J = pin.computeFrameJacobian(robot.model, robot.data, q, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
    J[:, held] = 0.0
    U, sigma, Vt = np.linalg.svd(J, full_matrices=False)
    inverse = (Vt.T * (sigma / (sigma**2 + DAMPING**2))) @ U.T
    if sigma[-1] < tol.SINGULAR_RATIO * sigma[0]:
        return inverse, f"singular (sigma_min/sigma_max = {sigma[-1] / sigma[0]:.3g})"
    return inverse, ""


def _newton(robot: Robot, q: NDArray[np.float64], target: pin.SE3, limits: _Limits) -> tuple[NDArray[np.float64], str]:
    """``q`` corrected until the tool frame is at ``target`` (world), and "" or why it cannot be.

    Newton steps ``dq = J# e`` on the error ``e = (p* - p, log3(R* R^T))`` (world axes, as the Jacobian's).
    ``J#`` (:func:`_damped_inverse`) is kept while the error falls at least tenfold per step, else recomputed
    at the current ``q``. A joint a step would take past a position limit is put on the limit and held there
    for the rest of the step (its column removed): a redundant arm goes on with the others; an arm that
    then cannot reach the target reports that joint."""
    model, data, frame = robot.model, robot.data, robot.ee_frame_id
    held = np.zeros(model.nv, dtype=bool)
    last, refresh, inverse, e = math.inf, True, np.zeros((model.nv, 6)), np.zeros(6)
    for _ in range(NEWTON_ITERATIONS + 1):
        pin.forwardKinematics(model, data, q)
        M = pin.updateFramePlacement(model, data, frame)
        e = np.concatenate([target.translation - M.translation, pin.log3(target.rotation @ M.rotation.T)])
        size = float(abs(e).max())
        if size <= NEWTON_TOLERANCE:
            return q, ""
        if refresh or size > 0.1 * last:
            inverse, failure = _damped_inverse(robot, q, held)
            if failure:
                return q, _at_limits(model, held, q) or failure
        last, refresh = size, False
        q = pin.integrate(model, q, inverse @ e)
        out = (q[limits.iq] < limits.lo) | (q[limits.iq] > limits.hi)
        if out.any():
            q[limits.iq] = np.clip(q[limits.iq], limits.lo, limits.hi)
            held[limits.iv[out]] = True
            refresh = True  # a new inverse without the held joints
    return q, _at_limits(model, held, q) or f"no convergence: tool {np.linalg.norm(e[:3]):.3g} m from its target"


class _Limits(NamedTuple):
    """Position limits of the 1-coordinate joints: their q and v indices, and their bounds with the slack."""

    iq: NDArray[np.int64]
    iv: NDArray[np.int64]
    lo: NDArray[np.float64]
    hi: NDArray[np.float64]


def _limits(model: pin.Model) -> _Limits:
    """The position limits of ``model``'s joints with one coordinate (continuous joints have none)."""
    joints = [j for j in range(1, model.njoints) if model.nqs[j] == 1 and model.nvs[j] == 1]
    iq = np.array([model.idx_qs[j] for j in joints], dtype=np.int64)
    iv = np.array([model.idx_vs[j] for j in joints], dtype=np.int64)
    lo = np.asarray(model.lowerPositionLimit, dtype=float)[iq] - tol.JOINT_LIMIT_SLACK
    hi = np.asarray(model.upperPositionLimit, dtype=float)[iq] + tol.JOINT_LIMIT_SLACK
    return _Limits(iq, iv, lo, hi)


def _at_limits(model: pin.Model, held: NDArray[np.bool_], q: NDArray[np.float64]) -> str:
    """Which joints are held at a position limit ("" when none)."""
    joints = [j for j in range(1, model.njoints) if model.nvs[j] == 1 and held[model.idx_vs[j]]]
    return "; ".join(f"joint {model.names[j]} at its limit {q[model.idx_qs[j]]:.4g}" for j in joints)


def approach_check(robot: Robot, model: PathCollisions, q_grasp: NDArray[np.float64],
                   object_p: NDArray[np.float64], object_R: NDArray[np.float64], distance: float,
                   t0: float = 0.0) -> Reason | None:
    """Why the approach of a pair is infeasible, or None when it is free (docs/method.md#the-approach).

    The pre-grasp pose ``distance`` [m] back along the tool's -z must be reached from ``q_grasp`` on the same
    branch (:func:`approach_path`), and at every step of the straight approach, with the gripper fully open
    (``robot.gripper.opening[1]``; no gripper: the fingers as locked) and the object not held (it stays at
    its world pose ``object_p`` (3,) [m], ``object_R`` (3, 3)), no checked pair of ``model`` may touch
    except the held object against obstacles (it rests on its support). Arms without collision geometry:
    the reach only.

    Args:
        robot: The arm.
        model: Its collision model with the object and obstacles (:func:`~mag.feasibility.path_check.path_collisions`).
        q_grasp: (nq,) the pair's configuration at the first sample.
        object_p, object_R: The object's COM pose in the world at the first sample.
        distance: Pre-grasp offset [m].
        t0: Time of the first sample [s], the reason's time.

    Returns:
        A Reason of kind ``approach`` (out of reach, or the first contact with its two bodies and the
        distance from the grasp), or None.

    Raises:
        UsageError: ``distance`` negative or not finite.
    """
    path = approach_path(robot, q_grasp, distance)
    if path.failure:
        return Reason(ReasonKind.APPROACH, t=t0, value=distance,
                      detail=f"pre-grasp pose {distance:g} m back is out of reach on this branch ({path.failure})")
    if not model.checked:
        return None
    hit = first_contact(model, path.q, object_p, object_R, _open(robot))
    if hit is None:
        return None
    k, (a, b) = hit
    s = float(np.interp(k, np.arange(len(path.s)), path.s))  # a contact between two steps: where it is found
    return Reason(ReasonKind.APPROACH, t=t0, value=s, bodies=((a, b),),
                  detail=f"{a} with {b} at {s:.3g} m from the grasp")


def _open(robot: Robot) -> float | None:
    """The gripper's full opening [m], None without a gripper (fingers as locked)."""
    return None if robot.gripper is None else float(robot.gripper.opening[1])


def first_contact(model: PathCollisions, qs: NDArray[np.float64], object_p: NDArray[np.float64],
                  object_R: NDArray[np.float64], opening: float | None) -> tuple[float, tuple[str, str]] | None:
    """The first contact of a pair other than held object vs obstacle along the approach ``qs`` (S, nq), with the
    object fixed at its world pose (p, R) and the fingers at ``opening`` [m]: where (an index into ``qs``,
    fractional between two steps) and the two body names, or None.

    Each step's configuration is checked: a mesh against a plane obstacle by its vertices (a triangle meets the
    half-space below a plane exactly when one of its vertices does; coal walks every triangle, 40-60 us a
    Panda link), every other pair by coal, with the held object's pairs with obstacles and the mesh-plane pairs
    deactivated meanwhile (reactivated on return): at the first step every pair (``pin.computeCollisions``), after
    it only the pairs whose lower bound there (bounding spheres, then hulls or convex pieces: :func:`_step_lowers`)
    is within :data:`~mag.feasibility.path_check.REASON_SLACK` of their margin. Between two steps (the joints
    interpolated linearly) a pair is free when its lower bounds at the two steps, less its margin, together exceed
    how far its geometries can move relative to each other (:func:`_step_bounds`, :func:`_certified`); a pair they
    leave open takes its meshes' distance at a free step, and what is still open is bisected, its first half first,
    down to :data:`~mag.feasibility.path_check.RESOLUTION` of motion (:func:`_between_steps`)."""
    gd = model.geom_data
    below = list(model._mesh_below)  # the model's own mesh-plane pairs, decided by its vertex test
    skip = np.flatnonzero(model.world_pairs).tolist() + below
    held = (np.asarray(object_p, dtype=float), np.asarray(object_R, dtype=float), opening)
    if len(qs):
        model.hold(qs[0], *held)  # the fingers' spheres at the opening for the motion bound
    bounds, pairs = _step_bounds(model, qs)
    for c in skip:
        gd.deactivateCollisionPair(c)
    try:
        previous = None
        for k, q in enumerate(qs):
            _place_at(model, q, held)
            if bounds is None:  # no motion bound: the steps alone, every pair at each
                hit = _contact(model, below)
                if hit is not None:
                    return float(k), hit
                continue
            here = _step_lowers(model, pairs, q, np.max(bounds[max(k - 1, 0):k + 1], axis=0))
            # this step's own contact (reported unless one comes before it): at the first step every pair (those on
            # one joint too, which keep their distance), after it only the pairs whose bounds allow one
            hit = _contact(model, below, None if k == 0 else pairs[here <= REASON_SLACK])
            if previous is not None:  # the interval before this step
                found = _interval_contact(model, (qs[k - 1], q), (previous, here), hit is None, held, below, pairs,
                                          bounds[k - 1])
                if found is not None:
                    return k - 1 + found[0], found[1]
            previous = here
            if hit is not None:
                return float(k), hit
        return None
    finally:
        for c in skip:
            gd.activateCollisionPair(c)


Held = tuple[NDArray[np.float64], NDArray[np.float64], float | None]
"""The object's world pose (p, R) during the approach and the fingers' opening [m] (None: as locked)."""


def _place_at(model: PathCollisions, q: NDArray[np.float64], held: Held) -> None:
    """Place every geometry at ``q``: the object re-attached where it rests, the fingers at the opening."""
    model.hold(q, *held)  # its forward kinematics at q, when there is an object
    if model.object_index is None:
        pin.forwardKinematics(model.arm.model, model.arm.data, q)
    pin.updateGeometryPlacements(model.arm.model, model.arm.data, model.geom_model, model.geom_data)


def _contact(model: PathCollisions, below: list[int], pairs: NDArray[np.int64] | None = None) -> tuple[str, str] | None:
    """The two bodies of the first pair in contact at the placed configuration (None: free): the mesh-plane pairs
    ``below`` first (by their vertices), then the others in the model's order; ``pairs``: only those (the others
    are known free there)."""
    geom, gd = model.geom_model, model.geom_data
    if pairs is None:
        hit = next((c for c in below if model._below(c)), None)
        if hit is None and pin.computeCollisions(geom, gd, True):
            hit = next(c for c in range(len(geom.collisionPairs))
                       if gd.activeCollisionPairs[c] and gd.collisionResults[c].isCollision())
    else:
        asked = set(pairs.tolist())
        hit = next((c for c in below if c in asked and model._below(c)), None)
        if hit is None:
            hit = next((c for c in sorted(asked - set(below)) if pin.computeCollision(geom, gd, c)), None)
    if hit is None:
        return None
    pair = geom.collisionPairs[hit]
    return model.names[pair.first], model.names[pair.second]


def _step_bounds(model: PathCollisions, qs: NDArray[np.float64]) -> tuple[NDArray[np.float64] | None,
                                                                          NDArray[np.int64]]:
    """(S - 1, P') how far the two geometries of each pair the approach checks can move relative to each other
    between two steps of ``qs`` with the joints interpolated linearly [m]: the sum over the joints that move one
    but not the other of ``|dq_i|`` times the geometries' largest distances from joint i's axis
    (:func:`~mag.feasibility.motion_bound.pair_weights`; the object and the obstacles rest), and those pairs P'
    (not the object against the obstacles, nor two arm geometries on one joint; the hand and fingers against the
    resting object are among them); None without a motion bound (the steps alone are checked)."""
    chain = model._chain
    joint = model._joint.copy()
    if model.object_index is not None:
        joint[model.object_index] = 0  # it rests during the approach
    a, b = model._pairs.T
    pairs = np.flatnonzero(~model.world_pairs[:len(model._pairs)] & (joint[a] != joint[b])).astype(np.int64)
    if chain is None or len(qs) < 2:
        return None, pairs
    extent = np.zeros(chain.njoints)
    for j in (np.flatnonzero(~chain.revolute[1:]) + 1).tolist():
        extent[j] = float(np.max(np.abs(qs[:, chain.idx_q[j]])))
    weights = geometry_weights(chain, joint, model._local, model._radius, extent)  # (nj, G)
    dq = np.abs(np.array([pin.difference(model.arm.model, a, b) for a, b in zip(qs[:-1], qs[1:], strict=True)]))
    return dq @ pair_weights(chain, weights, joint, model._pairs[pairs]).T, pairs


def _lowers(model: PathCollisions, pairs: NDArray[np.int64]) -> NDArray[np.float64]:
    """Lower bounds [m] of the distances of ``pairs`` less their margins at the placed configuration: the path check's
    (:meth:`PathCollisions._lower`: the hulls', exact for a plane pair), or, where the hulls touch, the convex pieces'
    of a pair that has them (a hollow link around the object: the UR5's forearm, whose hull holds the box along most
    paths)."""
    pin.updateGeometryPlacements(model.arm.model, model.arm.data, model._hulls, model._hull_data)
    lows = model._lower(pairs)[0]
    for i in np.flatnonzero(lows <= 0.0).tolist():
        if int(pairs[i]) in model._pieces:
            lows[i] = max(lows[i], model._pieces_lower(int(pairs[i])))
    return lows - model._margin[pairs]


def _interval_contact(model: PathCollisions, ends: tuple[NDArray[np.float64], NDArray[np.float64]],
                      lows: tuple[NDArray[np.float64], NDArray[np.float64]], free: bool, held: Held, below: list[int],
                      pairs: NDArray[np.int64], bound: NDArray[np.float64]) -> tuple[float, tuple[str, str]] | None:
    """The first contact inside the interval between two steps ``ends`` (the second placed, ``free`` when nothing
    touches there): the pairs whose ``lows`` (:func:`_step_lowers`) do not certify it against their motion ``bound``
    (:func:`_certified`) take their meshes' distances at the second step when it is free (``lows[1]`` raised in
    place: the next interval starts there), and those still open are bisected (:func:`_between_steps`)."""
    near = ~_certified(lows[0], lows[1], bound)
    if near.any() and free:
        lows[1][near] = _exact_lowers(model, pairs[near], lows[1][near])
        near = ~_certified(lows[0], lows[1], bound)
    if not near.any():
        return None
    return _between_steps(model, ends, (lows[0][near], lows[1][near]), held, below, pairs[near], bound[near])


def _step_lowers(model: PathCollisions, pairs: NDArray[np.int64], q: NDArray[np.float64], motion: NDArray[np.float64]
                 ) -> NDArray[np.float64]:
    """Lower bounds [m] of the distances of ``pairs`` less their margins at a step's placed configuration ``q``: the
    bounding spheres' gaps (:meth:`PathCollisions._sphere_gaps`), and :func:`_lowers` where those are not above the
    pair's ``motion`` (the larger of its motion bounds over the intervals on either side): a pair beyond it is
    certified free on both by its spheres alone."""
    lows = model._sphere_gaps(q)[pairs] - model._margin[pairs]
    near = np.flatnonzero(lows <= motion)
    if near.size:
        lows[near] = np.maximum(lows[near], _lowers(model, pairs[near]))
    return lows


def _exact_lowers(model: PathCollisions, pairs: NDArray[np.int64], lows: NDArray[np.float64]) -> NDArray[np.float64]:
    """``lows`` of ``pairs`` (:func:`_lowers`) raised to their meshes' distances less their margins, at a placed
    configuration where no pair is in contact (coal's distance is then the meshes' own, less its GJK tolerance times
    (1 + the distance), where GJK stops): for the pairs whose hulls
    cannot certify an interval (a hull far from its mesh, the xArm7's link 4 near the box, would need bisections
    down to the resolution)."""
    gd, exact = model.geom_data, []
    for c in pairs.tolist():
        d = model._exact(c)
        exact.append(d - float(gd.distanceRequests[c].gjk_tolerance) * (1.0 + abs(d)))  # GJK's stop, rounding in
    return np.maximum(lows, np.array(exact) - model._margin[pairs])


def _certified(low0: NDArray[np.float64], low1: NDArray[np.float64], bound: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Where a pair cannot touch inside an interval: the lower bounds ``low0``, ``low1`` [m] of its distance less its
    margin at the two ends against ``bound``, how far its geometries can move relative to each other over it (the
    joints move linearly in the interval's parameter, so the distance d(u) changes by at most ``bound * |du|``). A
    contact at u* would need d(0) <= bound u* and d(1) <= bound (1 - u*), so their sum <= bound: certified where
    ``low0 + low1 > bound``, or where either end alone exceeds it."""
    return (low0 + low1 > bound) | (np.maximum(low0, low1) > bound)


def _between_steps(model: PathCollisions, ends: tuple[NDArray[np.float64], NDArray[np.float64]],
                   lows: tuple[NDArray[np.float64], NDArray[np.float64]], held: Held, below: list[int],
                   pairs: NDArray[np.int64], bound: NDArray[np.float64], depth: int = 0
                   ) -> tuple[float, tuple[str, str]] | None:
    """The first contact inside the interval between the configurations ``ends``, for ``pairs`` whose distance
    bounds at the ends (``lows``, :func:`_lowers`) do not certify it free against their motion ``bound``
    (:func:`_certified`): the midpoint checked, then the first half with its pairs still not certified against half
    the motion, the midpoint's own contact, the second half; (the fraction of the interval, the bodies). Only
    ``pairs`` are checked at the midpoints: the others are free over the interval."""
    if not pairs.size or depth >= MAX_BISECTIONS or float(np.max(bound)) <= RESOLUTION:
        return None
    mid = pin.interpolate(model.arm.model, ends[0], ends[1], 0.5)
    _place_at(model, mid, held)
    hit = _contact(model, below, pairs)  # the other pairs are certified free over the interval
    half, at_mid = bound * 0.5, _lowers(model, pairs)
    open_ = ~_certified(lows[0], at_mid, half) | ~_certified(at_mid, lows[1], half)
    if hit is None and open_.any():  # a free midpoint: the meshes' distances where the hulls leave a half open
        at_mid[open_] = _exact_lowers(model, pairs[open_], at_mid[open_])
    keep = ~_certified(lows[0], at_mid, half)
    found = _between_steps(model, (ends[0], mid), (lows[0][keep], at_mid[keep]), held, below, pairs[keep], half[keep],
                           depth + 1)
    if found is not None:  # a contact before the midpoint
        return 0.5 * found[0], found[1]
    if hit is not None:
        return 0.5, hit
    keep = ~_certified(at_mid, lows[1], half)
    found = _between_steps(model, (mid, ends[1]), (at_mid[keep], lows[1][keep]), held, below, pairs[keep], half[keep],
                           depth + 1)
    return None if found is None else (0.5 + 0.5 * found[0], found[1])


__all__ = ["DAMPING", "NEWTON_ITERATIONS", "NEWTON_TOLERANCE", "STEP", "ApproachPath", "approach_check",
           "approach_path", "first_contact", "pre_grasp_pose"]
