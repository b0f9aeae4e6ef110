"""Peaks between samples: actuator use and singularity checked on a refined time grid.

The scores (C, D, R) are time averages over the task's K samples. The feasibility flags are not:
a joint torque or speed that exceeds its limit, or a Jacobian that turns singular, between two
samples must be caught whatever K is. Around every sampled local maximum of the torque or speed
ratio (|tau_k| / effort_k, |qd_k| / velocity_k) above :data:`RATIO_FLOOR` that the samples do not
resolve (a sharp peak, or a smooth one whose parabola rises above it by more than
:data:`RESOLVED`), and every sampled local
minimum of the Jacobian's sigma_min / sigma_max below :data:`SINGULAR_WATCH`, and every sampled local maximum
of a joint's position within :data:`POSITION_WATCH` of its half range from its middle, the two adjacent
intervals are bisected :data:`LEVELS` times, following the peak: at each level the midpoints of
the intervals next to the current extreme are evaluated exactly (the task's path at that time,
IK corrected from a cubic Hermite guess of q, rates by differential kinematics, RNEA with the
payload). See docs/method.md#peaks-between-samples.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from mag._arrays import cross_rows
from mag.inputs.candidates import Candidate
from mag.inputs.robot import Robot
from mag.inputs.space import TaskSpace
from mag.inputs.task import ObjectTrajectory
from mag.physics.dynamics import BatchedRNEA, payload_torques
from mag.physics.ik.base import LIMIT_TOLERANCE, Targets
from mag.physics.ik.numerical import NumericalIK
from mag.physics.kinematics import joint_motion_held, joint_motion_stacked

LEVELS = 8
"""Bisections around each peak: the peak is located to dt / 2^LEVELS."""

RATIO_FLOOR = 0.1
"""Sampled torque or speed ratios below this are not refined (a limit is far)."""

RESOLVED = 2e-4
"""A smooth sampled peak whose parabola rises less than this fraction above it is resolved by the samples."""

SINGULAR_WATCH = 1e-3
"""Sampled sigma_min / sigma_max below this are refined (a singularity may sit between samples)."""

POSITION_WATCH = 0.97
"""Sampled joint positions this close to a limit (|q - mid| / half range) are refined: a joint may cross its limit
between samples (a sampled local maximum is refined where the cubic Hermite of q and qd between the samples next
to it comes within :data:`POSITION_REACH` of the limit)."""

POSITION_REACH = 1e-3
"""A sampled position peak is refined where the Hermite between its samples reaches this share of the half range
from the limit (``|q - mid| / half >= 1 - POSITION_REACH``)."""

POINT_JUMP = NumericalIK.jump_tolerance
"""Largest distance [rad] (any joint) of a refined point's IK solution from its Hermite guess."""


class PointCorrector(Protocol):
    """IK at M points from (M, nq) guesses: ``(q, converged)`` (:meth:`NumericalIK.solve_many`'s contract)."""

    def solve_many(self, robot: Robot, q0: NDArray[np.float64], targets: Targets, rows: list[int],
                   free: NDArray[np.bool_] | None = None, max_iterations: int | None = None
                   ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """(M, nq) configurations on the M targets nearest the guesses, and (M,) True where found."""
        ...


@dataclass(frozen=True)
class PeakCheck:
    """Extremes of one arm's pairs over the samples and the refined points.

    Attributes:
        tau_ratio: (N, nv) max over time of |tau_k| / effort_k (NaN for joints without a limit).
        qd_ratio: (N, nv) max over time of |qd_k| / velocity_k (NaN for joints without a limit).
        jacobian_ratio: (N,) min over time of sigma_min / sigma_max of the rates' Jacobian.
        t_jacobian: (N,) time of that minimum [s].
        refined: (N,) number of points evaluated between samples.
        t_limit: (N,) time [s] of the first refined point found outside a joint's position limits (NaN: none);
            limit_coordinate: (N,) its coordinate of q (-1: none); limit_value: (N,) q there [rad or m].
    """

    tau_ratio: NDArray[np.float64]
    qd_ratio: NDArray[np.float64]
    jacobian_ratio: NDArray[np.float64]
    t_jacobian: NDArray[np.float64]
    refined: NDArray[np.int64]
    t_limit: NDArray[np.float64] | None = None
    limit_coordinate: NDArray[np.int64] | None = None
    limit_value: NDArray[np.float64] | None = None


@dataclass(frozen=True)
class PointState:
    """Evaluated states of M (pair, time) points."""

    ok: NDArray[np.bool_]
    tau: NDArray[np.float64]
    qd: NDArray[np.float64]
    jacobian_ratio: NDArray[np.float64]
    q: NDArray[np.float64] | None = None


def _limits(values: NDArray[np.float64], limit: NDArray[np.float64]) -> NDArray[np.float64]:
    """(..., nv) |values| / limit, NaN where the joint has no positive finite limit."""
    limit = np.asarray(limit, dtype=float)
    use = np.isfinite(limit) & (limit > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(use, np.abs(values) / np.where(use, limit, 1.0), np.nan)


def _position_ratios(q: NDArray[np.float64], lower: NDArray[np.float64], upper: NDArray[np.float64]
                     ) -> NDArray[np.float64]:
    """(..., nq) ``|q - mid| / half range`` of each joint (above 1: outside its limits), NaN where a joint has no
    limits (lower >= upper, or not finite)."""
    use = np.isfinite(lower) & np.isfinite(upper) & (upper > lower)
    mid, half = np.where(use, 0.5 * (lower + upper), 0.0), np.where(use, 0.5 * (upper - lower), 1.0)
    with np.errstate(invalid="ignore"):
        return np.where(use, np.abs(q - mid) / half, np.nan)


def _reaches(q: NDArray[np.float64], qd: NDArray[np.float64], t: NDArray[np.float64], lower: NDArray[np.float64],
             upper: NDArray[np.float64], watch: tuple[int, str, float, float, float]) -> bool:
    """Whether the cubic Hermite of (N, K, nq) ``q`` and ``qd`` over the intervals next to a position ``watch``'s
    sample (15 points inside each) comes within :data:`POSITION_REACH` of its joint's limit."""
    i, name, tb = watch[0], watch[1], watch[2]
    j, k = int(name[3:]), int(np.argmin(np.abs(t - tb)))
    s = np.linspace(0.0, 1.0, 17)[1:-1]
    for a in (k - 1, k):
        if 0 <= a < len(t) - 1:
            one = np.ones((len(s), 1))
            H = _hermite(one * q[i, a], one * qd[i, a], one * q[i, a + 1], one * qd[i, a + 1],
                         np.full(len(s), t[a + 1] - t[a]), s)
            if np.any(_position_ratios(H, lower, upper)[:, j] >= 1.0 - POSITION_REACH):
                return True
    return False


def _max_ignoring_nan(values: NDArray[np.float64], axis: int) -> NDArray[np.float64]:
    """Maximum over ``axis`` ignoring NaN, -inf where all are NaN (``np.nanmax(..., initial=-inf)``'s values
    without its copy)."""
    return np.asarray(np.fmax.reduce(values, axis=axis, initial=-np.inf), dtype=np.float64)


def _path_point(at: ObjectTrajectory, r_p: NDArray[np.float64], R_g: NDArray[np.float64]
                ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """EE pose, twist and acceleration of M rigid grasps at M path points (docs/method.md#end-effector-path)."""
    r = np.einsum("mij,mj->mi", at.R, r_p)
    w, al = at.omega, at.alpha
    wr = cross_rows(w, r)
    v = at.v + wr
    a = at.a + cross_rows(al, r) + cross_rows(w, wr)
    p = at.p + r
    R = at.R @ R_g
    return p, R, np.concatenate([v, w], axis=1), np.concatenate([a, al], axis=1)


def _hermite(q0: NDArray[np.float64], v0: NDArray[np.float64], q1: NDArray[np.float64], v1: NDArray[np.float64],
             h: NDArray[np.float64], s: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cubic Hermite guess of q at fraction ``s`` of intervals of length ``h`` [s]."""
    s = s[:, None]
    h = h[:, None]
    return ((2 * s**3 - 3 * s**2 + 1) * q0 + (s**3 - 2 * s**2 + s) * h * v0 + (-2 * s**3 + 3 * s**2) * q1
            + (s**3 - s**2) * h * v1)


def evaluate_points(arm: Robot, space: TaskSpace, at: ObjectTrajectory, candidates: list[Candidate],
                    q_guess: NDArray[np.float64], held: list[tuple[int, ...]], rnea: BatchedRNEA,
                    mass: float, inertia: NDArray[np.float64], corrector: PointCorrector) -> PointState:
    """Exact states at M points: IK from the guesses, rates, torques with the payload (``arm`` is a unit's copy).

    A point counts only where the corrected q is within :data:`POINT_JUMP` of its guess."""
    rows = list(space.rows)
    M = len(q_guess)
    r_p = np.array([c.r_p for c in candidates]).reshape(M, 3)
    R_g = np.array([c.R_g for c in candidates]).reshape(M, 3, 3)
    p, R, twist, accel = _path_point(at, r_p, R_g)
    groups: dict[tuple[int, ...], list[int]] = {}
    for i, h in enumerate(held):
        groups.setdefault(h, []).append(i)
    free = np.ones((M, arm.nv), dtype=bool)
    for h, members in groups.items():
        if h:
            free[np.ix_(members, list(h))] = False
    q, ok = corrector.solve_many(arm, q_guess, Targets(R, p), rows, free, max_iterations=20)
    ok &= np.max(np.abs(q - q_guess), axis=1) < POINT_JUMP
    tau = np.full((M, arm.nv), np.nan)
    qd = np.full((M, arm.nv), np.nan)
    qdd = np.full((M, arm.nv), np.nan)
    ratio = np.full(M, np.nan)
    for key in sorted(groups):
        idx = np.array([i for i in groups[key] if ok[i]], dtype=int)
        if not idx.size:
            continue
        if key:
            mask = np.zeros(arm.nv, dtype=bool)
            mask[list(key)] = True
            motion = joint_motion_held(arm, q[idx], twist[idx], accel[idx], space, mask)
        else:
            motion = joint_motion_stacked(arm, q[idx], twist[idx], accel[idx], space)
        qd[idx], qdd[idx], ratio[idx] = motion.qd, motion.qdd, motion.jacobian_ratio
    moving = np.flatnonzero(np.all(np.isfinite(qd), axis=1))
    if moving.size:
        grasps = list({id(c): c for c in candidates}.values())
        slot = {id(c): g for g, c in enumerate(grasps)}
        owner = np.array([slot[id(candidates[i])] for i in moving.tolist()], dtype=np.int64)
        tau[moving] = payload_torques(rnea, mass, inertia, grasps, owner, q[moving], qd[moving], qdd[moving])
    return PointState(ok=ok, tau=tau, qd=qd, jacobian_ratio=ratio, q=q)


def _unresolved_peaks(values: NDArray[np.float64], floor: float, resolved: float | None) -> NDArray[np.bool_]:
    """(N, K) sampled local maxima of (N, K) ``values`` at or above ``floor`` (ends included) that the
    samples may not resolve.

    With ``resolved`` set, a peak is skipped when it is smooth: its second difference
    ``d2 = v[k-1] - 2 v[k] + v[k+1]`` is below a quarter of the value, and the parabola through the
    three samples rises above ``v[k]`` by less than ``resolved * v[k]`` (an end sample is skipped when
    the next two samples fall away smoothly).
    """
    v = np.where(np.isfinite(values), values, -np.inf)
    pad = np.full((len(v), 1), -np.inf)
    left = np.concatenate([pad, v[:, :-1]], axis=1)
    right = np.concatenate([v[:, 1:], pad], axis=1)
    peaks = (v >= left) & (v >= right) & (v >= floor)
    if resolved is None or v.shape[1] < 3:
        return peaks
    with np.errstate(invalid="ignore", divide="ignore"):
        j = np.clip(np.arange(v.shape[1]), 1, v.shape[1] - 2)  # ends use their neighbours' parabola
        a, b, c = v[:, j - 1], v[:, j], v[:, j + 1]
        d2 = a - 2 * b + c
        sharp = np.abs(d2) > 0.25 * np.abs(v)
        interior = np.arange(v.shape[1]) == j
        overshoot = np.where((d2 < 0) & interior, (c - a) ** 2 / (8 * np.abs(d2)), 0.0)
        unresolved = sharp | (overshoot > resolved * np.abs(v))
    return peaks & np.where(np.isfinite(unresolved), unresolved, False)


def check_peaks(arm: Robot, space: TaskSpace, t: NDArray[np.float64], at_times, candidates: list[Candidate],
                q: NDArray[np.float64], qd: NDArray[np.float64], tau: NDArray[np.float64],
                jacobian_ratio: NDArray[np.float64], held: list[tuple[int, ...]], feasible: NDArray[np.bool_],
                rnea: BatchedRNEA, mass: float, inertia: NDArray[np.float64],
                corrector: PointCorrector | None = None) -> PeakCheck:
    """Refine each feasible pair's torque, speed and singularity extremes between samples.

    Args:
        arm: The unit's copy of the arm (not written: payloads go into ``rnea``'s model).
        space: Task space.
        t: (K,) sample times [s].
        at_times: ``task.at_times``: the object path at any times (None: no refinement).
        candidates: (N,) each pair's candidate.
        q, qd, tau: (N, K, ...) the sampled series.
        jacobian_ratio: (N, K) sampled sigma_min / sigma_max of the rates' Jacobian.
        held: (N,) each pair's held joints.
        feasible: (N,) pairs to check.
        rnea: The unit's batched RNEA under the task's gravity (:func:`mag.physics.dynamics.batched_rnea`).
        mass, inertia: The payload this arm carries [kg, kg m^2 about its COM].
        corrector: IK at the refined points from their cubic Hermite guesses: the arm's analytic
            solver where it has one (exact solutions), else damped least squares (:class:`NumericalIK`).
    """
    N = len(q)
    effort, velocity = arm.model.effortLimit, arm.model.velocityLimit
    tau_r = _limits(tau, effort)  # (N, K, nv)
    qd_r = _limits(qd, velocity)
    out_tau, out_qd, out_jac, out_tj = _sampled_extremes(t, tau_r, qd_r, jacobian_ratio, feasible)
    refined = np.zeros(N, dtype=np.int64)
    if at_times is None or arm.nq != arm.nv or N == 0:
        return PeakCheck(out_tau, out_qd, out_jac, out_tj, refined)
    corrector = NumericalIK() if corrector is None else corrector
    lower, upper = arm.model.lowerPositionLimit, arm.model.upperPositionLimit
    limit = _LimitFound.start(N)
    watches = [w for w in _initial_watches(t, tau_r, qd_r, jacobian_ratio, feasible, _position_ratios(q, lower, upper))
               if not w[1].startswith("pos") or _reaches(q, qd, t, lower, upper, w)]  # a limit the Hermite nears
    for _ in range(LEVELS):
        points = _watch_points(watches, t)
        if not points:
            break
        pair, tp = np.array([p[0] for p in points]), np.array([p[1] for p in points])
        kk = np.clip(np.searchsorted(t, tp) - 1, 0, len(t) - 2)
        h = t[kk + 1] - t[kk]
        guess = _hermite(q[pair, kk], qd[pair, kk], q[pair, kk + 1], qd[pair, kk + 1], h, (tp - t[kk]) / h)
        state = evaluate_points(arm, space, at_times(tp), [candidates[i] for i in pair], guess,
                                [held[i] for i in pair], rnea, mass, inertia, corrector)
        tau_pj, qd_pj = _limits(state.tau, effort), _limits(state.qd, velocity)
        jac_p = np.where(state.ok, state.jacobian_ratio, 0.0)
        np.add.at(refined, pair, 1)
        np.fmax.at(out_tau, pair, tau_pj)
        np.fmax.at(out_qd, pair, qd_pj)
        for row in np.flatnonzero(jac_p < out_jac[pair]).tolist():
            i = int(pair[row])
            if jac_p[row] < out_jac[i]:
                out_jac[i], out_tj[i] = jac_p[row], tp[row]
        value_of = {"tau": _max_ignoring_nan(tau_pj, 1), "qd": _max_ignoring_nan(qd_pj, 1),
                    "jac": -np.log10(np.maximum(jac_p, 1e-300)), **limit.record(pair, tp, state, lower, upper)}
        watches = _moved_watches(watches, points, value_of)
    return PeakCheck(out_tau, out_qd, out_jac, out_tj, refined, limit.t, limit.coordinate, limit.value)


@dataclass
class _LimitFound:
    """Per pair, the earliest refined point outside a joint's position limits (beyond ``LIMIT_TOLERANCE``)."""

    t: NDArray[np.float64]
    coordinate: NDArray[np.int64]
    value: NDArray[np.float64]

    @classmethod
    def start(cls, N: int) -> _LimitFound:
        """None found yet for N pairs."""
        return cls(np.full(N, np.nan), np.full(N, -1, dtype=np.int64), np.full(N, np.nan))

    def record(self, pair: NDArray[np.int64], tp: NDArray[np.float64], state: PointState,
               lower: NDArray[np.float64], upper: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
        """Keep the evaluated points (pair ``pair``, time ``tp``) outside the limits; their position ratios per
        joint, as the watches' values (``pos<j>``; -inf where not evaluated)."""
        q = np.where(state.ok[:, None], state.q if state.q is not None else np.nan, np.nan)
        with np.errstate(invalid="ignore"):
            out = (q < lower - LIMIT_TOLERANCE) | (q > upper + LIMIT_TOLERANCE)
        for row in np.flatnonzero(out.any(axis=1)).tolist():
            i, j = int(pair[row]), int(np.argmax(out[row]))
            if not tp[row] >= self.t[i]:  # NaN (none yet) or earlier
                self.t[i], self.coordinate[i], self.value[i] = tp[row], j, q[row, j]
        ratio = _position_ratios(q, lower, upper)
        return {f"pos{j}": np.where(np.isfinite(ratio[:, j]), ratio[:, j], -np.inf) for j in range(q.shape[1])}


_Watch = tuple[int, str, float, float, float]
"""One watch per (pair, quantity, sampled extreme): pair, quantity ("tau", "qd", "jac", "pos<j>"), the current best
time [s], the half-width of the bracket around it [s], and the value there."""


def _sampled_extremes(t: NDArray[np.float64], tau_r: NDArray[np.float64], qd_r: NDArray[np.float64],
                      jacobian_ratio: NDArray[np.float64], feasible: NDArray[np.bool_]
                      ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Per pair over the samples: peak torque and speed ratios (N, nv) (NaN for infeasible pairs), the
    smallest Jacobian ratio (N,) and its time (N,) [s]."""
    out_tau = _max_ignoring_nan(np.where(feasible[:, None, None], tau_r, np.nan), 1)
    out_qd = _max_ignoring_nan(np.where(feasible[:, None, None], qd_r, np.nan), 1)
    out_tau = np.where(np.isfinite(out_tau), out_tau, np.nan)
    out_qd = np.where(np.isfinite(out_qd), out_qd, np.nan)
    jac = np.where(feasible[:, None], jacobian_ratio, np.inf)
    k_min = np.argmin(jac, axis=1)
    return out_tau, out_qd, jac[np.arange(len(jac)), k_min], t[k_min]


def _initial_watches(t: NDArray[np.float64], tau_r: NDArray[np.float64], qd_r: NDArray[np.float64],
                     jacobian_ratio: NDArray[np.float64], feasible: NDArray[np.bool_],
                     position: NDArray[np.float64] | None = None) -> list[_Watch]:
    """A watch at every unresolved sampled peak of a feasible pair's torque, speed and -log10(Jacobian
    ratio), and at every sampled local maximum of its joints' (N, K, nq) ``position`` ratios near a limit,
    bracketed by the longer sample interval next to it."""
    dt = np.diff(t)
    series = {"tau": _max_ignoring_nan(np.where(feasible[:, None, None], tau_r, np.nan), 2),
              "qd": _max_ignoring_nan(np.where(feasible[:, None, None], qd_r, np.nan), 2),
              "jac": np.where(feasible[:, None], -np.log10(np.maximum(jacobian_ratio, 1e-300)), -np.inf)}
    floors = {"tau": RATIO_FLOOR, "qd": RATIO_FLOOR, "jac": -np.log10(SINGULAR_WATCH)}
    if position is not None:  # per joint: a joint held near its limit must not hide another moving near its own
        for j in np.flatnonzero(np.any(np.isfinite(position), axis=(0, 1))).tolist():
            series[f"pos{j}"], floors[f"pos{j}"] = np.where(feasible[:, None], position[..., j], np.nan), POSITION_WATCH
    width_at = np.maximum(np.r_[0.0, dt], np.r_[dt, 0.0])  # (K,) the longer interval next to each sample
    watches: list[_Watch] = []
    for name, values in series.items():
        position_peak = name.startswith("pos")
        mask = _unresolved_peaks(values, floors[name], None if name == "jac" or position_peak else RESOLVED)
        if position_peak:  # a joint standing still (a plateau: a held joint) does not cross its limit
            mask &= _moving(values)
        for i, k in zip(*np.nonzero(mask), strict=True):
            watches.append((int(i), name, float(t[k]), float(width_at[k]), float(values[i, k])))
    return watches


def _moving(values: NDArray[np.float64]) -> NDArray[np.bool_]:
    """(N, K) samples of (N, K) ``values`` that differ from a neighbour (not inside a plateau)."""
    v = np.where(np.isfinite(values), values, -np.inf)
    pad = np.full((len(v), 1), np.nan)
    left, right = np.concatenate([pad, v[:, :-1]], axis=1), np.concatenate([v[:, 1:], pad], axis=1)
    with np.errstate(invalid="ignore"):
        return (v > left) | (v > right)


def _watch_points(watches: list[_Watch], t: NDArray[np.float64]) -> list[tuple[int, float]]:
    """The (pair, time) points halfway to each edge of each watch's bracket, inside (t0, tK), once each."""
    points: list[tuple[int, float]] = []
    for i, _name, tb, width, _v in watches:
        for t_mid in (tb - 0.5 * width, tb + 0.5 * width):
            if t[0] < t_mid < t[-1]:
                points.append((i, t_mid))
    return list(dict.fromkeys(points))  # a pair's torque and speed peaks may share a point


def _moved_watches(watches: list[_Watch], points: list[tuple[int, float]],
                   value_of: dict[str, NDArray[np.float64]]) -> list[_Watch]:
    """Each watch moved to the higher of its two evaluated points when that beats its value, bracket halved."""
    lookup: dict[tuple[int, float], int] = {(i, float(x)): row for row, (i, x) in enumerate(points)}
    moved = []
    for i, name, tb, width, v in watches:
        best_t, best_v = tb, v
        for tq in (tb - 0.5 * width, tb + 0.5 * width):
            hit = lookup.get((i, tq))
            if hit is not None and value_of[name][hit] > best_v:
                best_t, best_v = tq, float(value_of[name][hit])
        moved.append((i, name, best_t, 0.5 * width, best_v))
    return moved


__all__ = ["LEVELS", "RATIO_FLOOR", "SINGULAR_WATCH", "PeakCheck", "check_peaks", "evaluate_points"]
