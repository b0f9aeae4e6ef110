"""Evaluation results: per-pair indices and per-sample traces; ranking, filtering, CSV/JSON/Parquet, numpy
and pandas export."""

from __future__ import annotations

import csv
import dataclasses
import functools
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from mag import tolerances as tol
from mag._atomic import atomic_path, atomic_text
from mag.exceptions import IndexUsageError, MagError, NoFeasibleError, UsageError
from mag.inputs.task import ObjectTrajectory
from mag.inputs.weights import Weights, parse_weights
from mag.results.grasp import Grasp
from mag.scoring.measures import MEASURE_COLUMNS, MEASURES, pair_statistics
from mag.scoring.series import JointRows, PairSeries
from mag.scoring.terms import mag_index, normalise_over_pairs, rank_feasible

RESULT_COLUMNS = ("id", "rx", "ry", "rz", "branch", "feasible", "reason", "C", "D", "R", "MAG",
                  "max_tau_ratio", "max_qd_ratio", "saturated", "grasp_qx", "grasp_qy", "grasp_qz", "grasp_qw",
                  "is_com", "start_distance", "clearance", *MEASURE_COLUMNS)
"""Columns of the results CSV, of :meth:`Evaluation.row`, :meth:`Evaluation.to_dataframe` and the JSON rows."""

TRACE_BLOCK = 256
"""Rows whose joint arrays :meth:`Evaluation.trace_to_csv` fetches at once."""

OUTPUT_FORMATS = {".json": "json", ".parquet": "parquet", ".pq": "parquet"}
"""Output suffixes other than CSV (every other suffix writes CSV)."""


def grasp_quaternion(R: NDArray[np.float64]) -> list[str]:
    """``qx, qy, qz, qw`` of a grasp orientation, as CSV strings."""
    q = pin.Quaternion(np.asarray(R, dtype=float)).coeffs()  # x, y, z, w
    return [repr(round(float(v), 15) + 0.0) for v in q]


def fmt_pos(x: float) -> str:
    """A grasp-point coordinate [m] as written in CSVs: rounded to 1e-12 m (-0.0 written as 0.0)."""
    v = round(float(x), tol.CSV_POSITION_DECIMALS) + 0.0
    return repr(v)


def fmt(x: float) -> str:
    """A value as written in CSVs: full precision (``repr``), empty when NaN or infinite."""
    return "" if not np.isfinite(x) else repr(float(x))


def fmt_column(x: ArrayLike) -> list[str]:
    """:func:`fmt` of every value of ``x`` (flattened), for a CSV column."""
    return ["" if not math.isfinite(v) else repr(v) for v in np.asarray(x, dtype=float).ravel().tolist()]


def fmt_pos_column(x: ArrayLike) -> list[str]:
    """:func:`fmt_pos` of every value of ``x`` (flattened), for a CSV column."""
    decimals = tol.CSV_POSITION_DECIMALS
    return [repr(round(v, decimals) + 0.0) for v in np.asarray(x, dtype=float).ravel().tolist()]


def flags(x: ArrayLike) -> list[str]:
    """``true``/``false`` of every value of a boolean ``x``, for a CSV column."""
    return ["true" if v else "false" for v in np.asarray(x, dtype=bool).ravel().tolist()]


class RankedResult:
    """Ranking shared by single-arm and cooperative results (needs ``feasible``, ``MAG`` and ``ids``)."""

    feasible: NDArray[np.bool_]
    MAG: NDArray[np.float64]
    ids: NDArray[np.int64]

    def __len__(self) -> int:
        """Number of scored rows (pairs or tuples)."""
        return len(self.ids)

    def ranking_indices(self, feasible_only: bool = True) -> NDArray[np.int64]:
        """Row indices, best MAG first (ties: enumeration order); with ``feasible_only=False`` the
        infeasible rows follow, in enumeration order."""
        ranked = rank_feasible(self.feasible, self.MAG)
        if feasible_only:
            return ranked
        return np.concatenate([ranked, np.flatnonzero(~np.asarray(self.feasible))]).astype(np.int64)

    def best_index(self) -> int:
        """Index of the best row (highest MAG).

        Raises:
            NoFeasibleError: no row is feasible (also a ValueError).
        """
        ranked = self.ranking_indices()
        if ranked.size == 0:
            raise NoFeasibleError(f"no feasible row of {len(self)}; expected a result with at least one feasible row "
                                  "(see the reasons, or filter less)", field="best")
        return int(ranked[0])


def _check_filter(branch: object, feasible: object, min_mag: object, ids: object) -> list[int] | None:
    """The ``ids`` of :meth:`Evaluation.filter` as a list (None: not given); raise :class:`UsageError` for a
    condition of the wrong type."""
    if branch is not None and not isinstance(branch, str):
        raise UsageError(f"got {branch!r}; expected a branch name (str)", field="branch")
    if feasible is not None and not isinstance(feasible, (bool, np.bool_)):
        raise UsageError(f"got {feasible!r}; expected True or False", field="feasible")
    if min_mag is not None and (isinstance(min_mag, bool) or not isinstance(min_mag, (int, float, np.integer,
                                                                                      np.floating))
                                or np.isnan(min_mag)):
        raise UsageError(f"got {min_mag!r}; expected a number (MAG from 0 to 1)", field="min_mag")
    if ids is None:
        return None
    listed = list(ids) if hasattr(ids, "__iter__") and not isinstance(ids, (str, bytes, dict)) else None
    if listed is None or not all(isinstance(k, (int, np.integer)) and not isinstance(k, bool) for k in listed):
        raise UsageError(f"got {ids!r}; expected a list of candidate ids (integers)", field="ids")
    return [int(k) for k in listed]


def row_index(i: object, n: int) -> int:
    """The row ``i`` of ``n`` rows as a non-negative int (negative ``i`` counts from the end, as numpy does).

    Raises:
        IndexUsageError: ``i`` is not an integer or is out of range (also an IndexError).
    """
    if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
        raise IndexUsageError(f"got {type(i).__name__} {i!r}; expected an integer row index", field="i")
    if not -n <= int(i) < n:
        raise IndexUsageError(f"row {int(i)} out of range; expected -{n} <= i < {n} ({n} rows)" if n else
                              f"row {int(i)} out of range; the result has no rows", field="i")
    return int(i) % n


@dataclass(frozen=True)
class Evaluation(RankedResult):
    """MAG results of every (candidate, branch) pair, N pairs over K samples.

    Pair arrays (length N) are in candidate order, then branch order. Per-sample arrays are
    (N, K[, nv]) and NaN for infeasible pairs.

    Attributes:
        robot: Robot name. object_name: Object name. task: Task name.
        weights: Weights used for ``MAG``. lc: Characteristic length [m] or ``"unit"``.
        t: (K,) sample times [s].
        ids: (N,) candidate ids. is_com: (N,) True for the COM candidate.
        r_p: (N, 3) grasp points in the object frame [m].
        R_g: (N, 3, 3) EE orientation relative to the object at each grasp.
        branches: (N,) branch names. feasible: (N,). reasons: (N,) "" for feasible pairs.
        C, D, R, MAG: (N,) indices in [0, 1] (NaN when infeasible).
        q, qd, qdd, tau: (N, K, nq|nv) joint path [rad], rates [rad/s, rad/s^2], torques [N m].
        CN, Dm, P: (N, K) inverse condition number, manipulability D, actuator power P [W].
        tool_approach: The hand's approach axis in the tool frame (z, or the gripper's where the tool frame was
            moved from it); :attr:`approach_axes` per pair in the object frame (the face a map draws it on).
        joint_names: names of the joints, velocity order. joint_nq: each joint's number of coordinates in q
            (2 for a continuous joint's (cos, sin)); None: not known (the trace then writes q as it is).
        max_tau_ratio, max_qd_ratio: (N,) peak |tau| / effort limit and |qd| / velocity limit.
        saturated: (N,) True where a ratio exceeds 1.
        object_path: The task's object COM path (world), used for the EE poses of :meth:`grasp`.
        pair_index: (N,) each row's pair in ``series``; series: the arm's pair series, to recompute the
            joint arrays of chosen rows when they were streamed (:meth:`joint_series`).
        notes: One-line remarks of the run (collisions not checked for an arm without collision geometry, ...).
        start_distance: (N,) distance of each pair's ``q[0]`` from the ``q_start`` given to
            :func:`mag.evaluate` (wrapped [rad] / [m] norm, docs/method.md#start-state); None or NaN: none given.
        clearance: (N,) least distance [m] of each pair's path to the environment and to the arm itself, for the
            paths checked free of collisions (feasible pairs, and those refused for their clearance, approach or a
            later limit; docs/method.md#clearance); None or NaN: not checked, or the path collides.
        measures: (N, K, len(MEASURES)) the manipulability measures per sample, in
            :data:`mag.scoring.measures.MEASURES` order (docs/method.md#manipulability-measures); None: not
            computed. Their time averages and minima per pair: :attr:`measure_table`, :meth:`measure`.

    Large problems stream (docs/method.md#bounded-memory): ``q``, ``qd``, ``qdd``, ``tau`` are then
    (N, 0, n) and :meth:`joint_series` (used by :meth:`grasp`, :meth:`trace_to_csv` and the plots)
    recomputes a row's arrays, bit for bit; ``streamed`` says which case holds.
    """

    robot: str
    object_name: str
    task: str
    weights: Weights
    lc: float | str
    t: NDArray[np.float64]
    ids: NDArray[np.int64]
    is_com: NDArray[np.bool_]
    r_p: NDArray[np.float64]
    R_g: NDArray[np.float64]
    branches: NDArray[np.str_]
    feasible: NDArray[np.bool_]
    reasons: NDArray[np.str_]
    C: NDArray[np.float64]
    D: NDArray[np.float64]
    R: NDArray[np.float64]
    MAG: NDArray[np.float64]
    q: NDArray[np.float64]
    qd: NDArray[np.float64]
    qdd: NDArray[np.float64]
    tau: NDArray[np.float64]
    CN: NDArray[np.float64]
    Dm: NDArray[np.float64]
    P: NDArray[np.float64]
    joint_names: tuple[str, ...]
    max_tau_ratio: NDArray[np.float64]
    max_qd_ratio: NDArray[np.float64]
    saturated: NDArray[np.bool_]
    object_path: ObjectTrajectory | None = None
    pair_index: NDArray[np.int64] | None = None
    series: PairSeries | None = dataclasses.field(default=None, compare=False, repr=False)
    start_distance: NDArray[np.float64] | None = None
    notes: tuple[str, ...] = ()
    clearance: NDArray[np.float64] | None = None
    measures: NDArray[np.float64] | None = None
    measure_stats: NDArray[np.float64] | None = None
    joint_nq: tuple[int, ...] | None = None
    tool_approach: tuple[float, float, float] = (0.0, 0.0, 1.0)

    @property
    def approach_axes(self) -> NDArray[np.float64]:
        """(N, 3) each pair's approach axis in the object frame: ``R_g`` times :attr:`tool_approach`, the hand's
        approach in the tool frame (its z, unless the tool frame was moved from the gripper's:
        :attr:`mag.inputs.gripper.Gripper.tool_approach`)."""
        return np.asarray(self.R_g, dtype=float).reshape(-1, 3, 3) @ np.asarray(self.tool_approach, dtype=float)

    @functools.cached_property
    def measure_table(self) -> NDArray[np.float64]:
        """(N, len(MEASURE_COLUMNS)) per pair the time average and the minimum of each measure, in
        :data:`mag.scoring.measures.MEASURE_COLUMNS` order (``yoshikawa_mean, yoshikawa_min, ...``); NaN for
        infeasible pairs and when the measures were not computed."""
        if self.measure_stats is not None and self.measure_stats.shape == (len(self), len(MEASURE_COLUMNS)):
            return np.asarray(self.measure_stats)
        if self.measures is None or self.measures.shape[1:] != (len(self.t), len(MEASURES)):
            return np.full((len(self), len(MEASURE_COLUMNS)), np.nan)
        return pair_statistics(np.asarray(self.measures), self.t)

    def measure(self, name: str) -> NDArray[np.float64]:
        """(N,) one column of :attr:`measure_table`: ``"<measure>_mean"``, ``"<measure>_min"`` or a bare
        measure name (its time average), e.g. ``"yoshikawa"``, ``"asada_fused_min"``.

        Raises:
            UsageError: an unknown name.
        """
        column = name if name in MEASURE_COLUMNS else f"{name}_mean"
        if column not in MEASURE_COLUMNS:
            raise UsageError(f"got {name!r}; expected a measure ({', '.join(MEASURES)}), optionally with _mean or "
                             "_min", field="by")
        return self.measure_table[:, MEASURE_COLUMNS.index(column)]

    @property
    def measures_computed(self) -> bool:
        """True when the manipulability measures were computed (``measures=True``) for the feasible pairs; a
        measure may still be NaN where it is not defined (an effort measure of an arm with a joint without an
        effort limit). False without feasible pairs."""
        rows = self.measure_table[np.asarray(self.feasible, dtype=bool)]  # all NaN when not computed
        return bool(np.isfinite(rows).any())  # the kinematic measures are defined at every feasible pair

    def start_distances(self) -> NDArray[np.float64]:
        """(N,) :attr:`start_distance`, NaN everywhere when no ``q_start`` was given."""
        return np.full(len(self), np.nan) if self.start_distance is None else np.asarray(self.start_distance)

    def clearances(self) -> NDArray[np.float64]:
        """(N,) :attr:`clearance` [m], NaN everywhere when collisions were not checked."""
        return np.full(len(self), np.nan) if self.clearance is None else np.asarray(self.clearance)

    def ranking_indices(self, feasible_only: bool = True, by: str = "MAG") -> NDArray[np.int64]:
        """Row indices, best first: ``by="MAG"`` highest MAG first (ties: enumeration order);
        ``by="start_distance"`` nearest the ``q_start`` first (ties: higher MAG); ``by`` a measure
        (:meth:`measure`: ``"yoshikawa"``, ``"dynamic_fused_min"``, ...) highest first (ties: enumeration
        order). With ``feasible_only=False`` the infeasible rows follow, in enumeration order.

        Raises:
            UsageError: an unknown ``by``, ``"start_distance"`` without a ``q_start``, or a measure not computed
                (``measures=True``).
        """
        if by == "MAG":
            return super().ranking_indices(feasible_only)
        if by != "start_distance" and by.removesuffix("_mean").removesuffix("_min") not in MEASURES:
            raise UsageError(f"got {by!r}; expected 'MAG', 'start_distance' or a measure ({', '.join(MEASURES)}, "
                             "optionally with _mean or _min)", field="by")
        if by != "start_distance":
            values = self.measure(by)
            if self.feasible.any() and not self.measures_computed:
                raise UsageError(f"no {by} values: expected mag.evaluate(..., measures=True)", field="by")
            ranked = rank_feasible(self.feasible, np.nan_to_num(values, nan=-np.inf))
            return ranked if feasible_only else np.concatenate(
                [ranked, np.flatnonzero(~np.asarray(self.feasible))]).astype(np.int64)
        dist = self.start_distances()
        if not np.isfinite(dist[self.feasible]).any() and self.feasible.any():
            raise UsageError("no start distances: expected mag.evaluate(..., q_start=...)", field="by")
        idx = np.flatnonzero(self.feasible)
        ranked = idx[np.lexsort((idx, -np.nan_to_num(self.MAG[idx], nan=-np.inf), dist[idx]))]
        if feasible_only:
            return ranked.astype(np.int64)
        return np.concatenate([ranked, np.flatnonzero(~np.asarray(self.feasible))]).astype(np.int64)

    def __repr__(self) -> str:
        """One line: what was evaluated, how many pairs, the best one (arrays are not printed)."""
        ranked = self.ranking_indices()
        best = (f"best id {int(self.ids[ranked[0]])} {self.branches[ranked[0]]} MAG {float(self.MAG[ranked[0]]):.4f}"
                if ranked.size else "no feasible pair")
        return (f"Evaluation(robot={self.robot!r}, object={self.object_name!r}, task={self.task!r}, "
                f"pairs={len(self)}, feasible={int(np.sum(self.feasible))}, samples={len(self.t)}, {best}"
                f"{', streamed' if self.streamed else ''})")

    @property
    def streamed(self) -> bool:
        """True when the per-sample joint arrays were not kept (see :meth:`joint_series`)."""
        return self.q.shape[1] != len(self.t)

    def joint_series(self, i: int) -> JointRows:
        """q (1, K, nq) [rad], qd, qdd (1, K, nv) [rad/s, rad/s^2], tau (1, K, nv) [N m] of row ``i``:
        held, or recomputed from the arm's series when streamed.

        Raises:
            UsageError: the arrays were streamed and this result carries no series to recompute them.
        """
        return self.joint_rows([row_index(i, len(self))])

    def joint_rows(self, rows: list[int] | NDArray[np.int64]) -> JointRows:
        """q (n, K, nq), qd, qdd, tau (n, K, nv) of rows ``rows``; when streamed, each work unit involved
        is recomputed once (docs/method.md#bounded-memory)."""
        try:
            idx = np.asarray(rows, dtype=np.int64).reshape(-1)
        except (TypeError, ValueError):
            raise IndexUsageError(f"got {rows!r}; expected integer row indices", field="rows") from None
        n = len(self)
        if idx.size and (idx.min() < -n or idx.max() >= n):
            raise IndexUsageError(f"rows {idx.tolist()} out of range for {n} rows", field="rows")
        idx = np.where(idx < 0, idx + n, idx)  # negative indices as numpy reads them
        if not self.streamed:
            return JointRows(self.q[idx], self.qd[idx], self.qdd[idx], self.tau[idx])
        if self.series is None or self.pair_index is None:
            raise UsageError("this evaluation streamed its joint arrays and keeps no series to recompute them; "
                             "expected one made by mag.evaluate", field="series")
        return self.series.joint_rows(self.pair_index[idx])

    def ee_path(self, i: int) -> NDArray[np.float64]:
        """(K, 4, 4) EE frame of pair ``i`` in the world at every sample, ``object_in_world(t_k) *
        grasp_in_object`` (translation [m]): the commanded tool path (FK of ``q[k]`` for a feasible pair).

        Raises:
            UsageError: the evaluation carries no object path (built without one).
        """
        if self.object_path is None:
            raise UsageError("this evaluation has no object path; expected one made by mag.evaluate",
                             field="object_path")
        P = self.object_path
        out = np.zeros((len(P.t), 4, 4))
        out[:, :3, :3] = P.R @ np.asarray(self.R_g[i], dtype=float)
        out[:, :3, 3] = P.p + P.R @ np.asarray(self.r_p[i], dtype=float)
        out[:, 3, 3] = 1.0
        return out

    def grasp(self, i: int) -> Grasp:
        """Pair ``i`` as a :class:`~mag.results.grasp.Grasp`: indices, grasp and EE poses, joint path.

        Raises:
            UsageError: the evaluation carries no object path (built without one), so no world pose.
            IndexUsageError: ``i`` out of range (also an IndexError).
        """
        i = row_index(i, len(self))
        return self._grasp(i, self.joint_series(i), 0)

    def _grasp(self, i: int, rows: JointRows, r: int) -> Grasp:
        """Row ``i`` as a Grasp, its joint arrays being row ``r`` of ``rows``."""
        if self.object_path is None:
            raise UsageError("this evaluation has no object path; expected one made by mag.evaluate",
                             field="object_path")
        in_object = pin.SE3(np.array(self.R_g[i], dtype=float), np.array(self.r_p[i], dtype=float))
        object0 = pin.SE3(np.array(self.object_path.R[0]), np.array(self.object_path.p[0]))
        ee_path = self.ee_path(i)

        def frozen(a: NDArray) -> NDArray:
            out = np.array(a, dtype=float)
            out.setflags(write=False)
            return out

        return Grasp(
            index=i, candidate_id=int(self.ids[i]), branch=str(self.branches[i]), C=float(self.C[i]),
            D=float(self.D[i]), R=float(self.R[i]), MAG=float(self.MAG[i]), feasible=bool(self.feasible[i]),
            reason=str(self.reasons[i]), saturated=bool(self.saturated[i]),
            max_tau_ratio=float(self.max_tau_ratio[i]), max_qd_ratio=float(self.max_qd_ratio[i]),
            grasp_in_object=in_object, ee_in_world=object0 * in_object, ee_path=frozen(ee_path), t=frozen(self.t),
            q=frozen(rows.q[r]), start_distance=float(self.start_distances()[i]),
            clearance=float(self.clearances()[i]),
            measures=dict(zip(MEASURE_COLUMNS, (float(v) for v in self.measure_table[i]), strict=True)),
            qd=frozen(rows.qd[r]), qdd=frozen(rows.qdd[r]), tau=frozen(rows.tau[r]), is_com=bool(self.is_com[i]),
        )

    def ranking(self, feasible_only: bool = True, top: int | None = None, by: str = "MAG") -> list[Grasp]:
        """:class:`~mag.results.grasp.Grasp` records, best MAG first (ties: enumeration order; ``by="start_distance"``:
        nearest the ``q_start`` first); with ``feasible_only=False`` the infeasible pairs follow; ``top``:
        only the first ``top``. Indices: :meth:`ranking_indices`.

        Each record holds its joint path: on a streamed result (docs/method.md#bounded-memory) ask for
        ``top`` records, the whole ranking recomputes every work unit once and holds every path.
        """
        if top is not None and (isinstance(top, bool) or not isinstance(top, (int, np.integer)) or top < 0):
            raise UsageError(f"got {top!r}; expected a number of records >= 0 (or None: all)", field="top")
        chosen = self.ranking_indices(feasible_only, by)[:top]
        rows = self.joint_rows(chosen)
        return [self._grasp(int(i), rows, r) for r, i in enumerate(chosen)]

    def best(self) -> Grasp:
        """The best pair (highest MAG) as a :class:`~mag.results.grasp.Grasp`; its index: :meth:`best_index`.

        Raises:
            NoFeasibleError: no pair is feasible (also a ValueError).
        """
        return self.grasp(self.best_index())

    def row(self, i: int) -> dict[str, object]:
        """Pair ``i`` as a plain dict with the CSV columns (:data:`RESULT_COLUMNS`): grasp point [m] in
        the object frame, indices (NaN when infeasible), limit ratios, grasp quaternion, ``is_com``.

        Raises:
            IndexUsageError: ``i`` out of range or not an integer (also an IndexError).
        """
        i = row_index(i, len(self))
        qx, qy, qz, qw = (float(v) for v in pin.Quaternion(np.asarray(self.R_g[i], dtype=float)).coeffs())
        return {
            "id": int(self.ids[i]),
            "rx": float(self.r_p[i, 0]),
            "ry": float(self.r_p[i, 1]),
            "rz": float(self.r_p[i, 2]),
            "branch": str(self.branches[i]),
            "feasible": bool(self.feasible[i]),
            "reason": str(self.reasons[i]),
            "C": float(self.C[i]),
            "D": float(self.D[i]),
            "R": float(self.R[i]),
            "MAG": float(self.MAG[i]),
            "max_tau_ratio": float(self.max_tau_ratio[i]),
            "max_qd_ratio": float(self.max_qd_ratio[i]),
            "saturated": bool(self.saturated[i]),
            "grasp_qx": qx, "grasp_qy": qy, "grasp_qz": qz, "grasp_qw": qw,
            "is_com": bool(self.is_com[i]),
            "start_distance": float(self.start_distances()[i]),
            "clearance": float(self.clearances()[i]),
            **dict(zip(MEASURE_COLUMNS, (float(v) for v in self.measure_table[i]), strict=True)),
        }

    def select(self, mask: NDArray[np.bool_]) -> Evaluation:
        """A new result with the pairs where ``mask`` is True (indices are kept, not renormalised)."""
        mask = np.asarray(mask, dtype=bool)
        fields: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            fields[f.name] = v[mask] if isinstance(v, np.ndarray) and v.shape[:1] == mask.shape and f.name != "t" \
                else v
        return Evaluation(**fields)

    def filter(self, *, branch: str | None = None, feasible: bool | None = None,
               min_mag: float | None = None, ids: list[int] | None = None) -> Evaluation:
        """Pairs matching every given condition (the result may have no rows: then :meth:`best` raises).

        Raises:
            UsageError: a condition of the wrong type (``branch`` a str, ``feasible`` a bool, ``min_mag`` a
                number, ``ids`` integers).
        """
        ids = _check_filter(branch, feasible, min_mag, ids)
        mask = np.ones(len(self), dtype=bool)
        if branch is not None:
            mask &= self.branches == branch
        if feasible is not None:
            mask &= self.feasible == feasible
        if min_mag is not None:
            mask &= np.nan_to_num(self.MAG, nan=-np.inf) >= min_mag
        if ids is not None:
            mask &= np.isin(self.ids, ids)
        return self.select(mask)

    def reweight(self, weights: str | Weights | tuple[float, float, float]) -> Evaluation:
        """The same C, D, R with other weights (no physics recomputed)."""
        w = parse_weights(weights)
        return dataclasses.replace(self, weights=w, MAG=mag_index(self.C, self.D, self.R, w))

    def normalised(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Per-instant normalised terms ``d(t) = D / D_max(t)`` and ``p(t) = 1 - P / P_max(t)`` (N, K),
        the maxima over this result's feasible pairs (docs/method.md#normalisation-over-pairs); NaN for
        infeasible pairs."""
        return normalise_over_pairs(np.nan_to_num(self.Dm), np.nan_to_num(self.P), self.feasible)

    def to_arrays(self) -> dict[str, NDArray]:
        """Plain numpy arrays of the per-pair columns and the per-sample traces (on a streamed result
        ``q``, ``qd``, ``qdd``, ``tau`` are (N, 0, n): use :meth:`joint_rows` for the rows you need)."""
        return {
            "id": self.ids.copy(), "r_p": self.r_p.copy(), "branch": self.branches.copy(),
            "feasible": self.feasible.copy(), "reason": self.reasons.copy(), "is_com": self.is_com.copy(),
            "C": self.C.copy(), "D": self.D.copy(), "R": self.R.copy(), "MAG": self.MAG.copy(),
            "max_tau_ratio": self.max_tau_ratio.copy(), "max_qd_ratio": self.max_qd_ratio.copy(),
            "saturated": self.saturated.copy(),
            "t": self.t.copy(), "q": self.q.copy(), "qd": self.qd.copy(), "qdd": self.qdd.copy(),
            "tau": self.tau.copy(), "CN": self.CN.copy(), "Dm": self.Dm.copy(), "P": self.P.copy(),
            "measures": np.array([self.sample_measures(i) for i in range(len(self))]).reshape(
                len(self), len(self.t), len(MEASURES)),
            **{name: self.measure_table[:, j].copy() for j, name in enumerate(MEASURE_COLUMNS)},
        }

    def to_csv(self, path: str | Path | TextIO) -> None:
        """Write one row per pair (atomic; or to an open text stream such as ``sys.stdout``):
        ``id,rx,ry,rz,branch,feasible,reason,C,D,R,MAG`` then ``max_tau_ratio,max_qd_ratio,saturated``,
        the grasp orientation ``grasp_qx..grasp_qw`` (EE relative to the object; the object is fused at
        ``-R_g^T r_p`` in the tool frame) and ``is_com``.

        Grasp points in [m] (object frame) rounded to 1e-12; infeasible rows keep their reason and
        leave the indices empty.
        """
        if hasattr(path, "write"):
            self._write_csv(path)  # type: ignore[arg-type]
            return
        with atomic_text(path) as fh:
            self._write_csv(fh)

    def _write_csv(self, fh: TextIO) -> None:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(RESULT_COLUMNS)
        quaternions = [grasp_quaternion(R) for R in self.R_g]
        columns = [[str(int(v)) for v in self.ids.tolist()], *(fmt_pos_column(self.r_p[:, j]) for j in range(3)),
                   [str(b) for b in self.branches], flags(self.feasible), list(self.reasons),
                   *(fmt_column(v) for v in (self.C, self.D, self.R, self.MAG, self.max_tau_ratio,
                                              self.max_qd_ratio)),
                   flags(self.saturated), *([q[j] for q in quaternions] for j in range(4)), flags(self.is_com),
                   fmt_column(self.start_distances()), fmt_column(self.clearances()),
                   *(fmt_column(self.measure_table[:, j]) for j in range(self.measure_table.shape[1]))]
        w.writerows(zip(*columns, strict=True))

    def to_dataframe(self, per_sample: bool = False) -> Any:
        """A ``pandas.DataFrame``, one row per (candidate, branch) pair, with the CSV columns
        (:data:`RESULT_COLUMNS`; NaN indices for infeasible pairs); ``per_sample=True``: one row per
        pair and sample with the trace's columns (:meth:`trace_to_csv`: joint values, CN, D, P and the
        EE pose ``ee_x..ee_qw`` in the world).

        Raises:
            MagError: pandas is not installed (``pip install -e '.[pandas]' in mag's folder``).
        """
        pd = _pandas()
        if per_sample:
            return self._per_sample_frame(pd)
        rows = [self.row(i) for i in range(len(self))]
        frame = pd.DataFrame(rows, columns=list(RESULT_COLUMNS))
        return frame.astype({"id": "int64", "feasible": "bool", "saturated": "bool", "is_com": "bool",
                             "branch": "str", "reason": "str"})

    def _per_sample_frame(self, pd: Any) -> Any:
        """The trace as a DataFrame: one row per (pair, sample)."""
        columns = self.trace_columns()
        K = len(self.t)
        blocks = [values for _i, values in self._trace_blocks()]
        values = np.concatenate(blocks) if blocks else np.empty((0, len(columns) - 10))
        n = len(self)
        frame = pd.DataFrame(values[:, 2:], columns=columns[12:])
        quats = np.array([pin.Quaternion(np.asarray(R, dtype=float)).coeffs() for R in self.R_g]).reshape(n, 4)
        head = {"id": np.repeat(self.ids, K).astype("int64"), "branch": np.repeat(self.branches, K).astype(str),
                "feasible": np.repeat(self.feasible, K).astype(bool)}
        for j, name in enumerate(("rx", "ry", "rz")):
            head[name] = np.repeat(self.r_p[:, j], K)
        for j, name in enumerate(("grasp_qx", "grasp_qy", "grasp_qz", "grasp_qw")):
            head[name] = np.repeat(quats[:, j], K)
        head["k"] = np.tile(np.arange(K, dtype=np.int64), n)
        head["t"] = np.tile(self.t, n)
        return pd.concat([pd.DataFrame(head), frame], axis=1)[columns]

    def to_json(self, path: str | Path) -> None:
        """Write the results as JSON (atomic): ``robot``, ``object``, ``task``, ``weights`` (W1, W2, W3),
        ``lc``, ``columns`` and ``rows`` (one object per pair with the CSV columns; NaN as null)."""
        def clean(v: object) -> object:
            return None if isinstance(v, float) and not math.isfinite(v) else v

        w = self.weights
        doc = {"robot": self.robot, "object": self.object_name, "task": self.task, "weights": [w.w1, w.w2, w.w3],
               "lc": self.lc, "columns": list(RESULT_COLUMNS),
               "rows": [{k: clean(v) for k, v in self.row(i).items()} for i in range(len(self))]}
        with atomic_text(path) as fh:
            json.dump(doc, fh, indent=1, allow_nan=False)
            fh.write("\n")

    def to_parquet(self, path: str | Path) -> None:
        """Write :meth:`to_dataframe` as Parquet (atomic: a temporary file, then renamed).

        Raises:
            MagError: pandas or pyarrow is not installed (``pip install -e '.[pandas]' in mag's folder``).
        """

        frame = self.to_dataframe()
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise MagError("Parquet output needs pyarrow; expected `pip install -e '.[pandas]' in mag's folder`",
                           field="parquet") from None
        with atomic_path(path) as tmp:
            frame.to_parquet(tmp, index=False)

    def write(self, path: str | Path) -> str:
        """Write the per-pair results in the format of ``path``'s suffix: ``.json`` JSON, ``.parquet``
        (or ``.pq``) Parquet, anything else CSV; ``"-"`` writes CSV to standard output. Returns the
        format name."""
        if str(path) == "-":
            self.to_csv("-")  # held back until the run's outputs are committed (mag._atomic.transaction)
            return "csv"
        kind = OUTPUT_FORMATS.get(Path(path).suffix.lower(), "csv")
        {"json": self.to_json, "parquet": self.to_parquet, "csv": self.to_csv}[kind](path)
        return kind

    def sample_measures(self, i: int) -> NDArray[np.float64]:
        """(K, len(MEASURES)) the measures of pair ``i`` at every sample (NaN when not computed)."""
        if self.measures is not None and self.measures.shape[1:] == (len(self.t), len(MEASURES)):
            return np.asarray(self.measures[i])
        if self.series is not None and self.pair_index is not None:
            return self.series.measure_rows([int(self.pair_index[i])])[0]
        return np.full((len(self.t), len(MEASURES)), np.nan)

    @property
    def _angles(self) -> Callable[[NDArray[np.float64]], NDArray[np.float64]] | None:
        """(K, nq) configurations -> (K, nv) joint values [rad, m] for an arm with continuous joints (each (cos,
        sin) pair its angle, atan2); None when q is already one value per joint."""
        layout = self.joint_nq
        if layout is None or self.q.shape[-1] == self.qd.shape[-1] or sum(layout) != self.q.shape[-1]:
            return None
        return functools.partial(joint_angles, layout=layout)

    def trace_columns(self) -> list[str]:
        """Columns of :meth:`trace_to_csv` and ``to_dataframe(per_sample=True)``."""
        nq, nv = self.q.shape[-1], self.qd.shape[-1]
        qn = list(self.joint_names) if nq == nv or self._angles is not None else [str(i) for i in range(nq)]
        vn = list(self.joint_names)
        return (["id", "branch", "feasible", "rx", "ry", "rz", "grasp_qx", "grasp_qy", "grasp_qz", "grasp_qw",
                 "k", "t"] + [f"q_{n}" for n in qn] + [f"qd_{n}" for n in vn]
                + [f"qdd_{n}" for n in vn] + [f"tau_{n}" for n in vn] + ["CN", "D", "P"] + list(MEASURES)
                + list(EE_PATH_COLUMNS))

    def _trace_blocks(self) -> Any:
        """(pair index, (K, n) per-sample values) for every pair, the joint arrays a block of rows at a time
        (streamed: each work unit recomputed once). Columns as :meth:`trace_columns` from ``k`` on."""
        from scipy.spatial.transform import Rotation  # scipy.spatial costs 0.5 s at start-up: only here
        for start in range(0, len(self), TRACE_BLOCK):
            rows = self.joint_rows(np.arange(start, min(len(self), start + TRACE_BLOCK)))
            for r, i in enumerate(range(start, min(len(self), start + TRACE_BLOCK))):
                ee = self.ee_path(i)
                quat = Rotation.from_matrix(ee[:, :3, :3]).as_quat()  # x, y, z, w
                q = rows.q[r] if self._angles is None else self._angles(rows.q[r])
                yield i, np.column_stack([np.arange(len(self.t)), self.t, q, rows.qd[r], rows.qdd[r],
                                          rows.tau[r], self.CN[i], self.Dm[i], self.P[i], self.sample_measures(i),
                                          ee[:, :3, 3], quat])

    def trace_to_csv(self, path: str | Path) -> None:
        """Write the per-sample values, one row per (pair, sample) (atomic).

        Columns: ``id, branch, feasible``, the grasp ``rx, ry, rz`` [m] and ``grasp_qx..grasp_qw``,
        ``k, t`` [s], ``q_<joint>`` [rad] (a continuous joint's angle in (-pi, pi]), ``qd_<joint>`` [rad/s],
        ``qdd_<joint>`` [rad/s^2],
        ``tau_<joint>`` [N m] (RNEA with the object fused to the last link, armature and task gravity),
        ``CN``, ``D``, ``P`` [W], the measures of :data:`mag.scoring.measures.MEASURES`
        (docs/method.md#manipulability-measures), and the commanded EE pose in the world ``ee_x, ee_y, ee_z`` [m],
        ``ee_qx..ee_qw`` (:meth:`ee_path`).
        """
        with atomic_text(path) as fh:
            w = csv.writer(fh, lineterminator="\n")
            w.writerow(self.trace_columns())
            for i, values in self._trace_blocks():
                feas = "true" if self.feasible[i] else "false"
                grasp = [fmt_pos(v) for v in self.r_p[i]] + grasp_quaternion(self.R_g[i])
                for k, vals in enumerate(values):
                    w.writerow([int(self.ids[i]), self.branches[i], feas, *grasp, k, repr(float(vals[1]))]
                               + [fmt(v) for v in vals[2:]])


def joint_layout(model: pin.Model) -> tuple[int, ...]:
    """Each joint's number of coordinates in the configuration q of ``model`` (2 for a continuous joint's (cos,
    sin)), in joint order (:func:`joint_angles`)."""
    return tuple(int(n) for n in model.nqs[1:])


def joint_angles(q: NDArray[np.float64], layout: tuple[int, ...]) -> NDArray[np.float64]:
    """(K, nq) configurations -> (K, nv) joint values [rad, m]: each joint's ``layout`` coordinates (2 for a
    continuous joint's (cos, sin): its angle, atan2, in (-pi, pi]; 1: the value as it is)."""
    starts = np.cumsum((0, *layout[:-1]))
    return np.column_stack([np.arctan2(q[:, i + 1], q[:, i]) if n == 2 else q[:, i]
                            for i, n in zip(starts.tolist(), layout, strict=True)])


EE_PATH_COLUMNS = ("ee_x", "ee_y", "ee_z", "ee_qx", "ee_qy", "ee_qz", "ee_qw")
"""Per-sample columns of the commanded EE pose in the world: position [m], unit quaternion (x, y, z, w)."""


def _pandas() -> Any:
    """The pandas module, or a MagError naming the extra to install."""
    try:
        import pandas
    except ImportError:
        raise MagError("DataFrame and Parquet output need pandas; expected `pip install -e '.[pandas]' in mag's "
                       "folder`",
                       field="pandas") from None
    return pandas
