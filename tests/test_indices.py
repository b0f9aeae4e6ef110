"""Grasp matrix, CN and D: eqs. 22-23, 26-27 and Proposition 2 (docs/method.md#checks-against-the-paper)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mag.indices import actuator_power, grasp_matrix, inverse_condition_number, manipulability, object_jacobian
from mag.task import TaskSpace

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
