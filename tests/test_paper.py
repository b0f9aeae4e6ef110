"""The paper's case study end to end: the independent reference, the section 5 conclusion."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from conftest import DATA, PAPER_OBJECTS


def _read(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _key(row):
    return (round(float(row["rx"]), 9), round(float(row["ry"]), 9), row["branch"])


def test_rectangle_matches_independent_reference(paper_results, tmp_path):
    """C, D, R, MAG and feasibility of the rectangle agree to 1e-12 with an independent implementation
    (the contract asks 1e-6; the largest difference is 3.2e-13)."""
    out = tmp_path / "rectangle.csv"
    paper_results["rectangle"].to_csv(out)
    ref = {_key(r): r for r in _read(DATA / "rectangle_paper_reference.csv")}
    mine = {_key(r): r for r in _read(out)}
    assert set(mine) == set(ref) and len(ref) == 170
    for key, r in ref.items():
        m = mine[key]
        assert m["feasible"] == r["feasible"], key
        assert int(m["id"]) == int(r["id"]), key
        if r["feasible"] == "true":
            for col in ("C", "D", "R", "MAG"):
                assert float(m[col]) == pytest.approx(float(r[col]), abs=1e-12), (key, col)


@pytest.mark.parametrize("name", PAPER_OBJECTS)
@pytest.mark.parametrize("branch", ["positive", "negative"])
def test_com_ranks_first_with_default_weights(paper_results, name, branch):
    """Section 5: with the default weights the COM has the highest MAG, per object and branch."""
    ev = paper_results[name].filter(branch=branch, feasible=True)
    best = int(np.argmax(ev.MAG))
    assert ev.is_com[best], f"best is id {ev.ids[best]}"
    ordered = np.sort(ev.MAG)[::-1]
    assert 0.002 < ordered[0] - ordered[1] < 0.01


@pytest.mark.parametrize("name", PAPER_OBJECTS)
def test_com_wins_through_c_not_d_or_r(paper_results, name):
    """The COM maximises C; it maximises neither D nor R (docs/method.md#checks-against-the-paper)."""
    ev = paper_results[name].filter(feasible=True)
    com = ev.is_com
    assert np.all(ev.C[com] == pytest.approx(1.0)) and np.all(ev.C[~com] < 1.0)
    assert not ev.is_com[int(np.argmax(ev.D))]
    assert not ev.is_com[int(np.argmax(ev.R))]


@pytest.mark.parametrize("name", PAPER_OBJECTS)
def test_exact_thirds_also_pick_the_com(paper_results, name):
    """With exact thirds the COM still ranks first in both branches."""
    ev = paper_results[name].reweight((1 / 3, 1 / 3, 1 / 3))
    for branch in ("positive", "negative"):
        sub = ev.filter(branch=branch, feasible=True)
        assert sub.is_com[int(np.argmax(sub.MAG))]


@pytest.mark.parametrize("name", PAPER_OBJECTS)
def test_indices_are_in_unit_interval(paper_results, name):
    """C, D, R and MAG of feasible pairs lie in [0, 1]; infeasible pairs have none."""
    ev = paper_results[name]
    f = ev.feasible
    for values in (ev.C, ev.D, ev.R, ev.MAG):
        assert np.all((values[f] >= 0) & (values[f] <= 1))
        assert np.all(np.isnan(values[~f]))


def test_power_vanishes_at_rest_so_p_is_one(paper_results):
    """Both path ends are at rest: P = 0 there (zero rule gives p = 1)."""
    ev = paper_results["rectangle"]
    P = ev.P[ev.feasible]
    assert np.all(np.abs(P[:, [0, -1]]) <= 1e-12)
    assert np.all(P[:, 1:-1] > 0)


def test_infeasible_rows_name_their_reason(paper_results):
    """The L-shape and the bar each have one out-of-reach corner, reported in both branches."""
    for name, cid in (("l_shape", 85), ("bar", 84)):
        bad = paper_results[name].filter(feasible=False)
        assert sorted(bad.ids.tolist()) == [cid, cid]
        assert all(r.startswith("unreachable at t = 0 s") for r in bad.reasons)
