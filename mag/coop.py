"""Cooperative grasps: n arms holding one object, tuples of candidates and branches (docs/method.md#cooperating-arms).

Each arm's (candidate, branch) series is computed once (:func:`mag.scoring.series.pair_series`); tuples
are then combined with array operations, so the physics grows with arms x candidates x branches
and only the cheap combination grows with the number of tuples.
"""

from __future__ import annotations

import bisect
import csv
import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mag._atomic import atomic_text
from mag.exceptions import InputFileError, MagError, TaskError, UsageError
from mag.feasibility.between_arms import BetweenArms, JointPaths, between_arms
from mag.feasibility.collisions import arm_collisions
from mag.feasibility.grasp_fit import centred_along, grasp_fit, hand_poses_in_tool
from mag.inputs.scene import LoadSharing, Scene, load_scene
from mag.inputs.task import TaskSpace
from mag.inputs.weights import Weights, parse_weights
from mag.options import check_cap, check_jobs, check_lc, check_min_distance
from mag.physics.ik.select import choose_ik
from mag.reasons import Reason
from mag.results.evaluation import (
    RankedResult,
    flags,
    fmt,
    fmt_column,
    fmt_pos_column,
    joint_angles,
    joint_layout,
    row_index,
)
from mag.scoring.indices import LcOption
from mag.scoring.load_sharing import min_norm_torques, object_wrench
from mag.scoring.pipeline import Run, RunOptions, arm_candidates, obstacles_of, run
from mag.scoring.series import PairSeries, collision_model
from mag.scoring.terms import mag_index
from mag.scoring.tuples import TupleCheck

__all__ = ["BETWEEN_ARMS", "CoopEvaluation", "check_arms_apart", "evaluate_scene", "object_wrench", "tuple_reasons"]

BETWEEN_ARMS = "between arms: "
"""Prefix of the reason of a tuple whose arms touch each other (the reason names the links and arms)."""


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
        arm_contacts: ``(tuple index, reason)`` of each tuple whose arms touch each other (otherwise
            feasible; docs/method.md#arms-against-each-other), in tuple order.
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
    arm_contacts: tuple[tuple[int, Reason], ...] = ()

    def __repr__(self) -> str:
        """One line: scene, arms, tuples, the best one (arrays are not printed)."""
        ranked = self.ranking()
        best = (f"best {'/'.join(self.label(int(ranked[0])))} MAG {float(self.MAG[ranked[0]]):.4f}"
                if ranked.size else "no feasible tuple")
        return (f"CoopEvaluation(scene={self.scene!r}, arms={list(self.arm_names)}, tuples={len(self)}, "
                f"feasible={int(np.sum(self.feasible))}, samples={len(self.t)}, {best})")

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

    def reason(self, i: int) -> Reason | None:
        """The reason against tuple ``i``: its arms touching each other, else its first infeasible arm's
        pair reason; None for a feasible tuple.

        Raises:
            IndexUsageError: ``i`` not an integer row of the result.
        """
        i = row_index(i, len(self))
        at = bisect.bisect_left(self.arm_contacts, i, key=lambda c: c[0])
        if at < len(self.arm_contacts) and self.arm_contacts[at][0] == i:
            return self.arm_contacts[at][1]
        for a, s in enumerate(self.series):
            w = s.why[int(self.pair_index[i, a])]
            if w is not None:
                return w
        return None

    def label(self, i: int) -> tuple[str, str]:
        """``("12|40", "positive|negative")`` of tuple ``i``.

        Raises:
            IndexUsageError: ``i`` not an integer row of the result.
        """
        i = row_index(i, len(self))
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
            ids = ["|".join(row) for row in zip(*([str(v) for v in col] for col in self.ids.T.tolist()), strict=True)]
            branches = ["|".join(row) for row in zip(*([str(b) for b in col] for col in self.branches.T), strict=True)]
            columns = [ids, branches,
                       *(fmt_pos_column(self.r_p[:, a, j]) for a in range(self.n_arms) for j in range(3)),
                       flags(self.feasible), list(self.reasons), *(fmt_column(v) for v in (self.C, self.D, self.R,
                                                                                          self.MAG))]
            w.writerows(zip(*columns, strict=True))

    def trace_to_csv(self, path: str | Path, top: int = 5) -> None:
        """Per-sample values of the ``top`` best feasible tuples (0: all of them, as ``--top 0`` prints all), one row
        per (tuple, arm, sample) (atomic).

        Columns: ``ids, branches, arm, k, t`` [s], ``q_j`` [rad] (a continuous joint's angle), ``qd_j`` [rad/s],
        ``qdd_j`` [rad/s^2], ``tau_j`` [N m] (this arm's share), ``D`` and ``P`` [W] of the arm. With min-norm load
        sharing the torques are the arm's RNEA without payload plus ``J^T f_i``.
        """
        if isinstance(top, bool) or not isinstance(top, (int, np.integer)) or top < 0:
            raise UsageError(f"got {top!r}; expected a number of tuples >= 0", field="top")
        chosen = self.ranking()[:top] if top else self.ranking()
        taus = _tuple_torques(self, chosen)
        with atomic_text(path) as fh:
            w = csv.writer(fh, lineterminator="\n")
            nv_max = max(s.qd.shape[-1] for s in self.series)
            layouts = [_joint_layout(s) for s in self.series]  # continuous joints: (cos, sin) -> their angle
            nq_max = max(s.q.shape[-1] if layout is None else len(layout) for s, layout in zip(self.series, layouts,
                                                                                              strict=True))
            w.writerow(["ids", "branches", "arm", "k", "t"] + [f"q_{j}" for j in range(nq_max)]
                       + [f"qd_{j}" for j in range(nv_max)] + [f"qdd_{j}" for j in range(nv_max)]
                       + [f"tau_{j}" for j in range(nv_max)] + ["D", "P"])
            for n, i in enumerate(chosen):
                ids, branches = self.label(i)
                for a, s in enumerate(self.series):
                    p = self.pair_index[i, a]
                    rows = s.joint_rows([p])
                    q, qd, qdd, tau = rows.q[0], rows.qd[0], rows.qdd[0], taus[a][n]
                    layout = layouts[a]
                    q = q if layout is None else joint_angles(q, layout)
                    power = np.abs(tau * qd).sum(axis=-1)
                    pad_q = [""] * (nq_max - q.shape[-1])
                    pad_v = [""] * (nv_max - s.qd.shape[-1])
                    for k, tk in enumerate(self.t):
                        w.writerow([ids, branches, self.arm_names[a], k, repr(float(tk))]
                                   + [fmt(v) for v in q[k]] + pad_q + [fmt(v) for v in qd[k]] + pad_v
                                   + [fmt(v) for v in qdd[k]] + pad_v + [fmt(v) for v in tau[k]] + pad_v
                                   + [fmt(s.D[p, k]), fmt(power[k])])


# ---------------------------------------------------------------------------------------------- helpers
def _joint_layout(series: PairSeries) -> tuple[int, ...] | None:
    """:func:`~mag.results.evaluation.joint_layout` of the arm of ``series`` when it has continuous joints
    (nq > nv); None otherwise (or when the arm is not known)."""
    robot = getattr(series.source, "robot", None)
    if robot is None or robot.model.nq == robot.model.nv:
        return None
    return joint_layout(robot.model)


def _tuple_torques(ev: CoopEvaluation, chosen: NDArray[np.int64]) -> list[NDArray[np.float64]]:
    """Per arm (len(chosen), K, nv) torques of chosen tuples."""
    if ev.load_sharing is LoadSharing.EQUAL:
        return [s.joint_rows(ev.pair_index[chosen, a]).tau for a, s in enumerate(ev.series)]
    return min_norm_torques(ev.series, ev.pair_index[chosen], ev.r_world, ev.wrench, ev.space)


def tuple_reasons(scene: Scene, series: tuple[PairSeries, ...], tuples: NDArray[np.int64],
                  first_bad: NDArray[np.int64]) -> NDArray[np.str_]:
    """Per tuple ``arm i (name): <reason>`` of its first infeasible arm, "" for feasible tuples."""
    out = np.full(len(tuples), "", dtype=object)
    for a, s in enumerate(series):
        rows = np.flatnonzero(first_bad == a)
        if rows.size:
            text = s.reasons  # a property: built once per arm
            prefix = f"arm {a + 1} ({scene.arms[a].name}): "
            for i in rows.tolist():
                out[i] = prefix + str(text[tuples[i, a]])
    return out.astype(str)


# ---------------------------------------------------------------------------------------------- evaluation
def evaluate_scene(
    scene: Scene | str | Path,
    *,
    weights: str | Weights | tuple[float, float, float] | None = None,
    load_sharing: LoadSharing | str | None = None,
    min_distance: float | None = None,
    max_tuples: int | None = None,
    prefilter: bool | None = None,
    progress: Callable[[int, int], None] | None = None,
    jobs: int | None = 1,
    collisions: bool = True,
) -> CoopEvaluation:
    """Score every ordered tuple of distinct candidates (one per arm) with a branch per arm.

    The stages are those of :mod:`mag.scoring.pipeline` (a single arm, :func:`mag.evaluate`, is the case n = 1).

    Args:
        scene: The scene (arms with base poses, object, task, candidates), or a scene YAML's path
            (:func:`mag.load_scene`).
        weights: Override of the scene's weights.
        load_sharing: ``equal`` (each arm carries 1/n of the object, fused to its last link) or
            ``min-norm`` (the object wrench distributed by ``G^+``, no internal force).
        min_distance: Minimum distance between two arms' grasp points [m].
        max_tuples: Keep only the best ``max_tuples`` feasible tuples in the result (all are scored).
        prefilter: Drop each arm's infeasible pairs before forming tuples (reported in ``notes``).
        progress: Called as ``progress(done, total)`` over the candidates of all arms.
        jobs: Worker processes over each arm's candidates (None: all cores); results do not depend on it.
        collisions: Check each arm's path against itself, the held object and the obstacles, and the
            arms of each otherwise feasible tuple against each other (docs/method.md#collisions).

    Raises:
        UsageError: more arms than candidates, bad weights.
        TaskError: an arm reaches no candidate, or no tuple is feasible.
    """
    if isinstance(scene, (str, Path)):
        scene = load_scene(scene)
    elif not isinstance(scene, Scene):
        raise UsageError(f"got {type(scene).__name__}; expected a Scene or a scene YAML's path (mag.load_scene)",
                         field="scene")
    _check_ik(scene)
    if collisions:
        _check_separate_models(scene)
    scene = centred_scene(scene)
    opts = scene_options(scene, weights, load_sharing, min_distance, max_tuples, prefilter, progress, jobs,
                         collisions=collisions)
    result, contacts = check_arms_apart(scene, opts, run(scene, opts, tuple_check(scene, opts)))
    return as_coop_evaluation(scene, opts, result, contacts)


def _check_ik(scene: Scene) -> None:
    """Each arm's IK solver applies to its chain: an arm entry's ``ik:`` that does not is the scene file's error
    (``arms[i].ik``) before any work, as a sweep's ``robots[i].ik`` is."""
    for i, arm in enumerate(scene.arms):
        try:
            choose_ik(arm.robot)
        except MagError as exc:
            if exc.field != "ik option" or scene.source is None:
                raise
            raise InputFileError(exc.detail, source=scene.source, field=f"arms[{i}].ik") from None


def _check_separate_models(scene: Scene) -> None:
    """Refuse two arms that are two chains of one URDF (a dual-arm robot's left and right: the same file, no joint
    in common) when collisions are checked: each arm's collision model holds the whole URDF, the other arm's links
    parked at their locked values, so each arm would be checked against a parked copy of the other, and the arms
    against each other's copies of themselves."""
    for i, a in enumerate(scene.arms):
        for j in range(i):
            b = scene.arms[j]
            if a.robot.source is None or b.robot.source is None:
                continue
            same = Path(a.robot.source).resolve() == Path(b.robot.source).resolve()
            if same and not set(a.robot.joint_names) & set(b.robot.joint_names) \
                    and arm_collisions(a.robot).has_geometry:  # rare: built only then
                raise InputFileError(
                    f"arms {b.name!r} and {a.name!r} are two chains of one URDF ({Path(a.robot.source).name}): each "
                    "arm's collision model holds the other's links, parked where they are locked, so each would "
                    "collide with a parked copy of the other; expected a URDF of its own for each arm (its chain "
                    "and the shared base), or the collisions off (--no-collisions)",
                    source=scene.source or scene.name, field=f"arms[{i}].robot")


def centred_scene(scene: Scene) -> Scene:
    """``scene`` with its default candidates (:attr:`Scene.default_candidates`, while they are its candidates)
    moved to the middle of their chords along the closing axis of its arms' grippers
    (:func:`mag.feasibility.grasp_fit.centred_along`), as a single arm's are: the fingers open symmetrically
    about the tool point; candidates that become one pose are kept once, ids renumbered. Where the tool frames
    were moved from the hands (an arm's ``ee_frame`` or ``tcp``), the grid is first built for the hands
    (:func:`mag.feasibility.grasp_fit.hand_poses_in_tool`) when every arm has the same gripper frame and no grasp
    orientation of its own. Left as they are on a planar task, when no arm's gripper opens, when the arms' closing
    axes (``R_g`` of the arm times its gripper's) differ, or moved hands differ: no one grid fits every arm."""
    if not isinstance(scene, Scene) or scene.default_candidates is None or \
            scene.candidates is not scene.default_candidates:
        return scene
    hands = [(a, a.robot.gripper) for a in scene.arms if a.robot.gripper is not None and a.robot.gripper.has_opening]
    if scene.task.space is not TaskSpace.SPATIAL or not hands:
        return scene
    axes = [a.R_g @ g.tool_axis for a, g in hands]
    g0 = hands[0][1]
    one_hand = len(hands) == len(scene.arms) and all(  # moved hands: one frame for all, no grasp_rpy
        np.allclose(a.R_g, np.eye(3), atol=1e-12) and np.allclose(g.frame_R, g0.frame_R, atol=1e-12)
        and np.allclose(g.frame_p, g0.frame_p, atol=1e-12) for a, g in hands)
    if any(abs(float(x @ axes[0])) < 1.0 - 1e-9 for x in axes[1:]) or (any(g.moved for _, g in hands)
                                                                        and not one_hand):
        return scene
    held = hand_poses_in_tool(g0, scene.candidates)  # as they are for hands not moved
    return dataclasses.replace(scene, candidates=centred_along(scene.object, held, axes[0], g0.frame_p),
                               default_candidates=None)


def scene_options(scene: Scene, weights: str | Weights | tuple[float, float, float] | None,
                  load_sharing: LoadSharing | str | None, min_distance: float | None, max_tuples: int | None,
                  prefilter: bool | None, progress: Callable[[int, int], None] | None, jobs: int | None,
                  *, collisions: bool = True) -> RunOptions:
    """The checked options of a scene evaluation (the scene's own values where an argument is None)."""
    if not isinstance(scene, Scene):
        raise UsageError(f"got {type(scene).__name__}; expected a Scene (mag.load_scene)", field="scene")
    w = parse_weights(weights if weights is not None else scene.weights)
    try:
        sharing = LoadSharing(load_sharing) if load_sharing is not None else scene.load_sharing
    except ValueError:
        raise UsageError(f"got {load_sharing!r}; expected equal or min-norm", field="load_sharing") from None
    min_d = check_min_distance(scene.min_distance if min_distance is None else min_distance)
    cap = check_cap(scene.max_tuples if max_tuples is None else max_tuples)
    check_lc(scene.lc)
    if not scene.arms:
        raise UsageError("no arms; expected at least one arm", field="arms")
    n = len(scene.arms)
    if n > len(scene.candidates):
        raise UsageError(f"{n} arms but {len(scene.candidates)} candidates; expected at least one distinct candidate "
                         "per arm", source=scene.source or scene.name, field="arms")
    return RunOptions(weights=w, sharing=sharing, min_distance=min_d, cap=cap,
                      prefilter=scene.prefilter if prefilter is None else prefilter, jobs=check_jobs(jobs),
                      progress=progress, collisions=bool(collisions))


def scene_between_arms(scene: Scene, opts: RunOptions) -> BetweenArms:
    """The check of the scene's arms against each other, on each arm's collision model (built once per
    thread, shared with the arm's own path check)."""
    obstacles = obstacles_of(scene, opts)
    return between_arms([(arm.name, collision_model(arm.robot, scene.object, obstacles).arm) for arm in scene.arms])


def tuple_check(scene: Scene, opts: RunOptions
                ) -> Callable[[Sequence[PairSeries], NDArray[np.float64]], TupleCheck] | None:
    """The check of tuples for arms touching each other (docs/method.md#arms-against-each-other), given the
    arms' series and the sample times [s], for :func:`mag.scoring.pipeline.run` to apply while capping; None
    when nothing is checked (collisions off, fewer than two arms, or fewer than two with collision geometry)."""
    check = _arms_check(scene, opts) if opts.cap is not None else None  # without a cap: check_arms_apart alone
    if check is None:
        return None

    def for_series(series: Sequence[PairSeries], t: NDArray[np.float64]) -> TupleCheck:
        paths = [_joint_paths(s) for s in series]
        openings = _openings(scene, series)

        def touching(tuples: NDArray[np.int64]) -> NDArray[np.bool_]:
            found = check.contacts(tuples, paths, t, openings)
            out = np.zeros(len(tuples), dtype=bool)
            out[list(found)] = True
            return out

        return touching

    return for_series


def _arms_check(scene: Scene, opts: RunOptions) -> BetweenArms | None:
    """The check of the scene's arms against each other (:func:`scene_between_arms`); None when nothing is
    checked: collisions off, fewer than two arms, or fewer than two with collision geometry."""
    if not opts.collisions or len(scene.arms) < 2:
        return None
    check = scene_between_arms(scene, opts)
    return check if check.checked else None


def _openings(scene: Scene, series: Sequence[PairSeries]) -> list[NDArray[np.float64] | None]:
    """Per arm, its gripper's opening while holding [m] by pair index (None: no gripper)."""
    return [grasp_fit(arm.robot.gripper, scene.object, arm_candidates(scene, a)).opening[s.candidate_index]
            for a, (arm, s) in enumerate(zip(scene.arms, series, strict=True))]


def check_arms_apart(scene: Scene, opts: RunOptions, result: Run) -> tuple[Run, dict[int, Reason]]:
    """Stage "arms against each other": each tuple feasible so far whose arms touch each other at a sample
    becomes infeasible (C, D, R, MAG NaN) with a COLLISION reason (docs/method.md#arms-against-each-other).

    Nothing is checked with ``opts.collisions`` off or fewer than two arms with collision geometry.

    Returns:
        The run with its tuples updated (and a note counting them), and the reasons by tuple index.

    Raises:
        TaskError: every feasible tuple has arms touching each other.
    """
    scored = result.scored
    check = None if not scored.feasible.any() or scored.apart_checked else _arms_check(scene, opts)
    if check is None:
        return result, {}
    rows = np.flatnonzero(scored.feasible)
    paths: list[JointPaths] = [_joint_paths(s) for s in result.series]
    found = check.contacts(scored.tuples[rows], paths, result.path.t, _openings(scene, result.series))
    contacts = {int(rows[i]): why for i, why in found.items()}
    if len(contacts) == len(rows):
        raise TaskError(f"no feasible tuple: in each of the {len(rows)} tuples feasible for every arm alone, two "
                        "arms touch each other; expected bases farther apart", source=scene.source or scene.name)
    bad = np.fromiter(contacts, dtype=np.int64, count=len(contacts))
    feasible = scored.feasible.copy()
    feasible[bad] = False
    values = {name: getattr(scored, name).copy() for name in ("C", "D", "R", "MAG")}
    for v in values.values():
        v[bad] = np.nan
    note = f"arms against each other: {len(contacts)} of {len(rows)} otherwise feasible tuples collide"
    scored = dataclasses.replace(scored, feasible=feasible, **values)
    return dataclasses.replace(result, scored=scored, notes=(*result.notes, note)), contacts


def _joint_paths(series: PairSeries) -> JointPaths:
    """The (P, K, nq) joint paths and (P, K, nv) rates of pairs of ``series`` (held, or recomputed when
    streamed)."""
    def paths(pairs: NDArray[np.int64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        rows = series.joint_rows(pairs)
        return rows.q, rows.qd

    return paths


def as_coop_evaluation(scene: Scene, opts: RunOptions, result: Run,
                       contacts: dict[int, Reason] | None = None) -> CoopEvaluation:
    """The cooperative result of a scene run: one row per tuple kept (``contacts``: tuples whose arms
    touch each other, by index, from :func:`check_arms_apart`)."""
    contacts = contacts or {}
    scored, series, n = result.scored, result.series, len(scene.arms)
    tuples, cand = scored.tuples, scored.cand
    r_p = np.array([c.r_p for c in scene.candidates]).reshape(-1, 3)
    return CoopEvaluation(
        scene=scene.name,
        arm_names=tuple(a.name for a in scene.arms),
        weights=opts.weights,
        lc=scene.lc,
        load_sharing=opts.sharing,
        t=result.path.t,
        ids=np.array([[scene.candidates[c].id for c in row] for row in cand], dtype=np.int64).reshape(-1, n),
        branches=np.stack([series[a].branches[tuples[:, a]] for a in range(n)], axis=1),
        r_p=r_p[cand],
        feasible=scored.feasible,
        reasons=_with_contacts(tuple_reasons(scene, series, tuples, scored.first_bad), contacts),
        C=scored.C, D=scored.D, R=scored.R, MAG=scored.MAG,
        pair_index=tuples,
        series=series,
        space=scene.task.space,
        r_world=result.r_world,
        wrench=result.wrench,
        object_name=scene.object.name,
        outline=scene.object.outline,
        notes=result.notes,
        arm_contacts=tuple(sorted(contacts.items())),
    )


def _with_contacts(reasons: NDArray[np.str_], contacts: dict[int, Reason]) -> NDArray[np.str_]:
    """``reasons`` with ``between arms: <reason>`` at the tuples whose arms touch each other."""
    if not contacts:
        return reasons
    out = reasons.astype(object)
    for i, why in contacts.items():
        out[i] = BETWEEN_ARMS + why.text
    return out.astype(str)
