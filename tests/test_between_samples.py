"""A sampled task's path between its samples (docs/method.md#between-samples).

Checked against an analytic path whose rotation axis turns (so no fixed-axis shortcut can hide an
error): positions, rotations and their exact rates in closed form.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import mag
from mag.exceptions import MagError

A = np.array([0.3, -0.2, 0.5])  # rad/s: first rotation, about a fixed axis
B = np.array([0.0, 0.6, 0.4])  # rad: second rotation's vector, scaled by sin t


def analytic(t: np.ndarray):
    """p, R, v, omega, a, alpha of p(t) = (sin t, cos 2t, t^2 / 3), R(t) = exp(A t) exp(B sin t)."""
    p = np.stack([np.sin(t), np.cos(2 * t), t**2 / 3], axis=1)
    v = np.stack([np.cos(t), -2 * np.sin(2 * t), 2 * t / 3], axis=1)
    a = np.stack([-np.sin(t), -4 * np.cos(2 * t), np.full_like(t, 2 / 3)], axis=1)
    R1 = np.array([pin.exp3(A * tk) for tk in t])
    R = np.array([R1[k] @ pin.exp3(B * np.sin(tk)) for k, tk in enumerate(t)])
    R1B = np.einsum("kij,j->ki", R1, B)
    omega = A + R1B * np.cos(t)[:, None]
    alpha = np.cross(A, R1B) * np.cos(t)[:, None] - R1B * np.sin(t)[:, None]
    return p, R, v, omega, a, alpha


def homogeneous(p: np.ndarray, R: np.ndarray) -> np.ndarray:
    T = np.zeros((len(p), 4, 4))
    T[:, :3, :3], T[:, :3, 3], T[:, 3, 3] = R, p, 1.0
    return T


def make_task(kind: str, K: int, T: float = 2.0) -> mag.Task:
    """A sampled task of the analytic path: poses only, poses + twists, or poses + twists + accels."""
    t = np.linspace(0.0, T, K)
    p, R, v, w, a, al = analytic(t)
    twists = np.hstack([v, w]) if kind in ("twists", "accels") else None
    accels = np.hstack([a, al]) if kind == "accels" else None
    return mag.Task.from_samples(t, homogeneous(p, R), twists, accels, gravity=[0, 0, -9.81])


def rotation_error(R1: np.ndarray, R2: np.ndarray) -> float:
    return max(float(np.linalg.norm(pin.log3(x.T @ y))) for x, y in zip(R1, R2, strict=True))


KINDS = ("poses", "twists", "accels")


@pytest.mark.parametrize("kind", KINDS)
def test_at_the_samples_the_path_is_the_samples(kind):
    task = make_task(kind, 9)
    samples, at = task.sample(), task.at_times(task.sample().t)
    for name in ("p", "v", "omega", "a", "alpha"):
        np.testing.assert_allclose(getattr(at, name), getattr(samples, name), rtol=0, atol=1e-12, err_msg=name)
    assert rotation_error(at.R, samples.R) < 1e-12


@pytest.mark.parametrize("kind", ("twists", "accels"))
def test_given_rates_select_the_quintic_hermite(kind):
    assert isinstance(make_task(kind, 9).between, mag.inputs.trajectory.QuinticHermitePath)
    assert isinstance(make_task("poses", 9).between, mag.inputs.trajectory.PoseSpline)


def midpoint_errors(K: int) -> tuple[float, float, float]:
    """Largest position [m], rotation [rad] and angular-velocity errors of the quintic Hermite at the
    midpoints of K exact samples of the analytic path."""
    task = make_task("accels", K)
    t = task.sample().t
    mid = 0.5 * (t[1:] + t[:-1])
    at = task.at_times(mid)
    p, R, _v, w, _a, _al = analytic(mid)
    return float(np.abs(at.p - p).max()), rotation_error(at.R, R), float(np.abs(at.omega - w).max())


def test_quintic_hermite_converges_at_sixth_order():
    """Halving h divides the midpoint errors by about 2^6 = 64 (position and rotation) and 2^5 (omega)."""
    coarse, fine = midpoint_errors(9), midpoint_errors(17)
    assert coarse[0] < 1e-4 and coarse[1] < 1e-4
    assert coarse[0] / fine[0] > 45, (coarse, fine)
    assert coarse[1] / fine[1] > 45, (coarse, fine)
    assert coarse[2] / fine[2] > 22, (coarse, fine)


def test_fitted_spline_converges_at_fourth_order_inside():
    """Poses only: the not-a-knot spline's position error between samples falls ~16x per halving."""
    errs = []
    for K in (17, 33):
        task = make_task("poses", K)
        t = task.sample().t
        mid = 0.5 * (t[1:] + t[:-1])[3:-3]  # away from the ends
        at = task.at_times(mid)
        p, R, *_ = analytic(mid)
        errs.append((np.abs(at.p - p).max(), rotation_error(at.R, R)))
    assert errs[0][0] / errs[1][0] > 10 and errs[0][1] / errs[1][1] > 10, errs


@pytest.mark.parametrize("kind", KINDS)
def test_the_rates_are_the_derivatives_of_the_path_between_samples(kind):
    """v, omega, a, alpha returned between samples equal central differences of the returned path."""
    task = make_task(kind, 7)
    t = np.array([0.37, 0.81, 1.29, 1.66])
    e = 1e-5
    at, lo, hi = task.at_times(t), task.at_times(t - e), task.at_times(t + e)
    np.testing.assert_allclose((hi.p - lo.p) / (2 * e), at.v, atol=1e-8)
    np.testing.assert_allclose((hi.v - lo.v) / (2 * e), at.a, atol=1e-7)
    omega = np.array([pin.log3(h @ lo_.T) for h, lo_ in zip(hi.R, lo.R, strict=True)]) / (2 * e)
    np.testing.assert_allclose(omega, at.omega, atol=1e-8)
    np.testing.assert_allclose((hi.omega - lo.omega) / (2 * e), at.alpha, atol=1e-7)


@pytest.mark.parametrize("kind", KINDS)
def test_the_path_is_c2_at_the_samples(kind):
    task = make_task(kind, 7)
    knots = task.sample().t[1:-1]
    e = 1e-9
    left, right = task.at_times(knots - e), task.at_times(knots + e)
    for name in ("p", "v", "omega", "a", "alpha"):
        np.testing.assert_allclose(getattr(left, name), getattr(right, name), atol=1e-6, err_msg=name)


def test_a_waypoint_task_follows_its_waypoint_spline(tmp_path):
    """Between the K uniform samples the path is the spline through the waypoints: it passes through
    every waypoint, also where no sample lands on one."""
    tw = np.array([0.0, 0.7, 1.1, 1.9, 2.5])
    p, R, *_ = analytic(tw)
    rows = []
    for k in range(len(tw)):
        quat = pin.Quaternion(R[k]).coeffs()
        rows.append(f"  - {{t: {float(tw[k])!r}, position: [{', '.join(repr(float(x)) for x in p[k])}], "
                    f"quaternion: [{', '.join(repr(float(x)) for x in quat)}]}}")
    f = tmp_path / "wp.yaml"
    f.write_text("name: wp\nspace: spatial\ngravity: [0, 0, -9.81]\nsamples: 6\nwaypoints:\n" + "\n".join(rows) + "\n")
    task = mag.load_task(f)
    assert not np.isin(tw[1:-1], task.sample().t).any()
    at = task.at_times(tw)
    np.testing.assert_allclose(at.p, p, atol=1e-12)
    assert rotation_error(at.R, R) < 1e-9


def test_times_outside_the_samples_are_refused():
    task = make_task("accels", 7)
    with pytest.raises(MagError, match="outside"):
        task.at_times(np.array([-0.1, 1.0]))
    with pytest.raises(MagError, match="outside"):
        task.at_times(np.array([np.nan]))
