"""Tuples of pairs, one per arm, scored in blocks (docs/method.md#cooperating-arms).

A single arm is the case n = 1: its tuples are its pairs. The full product of the arms' pairs is
never built: tuples are enumerated in blocks of :data:`TUPLE_CHUNK`, in two passes (the per-arm
normalisers over the pairs that feasible tuples use, then the indices), keeping all tuples or the
best ``cap``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mag import budget
from mag.exceptions import TaskError
from mag.inputs.space import TaskSpace
from mag.inputs.weights import Weights
from mag.scoring.indices import LcOption, grasp_matrix, inverse_condition_number
from mag.scoring.load_sharing import min_norm_powers
from mag.scoring.series import PairSeries
from mag.scoring.terms import dexterity_term, energy_term, mag_index, time_average

TUPLE_CHUNK = 1 << 17
"""Tuples enumerated and scored per block."""
PAIR_CHUNK = 1 << 14
"""Pairs whose normalised terms are averaged per block (bounds the (N, K) temporaries)."""


@dataclass(frozen=True)
class Combination:
    """What the tuples are made of.

    Attributes:
        series: Each arm's (candidate, branch) series.
        r_p: (C, 3) grasp points in the object frame [m] (for the minimum distance and C).
        space: Task space. lc: Lc of the grasp-matrix normalisation.
        t: (K,) sample times [s].
        pools: Per arm, the pair indices tuples are formed from (all pairs, or the feasible ones).
        min_distance: Least distance between two arms' grasp points [m].
        min_norm: Min-norm load sharing (R from each tuple's own torques; needs ``r_world``, ``wrench``).
        r_world: (C, K, 3) grasp points from the COM, world axes [m]; wrench: (K, 6) [N; N m].
    """

    series: tuple[PairSeries, ...]
    r_p: NDArray[np.float64]
    space: TaskSpace
    lc: LcOption
    t: NDArray[np.float64]
    pools: tuple[NDArray[np.int64], ...]
    min_distance: float = 0.0
    min_norm: bool = False
    r_world: NDArray[np.float64] | None = None
    wrench: NDArray[np.float64] | None = None

    @property
    def n(self) -> int:
        """Number of arms."""
        return len(self.series)

    def candidates_of(self, tuples: NDArray[np.int64]) -> NDArray[np.int64]:
        """(T, n) candidate indices of (T, n) pair indices."""
        return np.stack([self.series[a].candidate_index[tuples[:, a]] for a in range(self.n)], axis=1)


@dataclass(frozen=True)
class Scored:
    """The tuples kept, with their feasibility and indices.

    Attributes:
        tuples: (T, n) pair indices. cand: (T, n) candidate indices.
        feasible: (T,). first_bad: (T,) the first infeasible arm of each tuple (-1 when feasible).
        C, D, R, MAG: (T,) indices (NaN when infeasible).
        notes: What was capped.
        apart_checked: The tuples kept were checked for arms touching each other while capping
            (:func:`score_tuples` with ``apart``): those that do are left out, the others need no check.
    """

    tuples: NDArray[np.int64]
    cand: NDArray[np.int64]
    feasible: NDArray[np.bool_]
    first_bad: NDArray[np.int64]
    C: NDArray[np.float64]
    D: NDArray[np.float64]
    R: NDArray[np.float64]
    MAG: NDArray[np.float64]
    notes: tuple[str, ...] = ()
    apart_checked: bool = False


TupleCheck = Callable[[NDArray[np.int64]], NDArray[np.bool_]]
"""Which rows of (M, n) tuples of pair indices have arms touching each other (:func:`mag.coop.tuple_check`)."""


def tuple_blocks(comb: Combination) -> Iterator[NDArray[np.int64]]:
    """Blocks of (T_b, n) pair indices of the ordered tuples with distinct candidates (and the minimum
    distance), in the order of ``meshgrid(*pools, indexing="ij")`` (C order over the pools)."""
    sizes = [len(p) for p in comb.pools]
    total = int(np.prod([float(s) for s in sizes])) if sizes else 0
    for start in range(0, total, TUPLE_CHUNK):
        flat = np.arange(start, min(total, start + TUPLE_CHUNK), dtype=np.int64)
        idx = np.unravel_index(flat, sizes)
        tuples = np.stack([comb.pools[a][idx[a]] for a in range(comb.n)], axis=1).astype(np.int64)
        cand = comb.candidates_of(tuples)
        keep = np.ones(len(tuples), dtype=bool)
        for a in range(comb.n):
            for b in range(a + 1, comb.n):
                keep &= cand[:, a] != cand[:, b]
                if comb.min_distance > 0:
                    keep &= np.linalg.norm(comb.r_p[cand[:, a]] - comb.r_p[cand[:, b]], axis=1) >= comb.min_distance
        if keep.any():
            yield tuples[keep]


def tuple_feasibility(series: Sequence[PairSeries], tuples: NDArray[np.int64]
                      ) -> tuple[NDArray[np.bool_], NDArray[np.int64]]:
    """Per tuple: all arms feasible, and the first arm that is not (-1 when feasible)."""
    first_bad = np.full(len(tuples), -1, dtype=np.int64)
    for a in range(len(series) - 1, -1, -1):
        bad = ~series[a].feasible[tuples[:, a]]
        first_bad[bad] = a
    return first_bad < 0, first_bad


def stacked_cn(G: NDArray[np.float64], cand: NDArray[np.int64]) -> NDArray[np.float64]:
    """CN = sigma_min / sigma_max of ``[G_hat_1 ... G_hat_n]`` per tuple.

    CN depends on the candidates only, not on the branches: each distinct candidate tuple is
    decomposed once (a single arm's pairs share their candidate's; two arms with two branches each
    share four tuples per candidate pair).

    Args: G: (C, m, m) normalised grasp matrices of the candidates (object frame); cand: (T, n).
    """
    distinct, back = np.unique(cand, axis=0, return_inverse=True)
    out = np.empty(len(distinct))
    step = 1 << 15
    for s in range(0, len(distinct), step):
        block = distinct[s:s + step]
        stacked = np.concatenate([G[block[:, a]] for a in range(block.shape[1])], axis=2)
        out[s:s + step] = inverse_condition_number(stacked)
    return out[back.reshape(-1)]


@dataclass(frozen=True)
class Census:
    """Pass 1 over the tuples: counts, the pairs feasible tuples use, and (min-norm) each arm's P_max(t)."""

    n_valid: int
    n_feasible: int
    used: tuple[NDArray[np.bool_], ...]
    P_max: tuple[NDArray[np.float64], ...]


def census(comb: Combination) -> Census:
    """Count the tuples, mark the pairs used by feasible tuples and, under min-norm sharing, the maxima
    of each arm's power over those tuples."""
    n_valid = n_feasible = 0
    used = [np.zeros(len(s.branches), dtype=bool) for s in comb.series]
    P_max = [np.full(len(comb.t), -np.inf) for _ in comb.series]
    for tuples in tuple_blocks(comb):
        feasible, _ = tuple_feasibility(comb.series, tuples)
        n_valid += len(tuples)
        n_feasible += int(feasible.sum())
        ft = tuples[feasible]
        for a in range(comb.n):
            used[a][ft[:, a]] = True
        if comb.min_norm and len(ft):
            assert comb.r_world is not None and comb.wrench is not None
            for a, P in enumerate(min_norm_powers(comb.series, ft, comb.r_world, comb.wrench, comb.space)):
                P_max[a] = np.maximum(P_max[a], P.max(axis=0))
    return Census(n_valid, n_feasible, tuple(used), tuple(P_max))


def normalisers(D: NDArray[np.float64], P: NDArray[np.float64], used: NDArray[np.bool_]
                ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Stage "normalise": ``D_max(t)`` and ``P_max(t)`` (K,) over the pairs ``used`` (N,) of (N, K) series
    (no copy of the used rows is made)."""
    where = np.asarray(used, dtype=bool)[:, None]
    return np.max(D, axis=0, where=where, initial=-np.inf), np.max(P, axis=0, where=where, initial=-np.inf)


def averaged_term(values: NDArray[np.float64], peak: NDArray[np.float64], t: NDArray[np.float64],
                  energy: bool) -> NDArray[np.float64]:
    """Stage "average": per pair, the time average of ``D / D_max(t)`` (or ``1 - P / P_max(t)``), in blocks.

    Args: values: (N, K) D or P (NaN rows read as 0); peak: (K,) its normaliser; t: (K,) [s].
    """
    term = energy_term if energy else dexterity_term
    out = np.empty(len(values))
    for s in range(0, len(values), PAIR_CHUNK):
        out[s:s + PAIR_CHUNK] = time_average(term(np.nan_to_num(values[s:s + PAIR_CHUNK]), peak), t)
    return out


def arm_terms(comb: Combination, cen: Census) -> tuple[list[NDArray[np.float64]], list[NDArray[np.float64]]]:
    """Per arm and pair: time-averaged dexterity term and (equal sharing) energy term."""
    dbar, rbar = [], []
    for a, s in enumerate(comb.series):
        D_max, P_max = normalisers(s.D, s.P, cen.used[a])
        dbar.append(averaged_term(s.D, D_max, comb.t, energy=False))
        if not comb.min_norm:
            rbar.append(averaged_term(s.P, P_max, comb.t, energy=True))
    return dbar, rbar


def score_block(comb: Combination, cen: Census, G: NDArray[np.float64], dbar: list[NDArray[np.float64]],
                rbar: list[NDArray[np.float64]], tuples: NDArray[np.int64], w: Weights) -> tuple[NDArray, ...]:
    """``(tuples, cand, feasible, first_bad, C, D, R, MAG)`` of one block: C of the stacked grasp
    matrix, D and R the arms' mean terms (docs/method.md#cooperating-arms)."""
    feasible, first_bad = tuple_feasibility(comb.series, tuples)
    cand = comb.candidates_of(tuples)
    C = np.where(feasible, stacked_cn(G, cand), np.nan)
    ft = tuples[feasible]
    D_terms = np.zeros(len(ft))
    R_terms = np.zeros(len(ft))
    for a in range(comb.n):
        D_terms += dbar[a][ft[:, a]]
        if not comb.min_norm:
            R_terms += rbar[a][ft[:, a]]
    if comb.min_norm and len(ft):
        assert comb.r_world is not None and comb.wrench is not None
        for a, P in enumerate(min_norm_powers(comb.series, ft, comb.r_world, comb.wrench, comb.space)):
            R_terms += time_average(energy_term(P, cen.P_max[a]), comb.t)
    D = np.full(len(tuples), np.nan)
    R = np.full(len(tuples), np.nan)
    D[feasible] = D_terms / comb.n
    R[feasible] = R_terms / comb.n
    return tuples, cand, feasible, first_bad, C, D, R, mag_index(C, D, R, w)


def score_tuples(comb: Combination, w: Weights, cap: int | None, where: str | Path, require_feasible: bool = True,
                 apart: TupleCheck | None = None) -> Scored:
    """Score every tuple (two passes) and keep all of them, or the best ``cap`` feasible ones; with ``apart``,
    the best ``cap`` whose arms stay apart (each tuple that would enter them checked, best first, and left out
    when its arms touch: the cap is filled while such tuples are left).

    Raises:
        TaskError: no tuple satisfies the minimum distance, or none is feasible (``require_feasible``).
    """
    cen = census(comb)
    if cen.n_valid == 0:
        raise TaskError("no tuple of distinct candidates satisfies the minimum distance; expected a smaller "
                        "min_distance", source=where, field="min_distance")
    if cen.n_feasible == 0 and require_feasible:
        raise TaskError("no feasible tuple; every combination has an arm that cannot follow the task", source=where)
    capped = cap is not None and cap < cen.n_feasible
    listed = cap if cap is not None and capped else cen.n_valid
    budget.check(budget.tuple_bytes(listed, comb.n, len(comb.t), False), f"{listed} tuples listed", source=where)
    dbar, rbar = arm_terms(comb, cen)
    G = grasp_matrix(comb.r_p, comb.space, comb.lc)  # (C, m, m)
    kept: list[tuple[NDArray, ...]] = []
    offset = 0
    touching = _Touching(apart if capped else None)
    for tuples in tuple_blocks(comb):
        block = (offset + np.arange(len(tuples)), *score_block(comb, cen, G, dbar, rbar, tuples, w))
        offset += len(tuples)
        kept = keep_best(kept, block, cap if capped else None, touching)
    merged = tuple(np.concatenate([p[k] for p in kept]) for k in range(9))
    if capped:
        order = np.argsort(merged[0], kind="stable")  # back to enumeration order
        merged = tuple(x[order] for x in merged)
    _, tuples, cand, feasible, first_bad, C, D, R, MAG = merged
    return Scored(tuples, cand, feasible, first_bad, C, D, R, MAG,
                  touching.notes(cap, len(tuples), cen.n_feasible, cen.n_valid, where, require_feasible) if capped
                  else (), apart_checked=touching.check is not None)


@dataclass
class _Touching:
    """The check of arms against each other while capping (None: not checked), and what it found."""

    check: TupleCheck | None
    checked: int = 0
    touch: int = 0

    def first_apart(self, tuples: NDArray[np.int64], order: NDArray[np.int64], known: int, cap: int
                    ) -> NDArray[np.int64]:
        """The first ``cap`` rows of ``order`` whose arms stay apart; rows below ``known`` are so (kept before),
        the others are checked as many at a time as are still wanted."""
        if self.check is None:
            return order[:cap]
        chosen: list[NDArray[np.int64]] = []
        i, wanted = 0, cap
        while wanted > 0 and i < len(order):
            chunk = order[i:i + wanted]
            i += len(chunk)
            new = chunk[chunk >= known]
            bad = new[self.check(tuples[new])] if len(new) else new
            self.checked, self.touch = self.checked + len(new), self.touch + len(bad)
            chosen.append(chunk[~np.isin(chunk, bad)])
            wanted -= len(chosen[-1])
        return np.concatenate(chosen) if chosen else order[:0]

    def notes(self, cap: int | None, kept: int, n_feasible: int, n_valid: int, where: str | Path,
              require_feasible: bool) -> tuple[str, ...]:
        """The cap's note (with what the check left out).

        Raises:
            TaskError: every tuple checked has arms touching each other (``require_feasible``).
        """
        if self.check is not None and kept == 0 and require_feasible:
            raise TaskError(f"no feasible tuple: in each of the {self.touch} tuples feasible for every arm alone, two "
                            "arms touch each other; expected bases farther apart", source=where)
        note = (f"cap: kept the best {kept} of {n_feasible} feasible tuples ({n_valid - n_feasible} infeasible not "
                "listed)")
        if self.check is not None:
            note += (f"; arms against each other: {self.touch} of the {self.checked} best checked touch, left out "
                     "(the others not checked)")
        return (note,)


def keep_best(kept: list[tuple[NDArray, ...]], block: tuple[NDArray, ...], cap: int | None,
              touching: _Touching | None = None) -> list[tuple[NDArray, ...]]:
    """Append ``block`` (position first, tuples second, MAG last), or merge its feasible rows into the best
    ``cap`` (best MAG first, ties by position; ``touching``: of those whose arms stay apart)."""
    if cap is None:
        return [*kept, block]
    feasible = block[3]
    block = tuple(x[feasible] for x in block)
    known = len(kept[0][0]) if kept else 0
    if kept:
        block = tuple(np.concatenate([x, y]) for x, y in zip(kept[0], block, strict=True))
    order = np.lexsort((block[0], -block[-1]))
    order = order[:cap] if touching is None else touching.first_apart(block[1], order, known, cap)
    return [tuple(x[order] for x in block)]
