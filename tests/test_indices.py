"""Grasp matrix, CN and D: eqs. 22-23, 26-27 and Proposition 2 (docs/method.md#checks-against-the-paper)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mag.inputs.task import TaskSpace
from mag.scoring.indices import actuator_power, grasp_matrix, inverse_condition_number, manipulability, object_jacobian

coord = st.floats(min_value=-3.0, max_value=3.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(coord, coord)
def test_planar_singular_values_follow_eq_23(rx, ry):
    """G has singular values 1 and (sqrt2/2) sqrt(2 + rho +- sqrt(4 rho + rho^2)), rho = |r|^2."""
    G = grasp_matrix(np.array([rx, ry, 0.0]), TaskSpace.PLANAR)
    rho = rx**2 + ry**2
    expected = np.sort([1.0,
                        np.sqrt(2) / 2 * np.sqrt(2 + rho + np.sqrt(4 * rho + rho**2)),
                        np.sqrt(2) / 2 * np.sqrt(max(2 + rho - np.sqrt(4 * rho + rho**2), 0.0))])
    np.testing.assert_allclose(np.sort(np.linalg.svd(G, compute_uv=False)), expected, rtol=1e-9, atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(coord, coord)
def test_det_G_is_one(rx, ry):
    """det G = 1 for any grasp point (eq. 26)."""
    G = grasp_matrix(np.array([rx, ry, 0.0]), TaskSpace.PLANAR)
    assert np.linalg.det(G) == pytest.approx(1.0, abs=1e-12)


def test_planar_G_matches_eq_20():
    """Planar G = [[1,0,0],[0,1,0],[-ry,rx,1]] and G^T maps the COM twist to the grasp point."""
    r = np.array([0.3, -0.2, 0.0])
    G = grasp_matrix(r, TaskSpace.PLANAR)
    np.testing.assert_array_equal(G, [[1, 0, 0], [0, 1, 0], [0.2, 0.3, 1]])
    v_cm = np.array([0.5, -0.1, 0.7])  # vx, vy, wz
    v_p = v_cm[:2] + v_cm[2] * np.array([-r[1], r[0]])
    np.testing.assert_allclose(G.T @ v_cm, [*v_p, v_cm[2]])


def test_cn_is_one_only_at_com():
    """Proposition 2: with Lc = 1 m, CN = 1 at the COM and < 1 anywhere else."""
    rng = np.random.default_rng(7)
    r = np.column_stack([rng.uniform(-2, 2, 500), rng.uniform(-2, 2, 500), np.zeros(500)])
    cn = inverse_condition_number(grasp_matrix(r, TaskSpace.PLANAR))
    assert np.all(cn < 1.0)
    assert inverse_condition_number(grasp_matrix(np.zeros(3), TaskSpace.PLANAR)) == pytest.approx(1.0)
    small = inverse_condition_number(grasp_matrix(np.array([1e-3, 0, 0]), TaskSpace.PLANAR))
    assert small < 1.0


def test_cn_decreases_with_distance():
    """CN falls monotonically along a ray from the COM."""
    radii = np.linspace(0.01, 2.0, 50)
    r = np.column_stack([radii * np.cos(0.4), radii * np.sin(0.4), np.zeros(50)])
    cn = inverse_condition_number(grasp_matrix(r, TaskSpace.PLANAR))
    assert np.all(np.diff(cn) < 0)


def test_unit_normalisation_is_eq_5_literally():
    """lc='unit' gives diag(|r| I, I) G diag(I/|r|, I/|r|) and keeps G at the COM."""
    r = np.array([0.3, 0.4, 0.0])
    G = grasp_matrix(r, TaskSpace.PLANAR)
    n = np.linalg.norm(r)
    left = np.diag([n, n, 1.0])
    right = np.diag([1 / n, 1 / n, 1 / n])
    np.testing.assert_allclose(grasp_matrix(r, TaskSpace.PLANAR, "unit"), left @ G @ right)
    np.testing.assert_array_equal(grasp_matrix(np.zeros(3), TaskSpace.PLANAR, "unit"), np.eye(3))
    r6 = np.array([0.1, -0.2, 0.3])
    G6 = grasp_matrix(r6, TaskSpace.SPATIAL)
    n6 = np.linalg.norm(r6)
    L = np.diag([n6] * 3 + [1.0] * 3)
    Rt = np.eye(6) / n6
    np.testing.assert_allclose(grasp_matrix(r6, TaskSpace.SPATIAL, "unit"), L @ G6 @ Rt)


def test_lc_scales_the_moment_arm():
    """G_hat with Lc equals G of r / Lc."""
    r = np.array([0.6, -0.9, 0.0])
    np.testing.assert_allclose(grasp_matrix(r, TaskSpace.PLANAR, 2.0), grasp_matrix(r / 2.0, TaskSpace.PLANAR))


def test_spatial_G_maps_twist_to_grasp_point():
    """Spatial G^T [v; w] = [v + w x r; w] (eq. 2 with S_obj = I)."""
    rng = np.random.default_rng(3)
    r, v, w = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    G = grasp_matrix(r, TaskSpace.SPATIAL)
    np.testing.assert_allclose(G.T @ np.concatenate([v, w]), np.concatenate([v + np.cross(w, r), w]), atol=1e-12)


def test_D_does_not_depend_on_G_for_square_J():
    """Eq. 27: with det G = 1 and a square J, D = |det J| whatever the grasp point."""
    rng = np.random.default_rng(11)
    J = rng.normal(size=(20, 3, 3))
    r = np.column_stack([rng.uniform(-1, 1, 20), rng.uniform(-1, 1, 20), np.zeros(20)])
    D = manipulability(object_jacobian(r, J, TaskSpace.PLANAR))
    np.testing.assert_allclose(D, np.abs(np.linalg.det(J)), rtol=1e-10)


@pytest.mark.parametrize("space", [TaskSpace.PLANAR, TaskSpace.SPATIAL])
@pytest.mark.parametrize("n", [3, 6, 7])
def test_D_without_G_equals_eq_8(space, n):
    """D from the task Jacobian alone (as the evaluation computes it) equals eq. 8 with J* = inv(G^T) J
    formed by an explicit inverse, square and wide, at random grasp points."""
    rng = np.random.default_rng(n)
    m = len(space.rows)
    if n < m:
        pytest.skip("fewer joints than task rows")
    r = rng.normal(size=(10, 3))
    if space is TaskSpace.PLANAR:
        r[:, 2] = 0.0
    J = rng.normal(size=(10, m, n))
    Js = np.linalg.inv(np.swapaxes(grasp_matrix(r, space), -1, -2)) @ J
    eq8 = np.sqrt(np.linalg.det(Js @ np.swapaxes(Js, -1, -2)))
    np.testing.assert_allclose(manipulability(J), eq8, rtol=1e-10)


@pytest.mark.parametrize("space", [TaskSpace.PLANAR, TaskSpace.SPATIAL])
def test_object_jacobian_equals_explicit_inverse(space):
    """The closed-form J* equals inv(G^T) J computed by numpy."""
    rng = np.random.default_rng(2)
    m = len(space.rows)
    r = rng.normal(size=(4, 3))
    if space is TaskSpace.PLANAR:
        r[:, 2] = 0.0
    J = rng.normal(size=(4, m, 7))
    G = grasp_matrix(r, space)
    np.testing.assert_allclose(object_jacobian(r, J, space), np.linalg.inv(np.swapaxes(G, -1, -2)) @ J, atol=1e-12)


def test_D_for_a_wide_J_matches_an_independent_formula():
    """For a 3x5 J, D = sqrt(det(J* J*^T)) with J* = G^-T J computed by an explicit inverse."""
    rng = np.random.default_rng(5)
    J = rng.normal(size=(3, 5))
    r = np.array([0.2, -0.7, 0.0])
    G = grasp_matrix(r, TaskSpace.PLANAR)
    Js = np.linalg.inv(G.T) @ J
    assert manipulability(object_jacobian(r, J, TaskSpace.PLANAR)) == pytest.approx(
        np.sqrt(np.linalg.det(Js @ Js.T)), rel=1e-12)


def test_power_is_sum_of_absolute_joint_powers():
    """P = sum |tau_k qd_k| (eq. 10)."""
    tau = np.array([[1.0, -2.0, 3.0]])
    qd = np.array([[-0.5, 0.5, 2.0]])
    assert actuator_power(tau, qd)[0] == pytest.approx(0.5 + 1.0 + 6.0)


def test_cn_is_smallest_over_largest_singular_value():
    """CN = sigma_min / sigma_max (eq. 7): diag(1, 2, 4) gives 1/4, and 1/8 for diag(8, 1, 2), batched."""
    G = np.array([np.diag([1.0, 2.0, 4.0]), np.diag([8.0, 1.0, 2.0])])
    np.testing.assert_allclose(inverse_condition_number(G), [0.25, 0.125], rtol=1e-14)


def test_unit_normalisation_is_per_point_in_a_batch():
    """lc = 'unit' divides each grasp point's moment block by its own |r|: (3, 4) -> (0.6, 0.8), 1/5 corner."""
    G = grasp_matrix(np.array([[3.0, 4.0, 0.0], [0.0, 2.0, 0.0]]), TaskSpace.PLANAR, lc="unit")
    np.testing.assert_allclose(G[0, 2], [-0.8, 0.6, 0.2], rtol=1e-14)
    np.testing.assert_allclose(G[1, 2], [-1.0, 0.0, 0.5], rtol=1e-14)


@pytest.mark.parametrize("lc,match", [(0.0, "lc must be positive, got 0.0"), (-1.0, "lc must be positive"),
                                      ("metre", "lc must be a length in m or 'unit', got 'metre'")])
def test_bad_characteristic_length(lc, match):
    """Lc must be a positive length or 'unit': zero is not a length the moment arm can be divided by."""
    with pytest.raises(ValueError, match=match):
        grasp_matrix(np.array([1.0, 0.0, 0.0]), TaskSpace.PLANAR, lc=lc)


def test_D_batched_wide_and_below_one():
    """A batch of wide 2x3 J (leading axis of 2): D = sqrt(det(J J^T)), by hand 0.5 and sqrt(0.02)."""
    J = np.array([[[0.5, 0.0, 0.0], [0.0, 1.0, 0.0]],
                  [[0.1, 0.1, 0.0], [0.0, 0.0, 1.0]]])
    # det(J J^T): 0.25 * 1 = 0.25; (0.01 + 0.01) * 1 = 0.02.
    np.testing.assert_allclose(manipulability(J), [0.5, np.sqrt(0.02)], rtol=1e-14)


def test_D_of_a_rank_deficient_wide_J_is_zero_not_nan():
    """Rows of J linearly dependent: det(J J^T) = 0 analytically. Round-off may put it slightly below
    zero (here -2.3e-15 with OpenBLAS/LAPACK); D must then be 0, not NaN."""
    a = np.array([0.63, 0.83, 0.21])
    J = np.array([a, 2.3 * a])
    D = manipulability(J)
    assert np.isfinite(D) and 0.0 <= D < 1e-6


def test_power_with_rates_other_than_their_inverse():
    """P = |2 * 0.5| + |-3 * 4| = 13 W (a product, which a ratio would make 4 + 0.75)."""
    assert actuator_power(np.array([2.0, -3.0]), np.array([0.5, 4.0])) == pytest.approx(13.0, rel=1e-15)
