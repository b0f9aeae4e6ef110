"""The hulls' projection bound of the clearance search (docs/method.md#clearance).

:func:`mag.feasibility.convex_bounds.projection_gaps` against coal's GJK on random convex hulls built here, and the
Panda box task's clearances with and without the projections."""

from __future__ import annotations

import dataclasses

import coal
import numpy as np
import pinocchio as pin
import pytest

import mag
from mag.feasibility import path_check
from mag.feasibility.convex_bounds import projection_gaps


def _hull(points: np.ndarray) -> coal.Convex:
    """coal's convex hull of ``points`` (built here, not by mag)."""
    vec = coal.StdVec_Vec3s()
    for p in points:
        vec.append(p)
    return coal.Convex.convexHull(vec, False, None)


def _placements(rng: np.random.Generator, K: int) -> list[pin.SE3]:
    """K placements 0.4-0.5 m from the origin near one another, as along a path: a random start, then turned and
    moved a little each step (in its own frame)."""
    M = pin.SE3(pin.exp3(rng.normal(size=3)), np.array([0.45, 0.0, 0.0]) + rng.normal(scale=0.02, size=3))
    out = []
    for _ in range(K):
        out.append(M.copy())
        M = M * pin.exp6(pin.Motion(rng.normal(scale=0.003, size=6)))
    return out


def _relative(placements: list[pin.SE3]) -> tuple[np.ndarray, np.ndarray]:
    """b's placements in a's frame (a at the origin) as :func:`projection_gaps` takes them: ``R_b^T`` stacked and
    b's origins."""
    return (np.concatenate([M.rotation.T for M in placements]), np.array([M.translation for M in placements]))


@pytest.mark.parametrize("seed", range(6))
def test_projection_gaps_bound_the_hulls_distance(seed):
    """Hull a at the origin, hull b at 20 placements about 0.45 m away: the gap on any direction never exceeds coal's
    distance, and on the direction of the nearest points at one placement it equals the distance there (to the
    slack, GJK's tolerance) and stays within a millimetre of it at the placements next to it."""
    rng = np.random.default_rng(seed)
    pa, pb = rng.normal(scale=0.05, size=(40, 3)), rng.normal(scale=0.03, size=(12, 3))
    a, b = _hull(pa), _hull(pb)
    pa, pb = np.asarray(a.points(), dtype=float), np.asarray(b.points(), dtype=float)
    placements = _placements(rng, 20)
    request, distances, normals = coal.DistanceRequest(), [], []
    request.gjk_tolerance = 1e-12
    for M in placements:
        result = coal.DistanceResult()
        distances.append(coal.distance(a, coal.Transform3s(), b, coal.Transform3s(M.rotation, M.translation),
                                       request, result))
        normals.append(np.asarray(result.normal, dtype=float).copy())
    distances = np.array(distances)
    assert np.all(distances > 0.1)
    relative, offset = _relative(placements)
    for direction in rng.normal(size=(30, 3)):
        direction /= np.linalg.norm(direction)
        assert np.all(projection_gaps(relative, offset, pa, pb, direction[None])[:, 0] <= distances + 1e-9)
    k = 7
    gaps = projection_gaps(relative, offset, pa, pb, normals[k][None])[:, 0]
    assert abs(gaps[k] - distances[k]) < 5e-9  # the slack: GJK's tolerance
    assert np.all(gaps <= distances + 1e-9)
    assert np.all(distances[k - 1:k + 2] - gaps[k - 1:k + 2] < 1e-3)


def test_an_overlapping_pair_gets_a_negative_bound():
    """Two unit cubes overlapping by 0.25 m along x: the gap along x is -0.25 (minus the penetration depth)."""
    cube = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float)
    gap = projection_gaps(np.eye(3), np.array([[0.75, 0.0, 0.0]]), cube, cube, np.array([[1.0, 0.0, 0.0]]))
    assert -0.25 - 1e-8 < gap[0, 0] < -0.25


def _box_task(arm: str) -> tuple[mag.Robot, mag.GraspObject, mag.Task]:
    """``arm`` carrying the bundled box along the spatial line at 31 samples."""
    return mag.load_robot(arm), mag.load_object("box"), dataclasses.replace(mag.load_task("spatial_line"), samples=31)


def _counted(monkeypatch: pytest.MonkeyPatch, name: str) -> dict[str, int]:
    """The calls to Pinocchio's ``name`` from here on, counted in ``["n"]`` (which the caller may reset)."""
    calls, real = {"n": 0}, getattr(pin, name)

    def counted(*args):
        calls["n"] += 1
        return real(*args)

    monkeypatch.setattr(path_check.pin, name, counted)
    return calls


def test_the_projections_change_no_clearance_and_save_hull_distances(monkeypatch):
    """The Panda box task at 31 samples: the same clearances, times and bodies with the projections as without,
    and fewer hull distances (the Panda's link 5 stays within a fraction of a millimetre of a finger along most
    paths: without the projections the search takes the hulls' distance at most of their samples)."""
    robot, box, task = _box_task("panda")
    taken = _counted(monkeypatch, "computeDistance")
    with_projections = mag.evaluate(robot, box, task, jobs=1)
    with_count = taken["n"]
    monkeypatch.setattr(path_check.PathCollisions, "_project", lambda *args: None)
    taken["n"] = 0
    without = mag.evaluate(robot, box, task, jobs=1)
    assert int(with_projections.feasible.sum()) > 10
    np.testing.assert_array_equal(with_projections.clearance, without.clearance)
    np.testing.assert_array_equal(with_projections.feasible, without.feasible)
    assert with_count < 0.6 * taken["n"], (with_count, taken["n"])


def test_pieces_gaps_bound_each_piece_distance():
    """Three hulls a_i given one after the other (as a mesh's convex pieces), one hull b at 10 placements: each
    column of the gaps, on its own piece's direction of nearest points at one placement, never exceeds that
    piece's distance from coal and equals it there."""
    rng = np.random.default_rng(7)
    pieces = [rng.normal(scale=0.03, size=(20, 3)) + np.array([0.0, 0.08 * i, 0.0]) for i in range(3)]
    hulls = [_hull(p) for p in pieces]
    pieces = [np.asarray(h.points(), dtype=float) for h in hulls]
    b = _hull(rng.normal(scale=0.02, size=(10, 3)))
    pb = np.asarray(b.points(), dtype=float)
    placements = _placements(rng, 10)
    request = coal.DistanceRequest()
    request.gjk_tolerance = 1e-12
    distances, normals = np.empty((10, 3)), np.empty((3, 3))
    for k, M in enumerate(placements):
        for i, h in enumerate(hulls):
            result = coal.DistanceResult()
            distances[k, i] = coal.distance(h, coal.Transform3s(), b, coal.Transform3s(M.rotation, M.translation),
                                            request, result)
            if k == 4:
                normals[i] = result.normal
    relative, offset = _relative(placements)
    starts = np.cumsum([0] + [len(p) for p in pieces[:-1]])
    gaps = projection_gaps(relative, offset, np.concatenate(pieces), pb, normals, starts)
    assert gaps.shape == (10, 3)
    assert np.all(gaps <= distances + 1e-9)
    np.testing.assert_allclose(gaps[4], distances[4], atol=5e-9)


@pytest.mark.parametrize("arm", ["ur5", "panda"])
def test_the_tightened_bounds_change_no_verdict_and_save_coal_checks(arm, monkeypatch):
    """The box task at 31 samples on the UR5 (its forearm's hollow comes within a centimetre of the held box along
    most paths, and paths collide at their first sample and later) and the Panda: the same feasibility, reasons
    and clearances with the pairs near at many samples bounded by projection before coal checks them as without,
    and at most half the coal collision checks."""
    robot, box, task = _box_task(arm)
    checks = _counted(monkeypatch, "computeCollision")
    tightened = mag.evaluate(robot, box, task, jobs=1)
    with_count = checks["n"]
    monkeypatch.setattr(path_check.PathCollisions, "_tightened", lambda self, walk, ask: ask)
    checks["n"] = 0
    plain = mag.evaluate(robot, box, task, jobs=1)
    assert 0 < int(tightened.feasible.sum()) < len(tightened)
    assert any("collision" in r for r in plain.reasons)
    np.testing.assert_array_equal(tightened.feasible, plain.feasible)
    assert list(tightened.reasons) == list(plain.reasons)
    np.testing.assert_array_equal(tightened.clearance, plain.clearance)
    assert with_count < 0.5 * checks["n"], (with_count, checks["n"])
