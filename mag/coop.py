"""Cooperative grasps: n arms holding one object, tuples of candidates and branches (docs/method.md#cooperating-arms).

Each arm's (candidate, branch) series is computed once (:func:`mag.series.pair_series`); tuples
are then combined with array operations, so the physics grows with arms x candidates x branches
and only the cheap combination grows with the number of tuples.
"""

from __future__ import annotations

import csv
import dataclasses
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mag._atomic import atomic_text
from mag.exceptions import TaskError, UsageError
from mag.ik import solver_for
from mag.indices import LcOption, grasp_matrix, inverse_condition_number
from mag.kinematics import ee_trajectories
from mag.results import RankedResult, fmt, fmt_pos
from mag.scene import LoadSharing, Scene
from mag.scoring import Weights, dexterity_term, energy_term, mag_index, parse_weights, time_average
from mag.series import PairSeries, SeriesJob, pair_series
from mag.task import ObjectTrajectory, TaskSpace

CHUNK = 4096
"""Tuples combined per batch (bounds memory for min-norm load sharing)."""


@dataclass(frozen=True)
class CoopEvaluation(RankedResult):
    """MAG of T cooperative grasps (ordered tuples of candidates, one branch per arm) of n arms.

    Attributes:
        scene: Scene name. arm_names: (n,) names. weights, lc, load_sharing: as evaluated.
        t: (K,) sample times [s].
        ids: (T, n) candidate ids per arm. branches: (T, n) branch names. r_p: (T, n, 3) grasp points [m].
        feasible: (T,). reasons: (T,) ``arm i (name): ...`` or "".
        C, D, R, MAG: (T,) indices (NaN for infeasible tuples).
        pair_index: (T, n) index of each arm's pair in ``series[i]``.
        series: per arm, its (candidate, branch) series (load share 1/n, or no payload for min-norm).
        space: task space. r_world: (C, K, 3) grasp points seen from the COM, world axes [m].
        wrench: (K, 6) object wrench at the COM [N; N m] (used by min-norm load sharing).
        object_name, outline: the object's name and planar outline (object frame) [m], for pictures.
        notes: what was dropped or capped (pre-filter, cap on tuples).
    """

    scene: str
    arm_names: tuple[str, ...]
    weights: Weights
    lc: LcOption
    load_sharing: LoadSharing
    t: NDArray[np.float64]
    ids: NDArray[np.int64]
    branches: NDArray[np.str_]
    r_p: NDArray[np.float64]
    feasible: NDArray[np.bool_]
    reasons: NDArray[np.str_]
    C: NDArray[np.float64]
    D: NDArray[np.float64]
    R: NDArray[np.float64]
    MAG: NDArray[np.float64]
    pair_index: NDArray[np.int64]
    series: tuple[PairSeries, ...]
    space: TaskSpace
    r_world: NDArray[np.float64]
    wrench: NDArray[np.float64]
    object_name: str = ""
    outline: NDArray[np.float64] | None = None
    notes: tuple[str, ...] = ()

    def ranking(self) -> NDArray[np.int64]:
        """Indices of the feasible tuples, best MAG first (ties: enumeration order)."""
        return self.ranking_indices()

    def best(self) -> int:
        """Index of the best tuple (highest MAG)."""
        return self.best_index()

    @property
    def n_arms(self) -> int:
        """Number of arms."""
        return len(self.arm_names)

    def label(self, i: int) -> tuple[str, str]:
        """``("12|40", "positive|negative")`` of tuple ``i``."""
        return ("|".join(str(int(x)) for x in self.ids[i]), "|".join(str(b) for b in self.branches[i]))

    def row(self, i: int) -> dict[str, object]:
        """Tuple ``i`` as a plain dict."""
        ids, branches = self.label(i)
        out: dict[str, object] = {"ids": ids, "branches": branches}
        for a in range(self.n_arms):
            out[f"rx_{a + 1}"], out[f"ry_{a + 1}"], out[f"rz_{a + 1}"] = (float(v) for v in self.r_p[i, a])
        out.update(feasible=bool(self.feasible[i]), reason=str(self.reasons[i]), C=float(self.C[i]),
                   D=float(self.D[i]), R=float(self.R[i]), MAG=float(self.MAG[i]))
        return out

    def reweight(self, weights: str | Weights | tuple[float, float, float]) -> CoopEvaluation:
        """Same C, D, R with other weights."""
        w = parse_weights(weights)
        return dataclasses.replace(self, weights=w, MAG=mag_index(self.C, self.D, self.R, w))

    def to_arrays(self) -> dict[str, NDArray]:
        """Plain numpy arrays of the per-tuple columns."""
        return {"ids": self.ids.copy(), "branches": self.branches.copy(), "r_p": self.r_p.copy(),
                "feasible": self.feasible.copy(), "reason": self.reasons.copy(), "C": self.C.copy(),
                "D": self.D.copy(), "R": self.R.copy(), "MAG": self.MAG.copy(), "t": self.t.copy()}

    def columns(self) -> list[str]:
        """CSV header: ids, branches, rx_i, ry_i, rz_i per arm, feasible, reason, C, D, R, MAG."""
        cols = ["ids", "branches"]
        for a in range(1, self.n_arms + 1):
            cols += [f"rx_{a}", f"ry_{a}", f"rz_{a}"]
        return cols + ["feasible", "reason", "C", "D", "R", "MAG"]

    def to_csv(self, path: str | Path) -> None:
        """Write one row per tuple (atomic); grasp points [m] rounded to 1e-12."""
        with atomic_text(path) as fh:
            w = csv.writer(fh, lineterminator="\n")
            w.writerow(self.columns())
            for i in range(len(self)):
                ids, branches = self.label(i)
                pos = [fmt_pos(v) for a in range(self.n_arms) for v in self.r_p[i, a]]
                w.writerow([ids, branches, *pos, "true" if self.feasible[i] else "false", self.reasons[i],
                            fmt(self.C[i]), fmt(self.D[i]), fmt(self.R[i]), fmt(self.MAG[i])])

    def trace_to_csv(self, path: str | Path, top: int = 5) -> None:
        """Per-sample values of the ``top`` best tuples, one row per (tuple, arm, sample) (atomic).

        Columns: ``ids, branches, arm, k, t`` [s], ``q_j`` [rad], ``qd_j`` [rad/s], ``qdd_j`` [rad/s^2],
        ``tau_j`` [N m] (this arm's share), ``D`` and ``P`` [W] of the arm. With min-norm load sharing the
        torques are the arm's RNEA without payload plus ``J^T f_i``.
        """
        chosen = self.ranking()[:top]
        taus = _tuple_torques(self, chosen)
        with atomic_text(path) as fh:
            w = csv.writer(fh, lineterminator="\n")
            nv_max = max(s.qd.shape[-1] for s in self.series)
            nq_max = max(s.q.shape[-1] for s in self.series)
            w.writerow(["ids", "branches", "arm", "k", "t"] + [f"q_{j}" for j in range(nq_max)]
                       + [f"qd_{j}" for j in range(nv_max)] + [f"qdd_{j}" for j in range(nv_max)]
                       + [f"tau_{j}" for j in range(nv_max)] + ["D", "P"])
            for n, i in enumerate(chosen):
                ids, branches = self.label(i)
                for a, s in enumerate(self.series):
                    p = self.pair_index[i, a]
                    tau = taus[a][n]
                    power = np.abs(tau * s.qd[p]).sum(axis=-1)
                    for k, tk in enumerate(self.t):
                        pad_q = [""] * (nq_max - s.q.shape[-1])
                        pad_v = [""] * (nv_max - s.qd.shape[-1])
                        w.writerow([ids, branches, self.arm_names[a], k, repr(float(tk))]
                                   + [fmt(v) for v in s.q[p, k]] + pad_q + [fmt(v) for v in s.qd[p, k]] + pad_v
                                   + [fmt(v) for v in s.qdd[p, k]] + pad_v + [fmt(v) for v in tau[k]] + pad_v
                                   + [fmt(s.D[p, k]), fmt(power[k])])


# ---------------------------------------------------------------------------------------------- helpers
def object_wrench(obj_mass: float, inertia: NDArray[np.float64], path: ObjectTrajectory,
                  gravity: NDArray[np.float64]) -> NDArray[np.float64]:
    """(K, 6) wrench the arms must apply at the COM, world axes: ``[m (a - g); I_w alpha + w x I_w w]``."""
    Iw = path.R @ inertia @ np.swapaxes(path.R, 1, 2)
    Iw_w = np.einsum("kij,kj->ki", Iw, path.omega)
    moment = np.einsum("kij,kj->ki", Iw, path.alpha) + np.cross(path.omega, Iw_w)
    return np.hstack([obj_mass * (path.a - gravity), moment])


def _stacked_cn(scene: Scene, cand: NDArray[np.int64], space: TaskSpace, lc: LcOption) -> NDArray[np.float64]:
    """CN = sigma_min / sigma_max of [G_hat_1 ... G_hat_n] per tuple of candidate indices (object frame)."""
    r = np.array([c.r_p for c in scene.candidates])
    G = grasp_matrix(r, space, lc)  # (C, m, m)
    out = np.empty(len(cand))
    for s in range(0, len(cand), 8 * CHUNK):
        block = cand[s:s + 8 * CHUNK]
        stacked = np.concatenate([G[block[:, a]] for a in range(block.shape[1])], axis=2)
        out[s:s + 8 * CHUNK] = inverse_condition_number(stacked)
    return out


def _min_norm_torques(series: tuple[PairSeries, ...], tuples: NDArray[np.int64],
                      r_world: NDArray[np.float64], wrench: NDArray[np.float64], space: TaskSpace
                      ) -> list[NDArray[np.float64]]:
    """Per arm (Tc, K, nv) torques ``RNEA_i (no payload) + J_i^T f_i`` with ``f = G^+ w`` (no internal force)."""
    rows = list(space.rows)
    w = wrench[:, rows]
    Gs = []
    for a, s in enumerate(series):
        cand = s.candidate_index[tuples[:, a]]
        Gs.append(grasp_matrix(r_world[cand], space))  # (Tc, K, m, m)
    GGt = np.sum([G @ np.swapaxes(G, -1, -2) for G in Gs], axis=0)
    y = np.linalg.solve(GGt, np.broadcast_to(w, GGt.shape[:-1])[..., None])  # (Tc, K, m, 1)
    out = []
    for a, s in enumerate(series):
        p = tuples[:, a]
        f = np.swapaxes(Gs[a], -1, -2) @ y  # (Tc, K, m, 1)
        out.append(s.tau[p] + (np.swapaxes(s.J[p], -1, -2) @ f)[..., 0])
    return out


def _tuple_torques(ev: CoopEvaluation, chosen: NDArray[np.int64]) -> list[NDArray[np.float64]]:
    """Per arm (len(chosen), K, nv) torques of chosen tuples."""
    if ev.load_sharing is LoadSharing.EQUAL:
        return [s.tau[ev.pair_index[chosen, a]] for a, s in enumerate(ev.series)]
    return _min_norm_torques(ev.series, ev.pair_index[chosen], ev.r_world, ev.wrench, ev.space)


# ---------------------------------------------------------------------------------------------- tuples
TUPLE_CHUNK = 1 << 17
"""Tuples enumerated and scored per block: the full product of the arms' pairs is never built."""


def _tuple_blocks(scene: Scene, series: list[PairSeries], pools: list[NDArray[np.int64]], min_distance: float
                  ) -> Iterator[NDArray[np.int64]]:
    """Blocks of (T_b, n) pair indices of the ordered tuples with distinct candidates (and the minimum
    distance), in the order of ``meshgrid(*pools, indexing="ij")`` (C order over the pools)."""
    sizes = [len(p) for p in pools]
    total = int(np.prod([float(s) for s in sizes])) if sizes else 0
    r = np.array([c.r_p for c in scene.candidates])
    n = len(series)
    for start in range(0, total, TUPLE_CHUNK):
        flat = np.arange(start, min(total, start + TUPLE_CHUNK), dtype=np.int64)
        idx = np.unravel_index(flat, sizes)
        tuples = np.stack([pools[a][idx[a]] for a in range(n)], axis=1).astype(np.int64)
        cand = np.stack([series[a].candidate_index[tuples[:, a]] for a in range(n)], axis=1)
        keep = np.ones(len(tuples), dtype=bool)
        for a in range(n):
            for b in range(a + 1, n):
                keep &= cand[:, a] != cand[:, b]
                if min_distance > 0:
                    keep &= np.linalg.norm(r[cand[:, a]] - r[cand[:, b]], axis=1) >= min_distance
        if keep.any():
            yield tuples[keep]


def _feasible_and_reasons(scene: Scene, series: list[PairSeries], tuples: NDArray[np.int64]
                          ) -> tuple[NDArray[np.bool_], NDArray[np.object_]]:
    """Per tuple: all arms feasible, else the reason of the first arm that is not."""
    feasible = np.ones(len(tuples), dtype=bool)
    reasons = np.full(len(tuples), "", dtype=object)
    for a in range(len(series) - 1, -1, -1):
        bad = ~series[a].feasible[tuples[:, a]]
        feasible &= ~bad
        if bad.any():
            text = series[a].reasons  # a property: build the texts once per arm and block
            for i in np.flatnonzero(bad):
                reasons[i] = f"arm {a + 1} ({scene.arms[a].name}): {text[tuples[i, a]]}"
    return feasible, reasons


def _powers(series: list[PairSeries], ft: NDArray[np.int64], r_world: NDArray[np.float64],
            wrench: NDArray[np.float64], space: TaskSpace) -> list[NDArray[np.float64]]:
    """Per arm (len(ft), K) actuator power of feasible tuples under min-norm load sharing [W]."""
    K = series[0].qd.shape[1]
    powers = [np.empty((len(ft), K)) for _ in series]
    for s0 in range(0, len(ft), CHUNK):
        block = ft[s0:s0 + CHUNK]
        taus = _min_norm_torques(tuple(series), block, r_world, wrench, space)
        for a, tau in enumerate(taus):
            powers[a][s0:s0 + CHUNK] = np.abs(tau * series[a].qd[block[:, a]]).sum(axis=-1)
    return powers


@dataclass(frozen=True)
class _Scored:
    """The tuples kept for the result, with their indices, and the notes."""

    tuples: NDArray[np.int64]
    cand: NDArray[np.int64]
    feasible: NDArray[np.bool_]
    reasons: NDArray[np.object_]
    C: NDArray[np.float64]
    D: NDArray[np.float64]
    R: NDArray[np.float64]
    MAG: NDArray[np.float64]
    notes: list[str]


def _score_tuples(scene: Scene, series: list[PairSeries], prefilter: bool, min_distance: float,
                  sharing: LoadSharing, cap: int | None, w: Weights, t: NDArray[np.float64],
                  r_world: NDArray[np.float64], wrench: NDArray[np.float64], where: str | Path) -> _Scored:
    """Score every ordered tuple in blocks (two passes: the per-arm normalisers, then the indices) and keep
    all of them, or only the best ``cap`` feasible ones, without building the full product."""
    from mag import budget

    n, K, space = len(series), len(t), scene.task.space
    min_norm = sharing is LoadSharing.MIN_NORM
    pools = [np.flatnonzero(s.feasible) if prefilter else np.arange(len(s.branches)) for s in series]
    # Pass 1: count the tuples, mark the pairs used by feasible tuples, and (min-norm) each arm's P_max(t).
    n_valid = n_feasible = 0
    used = [np.zeros(len(s.branches), dtype=bool) for s in series]
    P_max = [np.full(K, -np.inf) for _ in series]
    for tuples in _tuple_blocks(scene, series, pools, min_distance):
        feasible, _ = _feasible_and_reasons(scene, series, tuples)
        n_valid += len(tuples)
        n_feasible += int(feasible.sum())
        ft = tuples[feasible]
        for a in range(n):
            used[a][ft[:, a]] = True
        if min_norm and len(ft):
            for a, P in enumerate(_powers(series, ft, r_world, wrench, space)):
                P_max[a] = np.maximum(P_max[a], P.max(axis=0))
    if n_valid == 0:
        raise TaskError("no tuple of distinct candidates satisfies the minimum distance; expected a smaller "
                        "min_distance", source=where, field="min_distance")
    if n_feasible == 0:
        raise TaskError("no feasible tuple; every combination has an arm that cannot follow the task", source=where)
    capped = cap is not None and cap < n_feasible
    listed = cap if cap is not None and capped else n_valid
    budget.check(budget.tuple_bytes(listed, n, K, False), f"{listed} tuples listed", source=where)
    dbar, rbar = [], []
    for a, s in enumerate(series):
        dbar.append(time_average(dexterity_term(np.nan_to_num(s.D), s.D[used[a]].max(axis=0)), t))
        if not min_norm:
            rbar.append(time_average(energy_term(np.nan_to_num(s.P), s.P[used[a]].max(axis=0)), t))
    # Pass 2: the indices of every tuple; keep all, or merge each block into the best ``cap``.
    parts: list[tuple] = []
    offset = 0
    for tuples in _tuple_blocks(scene, series, pools, min_distance):
        feasible, reasons = _feasible_and_reasons(scene, series, tuples)
        cand = np.stack([series[a].candidate_index[tuples[:, a]] for a in range(n)], axis=1)
        C = _stacked_cn(scene, cand, space, scene.lc)
        ft = tuples[feasible]
        D_terms = np.zeros(len(ft))
        R_terms = np.zeros(len(ft))
        for a in range(n):
            D_terms += dbar[a][ft[:, a]]
            if not min_norm:
                R_terms += rbar[a][ft[:, a]]
        if min_norm and len(ft):
            for a, P in enumerate(_powers(series, ft, r_world, wrench, space)):
                R_terms += time_average(energy_term(P, P_max[a]), t)
        D = np.full(len(tuples), np.nan)
        R = np.full(len(tuples), np.nan)
        D[feasible] = D_terms / n
        R[feasible] = R_terms / n
        C = np.where(feasible, C, np.nan)
        MAG = mag_index(C, D, R, w)
        pos = offset + np.arange(len(tuples))
        offset += len(tuples)
        block: tuple[Any, ...] = (pos, tuples, cand, feasible, reasons, C, D, R, MAG)
        if capped:
            block = tuple(x[feasible] for x in block)
            if parts:
                block = tuple(np.concatenate([x, y]) for x, y in zip(parts[0], block, strict=True))
            order = np.lexsort((block[0], -block[8]))[:cap]  # best MAG first, ties by position
            parts = [tuple(x[order] for x in block)]
        else:
            parts.append(block)
    merged = tuple(np.concatenate([p[k] for p in parts]) for k in range(9))
    if capped:
        order = np.argsort(merged[0], kind="stable")  # back to enumeration order
        merged = tuple(x[order] for x in merged)
    notes = []
    if capped:
        notes.append(f"cap: kept the best {cap} of {n_feasible} feasible tuples "
                     f"({n_valid - n_feasible} infeasible not listed)")
    _, tuples, cand, feasible, reasons, C, D, R, MAG = merged
    return _Scored(tuples, cand, feasible, reasons, C, D, R, MAG, notes)


# ---------------------------------------------------------------------------------------------- evaluation
def evaluate_scene(
    scene: Scene,
    *,
    weights: str | Weights | tuple[float, float, float] | None = None,
    load_sharing: LoadSharing | str | None = None,
    min_distance: float | None = None,
    max_tuples: int | None = None,
    prefilter: bool | None = None,
    progress: Callable[[int, int], None] | None = None,
    jobs: int | None = 1,
) -> CoopEvaluation:
    """Score every ordered tuple of distinct candidates (one per arm) with a branch per arm.

    Args:
        scene: The scene (arms with base poses, object, task, candidates).
        weights: Override of the scene's weights.
        load_sharing: ``equal`` (each arm carries 1/n of the object, fused to its last link) or
            ``min-norm`` (the object wrench distributed by ``G^+``, no internal force).
        min_distance: Minimum distance between two arms' grasp points [m].
        max_tuples: Keep only the best ``max_tuples`` feasible tuples in the result (all are scored).
        prefilter: Drop each arm's infeasible pairs before forming tuples (reported in ``notes``).
        progress: Called as ``progress(done, total)`` over arms.
        jobs: Worker processes over each arm's candidates (None: all cores); results do not depend on it.

    Raises:
        UsageError: more arms than candidates, bad weights.
        TaskError: an arm reaches no candidate, or no tuple is feasible.
    """
    from mag import budget
    from mag.evaluate import branch_bound, check_jobs, check_lc

    if not isinstance(scene, Scene):
        raise UsageError(f"got {type(scene).__name__}; expected a Scene (mag.load_scene)", field="scene")
    w = parse_weights(weights if weights is not None else scene.weights)
    try:
        sharing = LoadSharing(load_sharing) if load_sharing is not None else scene.load_sharing
    except ValueError:
        raise UsageError(f"got {load_sharing!r}; expected equal or min-norm", field="load_sharing") from None
    min_d = scene.min_distance if min_distance is None else min_distance
    if isinstance(min_d, bool) or not isinstance(min_d, (int, float, np.floating, np.integer)) \
            or not np.isfinite(min_d) or min_d < 0:
        raise UsageError(f"got {min_d!r}; expected a distance >= 0 in m", field="min_distance")
    min_d = float(min_d)
    cap = scene.max_tuples if max_tuples is None else max_tuples
    if cap is not None and (isinstance(cap, bool) or not isinstance(cap, (int, np.integer)) or cap < 1):
        raise UsageError(f"got {cap!r}; expected a positive number of tuples", field="max_tuples")
    check_lc(scene.lc)
    if not scene.arms:
        raise UsageError("no arms; expected at least one arm", field="arms")
    pre = scene.prefilter if prefilter is None else prefilter
    n_jobs = check_jobs(jobs)
    n = len(scene.arms)
    where = scene.source or scene.name
    if n > len(scene.candidates):
        raise UsageError(f"{n} arms but {len(scene.candidates)} candidates; expected at least one distinct candidate "
                         "per arm", source=where, field="arms")
    task, obj = scene.task, scene.object
    space = task.space
    path = task.sample()
    K = len(path.t)
    series: list[PairSeries] = []
    notes: list[str] = []
    for a, arm in enumerate(scene.arms):
        if arm.robot.nv < len(space.rows):
            raise TaskError(f"arm {arm.name!r} has {arm.robot.nv} joints; a {space.value} task needs at least "
                            f"{len(space.rows)}", source=where, field="arms")
        cands = [dataclasses.replace(c, R_g=c.R_g @ arm.R_g) for c in scene.candidates]
        share = 1.0 / n if sharing is LoadSharing.EQUAL else 0.0
        solver = solver_for(arm.robot)
        branches = branch_bound(arm.robot, solver)
        budget.check(budget.pair_series_bytes(len(cands), branches, K, arm.robot.nq, arm.robot.nv),
                     f"arm {arm.name!r}: {len(cands)} candidates x {branches} IK branches x {K} samples",
                     source=where)
        job = SeriesJob(arm.robot, obj, path, tuple(cands), solver, space, np.asarray(task.gravity, dtype=float),
                        scene.lc, share, at_times=task.at_times)
        s = pair_series(job, jobs=n_jobs)
        if not s.feasible.any():
            common = Counter(w.kind.value for w in s.why if w is not None).most_common(1)[0][0]
            base = arm.robot.base_in_world
            raise TaskError(f"arm {arm.name!r}: no candidate is reachable from its base at "
                            f"{np.round(base.translation, 4).tolist()} m ({common}); expected a base from which "
                            "the arm reaches the object along the task", source=where, field="arms")
        if pre:
            dropped = int((~s.feasible).sum())
            notes.append(f"arm {a + 1} ({arm.name}): pre-filter dropped {dropped} of {len(s.reasons)} infeasible "
                         "(candidate, branch) pairs")
        series.append(s)
        if progress is not None:
            progress(a + 1, n)

    r_world = ee_trajectories(path, scene.candidates).r_world
    wrench = object_wrench(obj.mass, obj.inertia, path, task.gravity)
    scored = _score_tuples(scene, series, pre, min_d, sharing, cap, w, path.t, r_world, wrench, where)
    notes += scored.notes
    tuples, cand = scored.tuples, scored.cand
    r_p = np.array([c.r_p for c in scene.candidates])
    result = CoopEvaluation(
        scene=scene.name,
        arm_names=tuple(a.name for a in scene.arms),
        weights=w,
        lc=scene.lc,
        load_sharing=sharing,
        t=path.t,
        ids=np.array([[scene.candidates[c].id for c in row] for row in cand], dtype=np.int64).reshape(-1, n),
        branches=np.stack([series[a].branches[tuples[:, a]] for a in range(n)], axis=1),
        r_p=r_p[cand],
        feasible=scored.feasible,
        reasons=scored.reasons.astype(str),
        C=scored.C, D=scored.D, R=scored.R, MAG=scored.MAG,
        pair_index=tuples,
        series=tuple(series),
        space=space,
        r_world=r_world,
        wrench=wrench,
        object_name=obj.name,
        outline=obj.outline,
        notes=tuple(notes),
    )
    return result
