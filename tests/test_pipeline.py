"""The one pipeline (docs/method.md#overview): its stages on their own, and bounded memory
(docs/method.md#bounded-memory): streamed joint arrays give the same results as kept ones."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import mag
from mag import budget
from mag.exceptions import BudgetError
from mag.inputs.candidates import default_candidates
from mag.scoring import pipeline, tuples

ROOT = Path(__file__).resolve().parents[1]


def test_normalise_stage_takes_the_maxima_over_the_pairs_in_use():
    """D_max(t), P_max(t) are column maxima over the used rows only (hand values)."""
    D = np.array([[1.0, 2.0], [3.0, 0.0], [5.0, 7.0]])
    P = np.array([[4.0, 1.0], [2.0, 6.0], [9.0, 9.0]])
    D_max, P_max = tuples.normalisers(D, P, np.array([True, True, False]))
    np.testing.assert_array_equal(D_max, [3.0, 2.0])
    np.testing.assert_array_equal(P_max, [4.0, 6.0])


@pytest.mark.parametrize("chunk", [1, 2, 1 << 14])
def test_average_stage_is_the_trapezoidal_mean_of_the_normalised_terms(monkeypatch, chunk):
    """D = (t, 2 t) on t = 0, 0.5, ..., 2 s: D_max = 2 t, d = (1/2, 1) except d(0) = 0 (zero rule), so
    the means are 0.5 (0.5/2 + 0.5 + 0.5 + 0.5 + 0.5/2) / 2 = 0.4375 and 0.875; with P the same
    series, p = 1 - P / P_max = (1/2, 0) and p(0) = 1: means 0.5625 and 0.125 (any block size)."""
    monkeypatch.setattr(tuples, "PAIR_CHUNK", chunk)
    t = np.linspace(0.0, 2.0, 5)
    values = np.array([t, 2 * t])
    peak = values.max(axis=0)
    np.testing.assert_allclose(tuples.averaged_term(values, peak, t, energy=False), [0.4375, 0.875], atol=1e-15)
    np.testing.assert_allclose(tuples.averaged_term(values, peak, t, energy=True), [0.5625, 0.125], atol=1e-15)


def test_average_stage_reads_infeasible_rows_as_zero():
    """A NaN row (an infeasible pair) averages as zeros, not NaN, and does not spoil the others."""
    t = np.array([0.0, 1.0])
    values = np.array([[1.0, 1.0], [np.nan, np.nan]])
    np.testing.assert_array_equal(tuples.averaged_term(values, np.ones(2), t, energy=False), [1.0, 0.0])


def test_sample_stage_is_the_task_path(paper_task):
    """Stage 1 gives the task's K samples, from t = 0 to T."""
    path = pipeline.sample_task(paper_task)
    assert len(path.t) == pipeline.sample_count(paper_task) == paper_task.samples
    assert path.t[0] == 0.0 and path.t[-1] == pytest.approx(paper_task.duration)


def test_single_arm_is_the_one_arm_scene(arm, objects, paper_task, paper_results):
    """mag.evaluate is the one-arm scene: the scene entry point on the same scene gives the same numbers."""
    from mag.evaluate import one_arm_scene

    obj = objects["rectangle"]
    single = paper_results["rectangle"]
    cands = tuple(default_candidates(obj, False))
    scene = one_arm_scene(arm, obj, paper_task, cands, single.weights, single.lc)
    coop = mag.evaluate_scene(scene)
    np.testing.assert_array_equal(coop.ids[:, 0], single.ids)
    for key in ("C", "D", "R", "MAG"):
        np.testing.assert_array_equal(getattr(coop, key), getattr(single, key))


def _streaming_limit(arm, obj, task) -> int:
    """A budget below the whole series' estimate and above the streamed one."""
    C, K = len(default_candidates(obj, False)), task.samples
    full = budget.pair_series_bytes(C, 2, K, arm.nq, arm.nv)
    streamed = budget.streamed_series_bytes(C, 2, K, arm.nq, arm.nv)
    assert streamed < full / 2
    return max(2**20, int((full + streamed) / 2))


@pytest.mark.parametrize("jobs", [1, 2])
def test_streamed_evaluation_equals_the_kept_one(arm, objects, paper_task, paper_results, tmp_path, jobs):
    """Under a budget that forces streaming, the indices, the grasps' joint paths and the trace are the
    same bit for bit as with every array kept (the joint arrays are recomputed unit by unit)."""
    obj = objects["rectangle"]
    kept = paper_results["rectangle"]
    with budget.memory_limit(_streaming_limit(arm, obj, paper_task)):
        streamed = mag.evaluate(arm, obj, paper_task, jobs=jobs)
    assert streamed.streamed and not kept.streamed
    assert streamed.q.shape[1] == 0 and streamed.q.nbytes == 0
    for key in ("feasible", "reasons", "C", "D", "R", "MAG", "Dm", "P", "CN", "max_tau_ratio", "saturated"):
        np.testing.assert_array_equal(getattr(streamed, key), getattr(kept, key))
    ranked = kept.ranking_indices()
    picked = [int(i) for i in (*ranked[:3], ranked[-1], *np.flatnonzero(~kept.feasible)[:1])]
    for i in picked:
        a, b = streamed.grasp(i), kept.grasp(i)
        for key in ("q", "qd", "qdd", "tau"):
            np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    mask = np.isin(np.arange(len(kept)), picked)
    streamed.select(mask).trace_to_csv(tmp_path / "streamed.csv")
    kept.select(mask).trace_to_csv(tmp_path / "kept.csv")
    assert (tmp_path / "streamed.csv").read_bytes() == (tmp_path / "kept.csv").read_bytes()


def test_streamed_scene_trace_equals_the_kept_one(tmp_path):
    """A two-arm scene (equal sharing) streams under the same rule; its tuples and trace are unchanged."""
    scene = mag.load_scene(ROOT / "scenes" / "two_3r_bar.yaml")
    kept = mag.evaluate_scene(scene, max_tuples=20)
    C, K = len(scene.candidates), scene.task.samples
    # The two arms share the budget: between twice the streamed and twice the whole series' estimate.
    limit = int(budget.pair_series_bytes(C, 2, K, 3, 3) + budget.streamed_series_bytes(C, 2, K, 3, 3))
    with budget.memory_limit(limit):
        streamed = mag.evaluate_scene(scene, max_tuples=20)
    assert all(not s.kept for s in streamed.series) and all(s.kept for s in kept.series)
    np.testing.assert_array_equal(streamed.MAG, kept.MAG)
    np.testing.assert_array_equal(streamed.pair_index, kept.pair_index)
    streamed.trace_to_csv(tmp_path / "streamed.csv", top=3)
    kept.trace_to_csv(tmp_path / "kept.csv", top=3)
    assert (tmp_path / "streamed.csv").read_bytes() == (tmp_path / "kept.csv").read_bytes()


def test_a_budget_below_the_streamed_series_stops_before_computing(arm, objects, paper_task):
    """Even streamed, 210 candidates x 2 branches x 10^5 samples exceed 1 GiB: a one-line BudgetError."""
    task = dataclasses.replace(paper_task, samples=100_000)
    with budget.memory_limit("1G"), pytest.raises(BudgetError, match=r"would need about .*--max-memory"):
        mag.evaluate(arm, objects["rectangle"], task)


def _spread_candidates(n: int) -> list:
    """``n`` grasp points on a grid inside the paper's 1.25 x 0.5 m rectangle (object frame) [m]."""
    from mag.inputs.candidates import Candidate

    nx = int(np.ceil(np.sqrt(n * 2.5)))
    xs, ys = np.linspace(-0.6, 0.6, nx), np.linspace(-0.24, 0.24, int(np.ceil(n / nx)))
    pts = [(x, y) for x in xs for y in ys][:n]
    return [Candidate(id=i + 1, r_p=np.array([x, y, 0.0])) for i, (x, y) in enumerate(pts)]


def test_streamed_memory_stays_within_its_estimate(arm, objects, paper_task):
    """With jobs = 1 the numpy peak of a streamed run stays under the streamed estimate, a third of the
    whole series' (no unit's joint arrays outlive the unit)."""
    import tracemalloc

    cands = _spread_candidates(600)
    K = paper_task.samples
    full = budget.pair_series_bytes(len(cands), 2, K, 3, 3)
    streamed = budget.streamed_series_bytes(len(cands), 2, K, 3, 3)
    with budget.memory_limit(max(2**20, int((full + streamed) / 2))):
        tracemalloc.start()
        try:
            ev = mag.evaluate(arm, objects["rectangle"], paper_task, candidates=cands, jobs=1)
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
    assert ev.streamed
    assert peak < streamed < full / 3, (peak, streamed, full)


def test_recomputation_runs_each_unit_once_and_ignores_later_model_edits(arm, objects, paper_task, paper_results,
                                                                        monkeypatch):
    """ranking(top=...) of a streamed result recomputes each work unit it needs once; editing the robot
    afterwards (armature) does not change the recomputed torques (a model copy is recomputed)."""
    from mag.scoring import series as series_module

    kept = paper_results["rectangle"]
    robot = mag.load_robot(ROOT / "robots" / "planar_3r.urdf")
    with budget.memory_limit(_streaming_limit(robot, objects["rectangle"], paper_task)):
        ev = mag.evaluate(robot, objects["rectangle"], paper_task)
    robot.model.armature[:] += 1.0  # the caller edits its robot after the evaluation
    calls = []
    real = series_module.unit_series
    monkeypatch.setattr(series_module, "unit_series", lambda job, a, b: calls.append(a) or real(job, a, b))
    top = ev.ranking(top=10)
    best = kept.ranking_indices()[:10]
    units = {int(ev.series.candidate_index[ev.pair_index[i]]) // series_module.CHUNK for i in best}
    assert len(calls) == len(set(calls)) == len(units)
    for g, i in zip(top, best, strict=True):
        np.testing.assert_array_equal(g.tau, kept.tau[i])
    assert ev.grasp(-1).candidate_id == kept.grasp(-1).candidate_id
    np.testing.assert_array_equal(ev.grasp(-1).q, kept.q[-1])

