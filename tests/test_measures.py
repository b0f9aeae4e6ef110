"""Manipulability measures beside MAG (issue 24): checked against robotics-toolbox-python's ``manipulability``,
pycapacity's ellipsoids, a direct minimisation and hand values on the 3R (docs/method.md#manipulability-measures).

Counts: 1000 random Panda configurations against pycapacity (all measures but Asada's), 300 of them against
robotics-toolbox (Yoshikawa, inverse condition, minimum singular value: its own URDF parse and Jacobian) and 12
for Asada's (robotics-toolbox's inertia takes ~70 ms per configuration); 200 random UR5 configurations against both.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import re

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROOT, run_cli
from scipy.optimize import minimize

import mag
from mag.exceptions import UsageError
from mag.inputs.robot import load_robot_by_name_or_path
from mag.scoring import measures as ms

pycapacity = pytest.importorskip("pycapacity.robot")
rtb = pytest.importorskip("roboticstoolbox")
REL = 1e-8


def states(model: pin.Model, frame: str, n: int, seed: int):
    """(n, 6, nv) J at ``frame`` (world-aligned), M and g of ``n`` seeded random configurations (and q)."""
    np.random.seed(seed)  # pinocchio's randomConfiguration draws from numpy's global generator
    data, fid = model.createData(), model.getFrameId(frame)
    q = np.array([pin.randomConfiguration(model) for _ in range(n)])
    J, M, g = np.empty((n, 6, model.nv)), np.empty((n, model.nv, model.nv)), np.empty((n, model.nv))
    for k in range(n):
        pin.computeJointJacobians(model, data, q[k])
        pin.framesForwardKinematics(model, data, q[k])
        J[k] = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        Mk = pin.crba(model, data, q[k])
        M[k] = np.triu(Mk) + np.triu(Mk, 1).T
        g[k] = pin.computeGeneralizedGravity(model, data, q[k])
    return q, J, M, g


def rel(a, b) -> float:
    """Largest relative difference."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b) / np.abs(b)))


def rtb_robot(robot: mag.Robot, tmp_path):
    """robotics-toolbox's model of ``robot``'s URDF (the gripper's finger links and joints removed, as mag
    locks them: robotics-toolbox's inertia needs a chain of the arm's joints only) and Pinocchio's of the same file."""
    import xacrodoc.packages
    from roboticstoolbox.models.URDF.URDFRobot import URDF_file

    xacrodoc.packages.update_package_cache({"example-robot-data": str(robot.source).split("/robots/")[0]})
    text = re.sub(r'<link name="panda_(left|right)finger">.*?</link>', "", robot.source.read_text(), flags=re.S)
    text = re.sub(r'<joint name="panda_finger_joint\d".*?</joint>', "", text, flags=re.S)
    path = tmp_path / robot.source.name
    path.write_text(text)
    links, name, *_ = URDF_file(str(path))
    return rtb.Robot(links, name=name), pin.buildModelFromUrdf(str(path))


def rtb_measure(robot, J, q, method: str) -> float:
    """robotics-toolbox's ``manipulability`` of one configuration (its 'ambiguous end-effector' print muted)."""
    with contextlib.redirect_stdout(io.StringIO()):
        return float(robot.manipulability(J=J, q=q, method=method))


@pytest.fixture(scope="module")
def paper_measured(arm, paper_task, objects) -> dict[str, mag.Evaluation]:
    """The paper's three objects with the measures computed (they are off by default)."""
    return {name: mag.evaluate(arm, obj, paper_task, measures=True) for name, obj in objects.items()}


@pytest.fixture(scope="module")
def panda():
    return load_robot_by_name_or_path("panda")


@pytest.fixture(scope="module")
def panda_states(panda):
    return states(panda.model, panda.ee_frame, 1000, 24)


def test_kinematic_and_dynamic_measures_match_pycapacity_on_1000_panda_configurations(panda, panda_states):
    """Yoshikawa, inverse condition, minimum singular value, force volume and dynamic manipulability equal the
    products and ratios of pycapacity's velocity, force and acceleration ellipsoid radii, to 1e-8 relative."""
    _q, J, M, g = panda_states
    tau = panda.model.effortLimit
    got = ms.measures(J, M, g, M, g, tau)
    ref = np.empty((len(J), 5))
    for k in range(len(J)):
        v = pycapacity.velocity_ellipsoid(J[k], np.ones(7)).radii
        f = pycapacity.force_ellipsoid(J[k], tau).radii
        a = pycapacity.acceleration_ellipsoid(J[k], M[k], tau).radii
        ref[k] = [np.prod(v), v.min() / v.max(), v.min(), ms.ball_volume(6) * np.prod(f), np.prod(a)]
    idx = [ms.MEASURES.index(n) for n in ("yoshikawa", "inv_condition", "min_singular", "force_volume", "dynamic")]
    assert rel(got[:, idx], ref) < REL


def test_dynamic_gravity_is_the_inscribed_radius_of_the_shifted_pycapacity_ellipsoid(panda, panda_states):
    """dynamic_gravity is min over unit directions d of the shifted ellipsoid's support c.d + |S U^T d|
    (pycapacity's radii S and axes U, centre c = -J M^-1 g), found by a direct minimisation from many starts."""
    _q, J, M, g = panda_states
    tau = panda.model.effortLimit
    got = ms.inertial_measures(J[:6], M[:6], g[:6], tau)[:, 2]
    rng = np.random.default_rng(3)
    for k in range(6):
        e = pycapacity.acceleration_ellipsoid(J[k], M[k], tau)
        c = -J[k] @ np.linalg.solve(M[k], g[k])

        def support(x, e=e, c=c):
            n = np.linalg.norm(x)
            d = x / n
            w = e.radii * (e.rotation.T @ d)
            grad_d = c + e.rotation @ (e.radii * w) / np.linalg.norm(w)
            return c @ d + np.linalg.norm(w), (grad_d - d * (d @ grad_d)) / n

        starts = list(rng.standard_normal((6, 6))) + list(e.rotation.T) + list(-e.rotation.T)
        best = min(minimize(support, x0, jac=True, method="BFGS", options={"gtol": 1e-13}).fun for x0 in starts)
        assert got[k] == pytest.approx(max(best, 0.0), rel=1e-6, abs=1e-9)


def test_measures_match_robotics_toolbox_on_the_same_panda_urdf(panda, tmp_path):
    """robotics-toolbox's yoshikawa, invcondition, minsingular (its Jacobian, 300 configurations) and asada
    (its Jacobian and inertia, 12) of the same URDF equal ours from Pinocchio's J and M, to 1e-8 relative."""
    robot, model = rtb_robot(panda, tmp_path)
    q, J, M, g = states(model, "panda_hand_tcp", 300, 5)
    got = ms.measures(J, M, g, M, g, model.effortLimit)
    ets = robot.ets(end="panda_hand_tcp")
    for name, method in (("yoshikawa", "yoshikawa"), ("inv_condition", "invcondition"),
                         ("min_singular", "minsingular")):
        ref = [rtb_measure(robot, ets.jacob0(q[k]), q[k], method) for k in range(len(q))]
        assert rel(got[:, ms.MEASURES.index(name)], ref) < REL, name
    ref = [rtb_measure(robot, ets.jacob0(q[k]), q[k], "asada") for k in range(12)]
    assert rel(got[:12, ms.MEASURES.index("asada")], ref) < REL


def test_robotics_toolbox_own_panda_at_its_ready_pose():
    """robotics-toolbox's own Panda at qr: our measures of its Jacobian give invcondition 0.112221 and
    minsingular 0.209013 (the values the issue quotes), as its manipulability does."""
    robot = rtb.models.Panda()
    got = ms.kinematic_measures(robot.jacob0(robot.qr), np.ones(7))
    assert got[1] == pytest.approx(0.112221, abs=5e-7)
    assert got[2] == pytest.approx(0.209013, abs=5e-7)
    assert got[1] == pytest.approx(robot.manipulability(robot.qr, method="invcondition"), rel=REL)


def test_ur5_against_both_libraries():
    """UR5 (square J): 200 random configurations against pycapacity's ellipsoids and robotics-toolbox's
    manipulability (its own parse of example-robot-data's URDF and its Jacobian at tool0)."""
    ur5 = load_robot_by_name_or_path("ur5")
    q, J, M, g = states(ur5.model, ur5.ee_frame, 200, 7)
    tau = ur5.model.effortLimit
    got = ms.measures(J, M, g, M, g, tau)
    ref = np.array([[np.prod(e.radii), e.radii.min() / e.radii.max(), e.radii.min()]
                    for e in (pycapacity.velocity_ellipsoid(Jk, np.ones(6)) for Jk in J)])
    assert rel(got[:, :3], ref) < REL
    acc = [np.prod(pycapacity.acceleration_ellipsoid(J[k], M[k], tau).radii) for k in range(len(J))]
    assert rel(got[:, ms.MEASURES.index("dynamic")], acc) < REL
    force = [ms.ball_volume(6) * np.prod(pycapacity.force_ellipsoid(Jk, tau).radii) for Jk in J]
    assert rel(got[:, ms.MEASURES.index("force_volume")], force) < REL
    import xacrodoc.packages
    from roboticstoolbox.models.URDF.URDFRobot import URDF_file

    xacrodoc.packages.update_package_cache({"example-robot-data": str(ur5.source).split("/robots/")[0]})
    links, name, *_ = URDF_file(str(ur5.source))
    robot = rtb.Robot(links, name=name)
    ets = robot.ets(end="tool0")
    yosh = [rtb_measure(robot, ets.jacob0(q[k]), q[k], "yoshikawa") for k in range(len(q))]
    assert rel(got[:, 0], yosh) < REL


def test_inscribed_radius_without_shift_is_the_shortest_semi_axis_and_zero_outside():
    """A ball about the centre reaches the shortest semi-axis; a point outside the ellipsoid gets 0; a point
    on an axis at distance h from the centre along the shortest axis gets s_min - h."""
    s = np.array([[0.5, 1.0, 2.0], [0.5, 1.0, 2.0], [0.5, 1.0, 2.0]])
    z = np.array([[0.0, 0.0, 0.0], [0.0, 3.0, 0.0], [0.2, 0.0, 0.0]])
    assert ms.inscribed_radius(s, z) == pytest.approx([0.5, 0.0, 0.3], abs=1e-12)


@pytest.mark.parametrize("z0", [0.0, 1e-15, 1e-13, 1e-12, 1e-9, 1e-6, 0.1, 0.5])
def test_inscribed_radius_near_the_shortest_axis_plane(z0):
    """An ellipse of semi-axes 1 and 2 and a point (z0, 1), z0 from zero through round-off to 0.5: the radius
    equals the distance to the ellipse found by scanning its boundary (200001 angles, then a bounded scalar
    minimisation), to 1e-12; a root a few ulps below the pole (z0 tiny) must not make it larger."""
    from scipy.optimize import minimize_scalar

    s, z = np.array([1.0, 2.0]), np.array([z0, 1.0])

    def gap(angle: float) -> float:
        return float(np.hypot(s[0] * np.cos(angle) - z[0], s[1] * np.sin(angle) - z[1]))

    angles = np.linspace(0.0, 2 * np.pi, 200001)
    i = int(np.argmin(np.hypot(s[0] * np.cos(angles) - z[0], s[1] * np.sin(angles) - z[1])))
    best = minimize_scalar(gap, bounds=(angles[max(i - 2, 0)], angles[min(i + 2, len(angles) - 1)]),
                           method="bounded", options={"xatol": 1e-14}).fun
    assert ms.inscribed_radius(s[None], z[None])[0] == pytest.approx(best, abs=1e-12)


def test_singular_jacobian_missing_limits_and_a_bad_inertia():
    """A zero row (a direction the tool cannot move in): Yoshikawa, the inverse condition number, the minimum
    singular value and Asada's are 0 and the force ellipsoid is unbounded; an infinite effort limit leaves the
    measures that use the limits NaN and the others as they were; an inertia that is not positive definite
    leaves its inertial measures NaN."""
    rng = np.random.default_rng(4)
    J = rng.standard_normal((2, 6, 7))
    J[0, 2] = 0.0
    A = rng.standard_normal((2, 7, 7))
    M = A @ np.swapaxes(A, 1, 2) + np.eye(7)
    g, tau = rng.standard_normal((2, 7)), np.full(7, 80.0)
    got = ms.measures(J, M, g, M, g, tau)
    at = {name: got[0, i] for i, name in enumerate(ms.MEASURES)}
    assert at["yoshikawa"] == at["inv_condition"] == at["min_singular"] == at["asada"] == 0.0
    assert at["force_volume"] == np.inf and at["dynamic"] == 0.0
    assert np.all(np.isfinite(got[1]) & (got[1] > 0))
    unlimited = ms.measures(J, M, g, M, g, np.where(np.arange(7) == 3, np.inf, tau))[1]
    uses_limits = [ms.MEASURES.index(n) for n in ("force_volume", "dynamic", "dynamic_gravity",
                                                  "dynamic_fused", "dynamic_gravity_fused")]
    assert np.all(np.isnan(unlimited[uses_limits]))
    others = np.setdiff1d(np.arange(len(ms.MEASURES)), uses_limits)
    assert unlimited[others] == pytest.approx(got[1, others], rel=1e-14)
    bad = ms.measures(J[1], M[1], g[1], -np.eye(7), g[1], tau)
    assert np.all(np.isnan(bad[7:])) and np.all(np.isfinite(bad[:7]))


@pytest.mark.parametrize("route", ["compiled", "looped"])
@pytest.mark.parametrize("name", ["panda", "planar_3r", "ur5"])
def test_state_dynamics_equal_crba_and_gravity_of_the_fused_model(name, route, monkeypatch):
    """M and g with the object fused equal Pinocchio's crba and computeGeneralizedGravity of a model with the
    payload written into its last body, to 1e-12 relative, and the arm-alone ones those of the bare model: by
    both routes, the compiled chain pass (mag.physics.chain_inertia) and the loop of crba with J_p^T Phi J_p
    added and batched RNEA at rest (what a model with other joints takes)."""
    from mag.inputs.candidates import default_candidates
    from mag.inputs.robot import set_payload
    from mag.physics import chain_inertia
    from mag.physics.dynamics import batched_rnea

    if route == "looped":
        monkeypatch.setattr(chain_inertia.ChainModel, "of", classmethod(lambda cls, model: None))

    robot = load_robot_by_name_or_path(name)
    obj = mag.load_object("box" if name == "panda" else "rectangle")
    grasps = default_candidates(obj, name == "panda")[:3]
    np.random.seed(11)
    q = np.array([pin.randomConfiguration(robot.model) for _ in range(12)])
    owner = np.repeat(np.arange(3), 4)
    gravity = np.array([0.0, 0.0, -9.81]) if name == "panda" else np.zeros(3)
    dyn = ms.state_dynamics(robot, batched_rnea(robot, gravity), 0.7 * obj.mass, 0.7 * obj.inertia, grasps, owner, q)
    model = pin.Model(robot.model)
    model.gravity.linear = gravity
    fused = dataclasses.replace(robot, model=model, data=model.createData())
    for k in range(len(q)):
        for M, g, mass in ((dyn.M, dyn.g, 0.0), (dyn.M_fused, dyn.g_fused, 0.7 * obj.mass)):
            c = grasps[owner[k]]
            set_payload(fused, mass, -c.R_g.T @ c.r_p, c.R_g.T @ (0.7 * obj.inertia) @ c.R_g)
            ref = pin.crba(model, fused.data, q[k])
            ref = np.triu(ref) + np.triu(ref, 1).T
            assert np.abs(M[k] - ref).max() <= 1e-12 * np.abs(ref).max()
            ref_g = pin.computeGeneralizedGravity(model, fused.data, q[k])
            assert np.abs(g[k] - ref_g).max() <= 1e-12 * max(np.abs(ref_g).max(), 1.0)
    assert not np.allclose(dyn.M, dyn.M_fused)


def test_planar_3r_hand_values(arm, paper_measured):
    """On the paper's 3R (l1 = l2 = 1.04 m) along the rectangle's path: yoshikawa = |det J| = l1 l2 |sin q2|
    by hand, and it is the paper's D per sample (det G = 1); the time averages are the trapezoid rule's."""
    ev = paper_measured["rectangle"]
    i = int(ev.ranking_indices()[0])
    q = ev.joint_series(i).q[0]
    yosh = ev.sample_measures(i)[:, ms.MEASURES.index("yoshikawa")]
    assert yosh == pytest.approx(1.04 * 1.04 * np.abs(np.sin(q[:, 1])), rel=1e-10)
    assert yosh == pytest.approx(ev.Dm[i], rel=1e-12)
    t = ev.t
    mean = np.sum(0.5 * (yosh[1:] + yosh[:-1]) * np.diff(t)) / (t[-1] - t[0])
    assert ev.measure("yoshikawa")[i] == pytest.approx(mean, rel=1e-12)
    assert ev.measure("yoshikawa_min")[i] == pytest.approx(yosh.min(), rel=1e-15)


def test_fused_object_changes_only_the_inertial_measures(paper_measured):
    """With the object fused the inertial measures differ from the arm alone's; the kinematic ones are one value."""
    ev = paper_measured["rectangle"]
    i = int(ev.ranking_indices()[0])
    m = ev.sample_measures(i)
    assert not np.allclose(m[:, ms.MEASURES.index("asada")], m[:, ms.MEASURES.index("asada_fused")])
    assert np.all(np.isfinite(m))


def test_outputs_and_ranking_by_a_measure(paper_measured, tmp_path):
    """The CSV, the DataFrame row, the Grasp record and the trace carry the measures; ranking(by=...) orders
    by a measure's column, highest first; an unknown measure is a UsageError."""
    ev = paper_measured["rectangle"]
    path = tmp_path / "out.csv"
    ev.to_csv(path)
    header = path.read_text().splitlines()[0].split(",")
    assert header[-len(ms.MEASURE_COLUMNS):] == list(ms.MEASURE_COLUMNS)
    ranked = ev.ranking(by="asada_fused_min")
    values = [g.measures["asada_fused_min"] for g in ranked]
    assert values == sorted(values, reverse=True) and len(ranked) == int(ev.feasible.sum())
    assert ev.row(ranked[0].index)["asada_fused_min"] == values[0]
    assert set(ms.MEASURES) <= set(ev.trace_columns())
    with pytest.raises(UsageError):
        ev.ranking_indices(by="volume")


def test_ranking_by_a_measure_not_computed_is_refused(arm, paper_task, objects):
    """Without measures=True the measures are NaN: ranking by one is a UsageError saying so (it returned the rows in
    enumeration order), as ranking by start_distance without a q_start is."""
    ev = mag.evaluate(arm, objects["rectangle"], paper_task)
    with pytest.raises(UsageError, match=r"by: no yoshikawa values: expected mag.evaluate\(..., measures=True\)"):
        ev.ranking(by="yoshikawa")


def test_ranking_by_a_measure_undefined_for_the_arm_keeps_its_rows(tmp_path, paper_task, objects):
    """A joint without an effort limit leaves the effort measures NaN (computed, not defined): ranking by one keeps
    the feasible rows (it said 'expected measures=True', which they were)."""
    urdf = (ROOT / "robots" / "planar_3r.urdf").read_text()
    first = urdf.index('effort="')
    end = urdf.index('"', first + len('effort="'))
    (tmp_path / "arm.urdf").write_text(urdf[:first] + 'effort="0' + urdf[end:])
    (tmp_path / "arm.yaml").write_text((ROOT / "robots" / "planar_3r.yaml").read_text())
    ev = mag.evaluate(tmp_path / "arm.urdf", objects["rectangle"], paper_task, measures=True)
    assert ev.measures_computed and np.isnan(ev.measure("dynamic")[ev.feasible]).all()
    assert len(ev.ranking(by="dynamic")) == int(ev.feasible.sum())


def test_cli_rank_by_a_measure(task11):
    """mag evaluate --rank-by dynamic-fused prints the ranking with the measure's column; a bad name exits 2."""
    result = run_cli("evaluate", "--robot", "robots/planar_3r.urdf", "--object", "rectangle", "--task", task11,
                     "--rank-by", "dynamic-fused", "--top", "3")
    assert result.exit_code == 0, result.output
    assert "dynamic_fused" in result.output
    bad = run_cli("evaluate", "--robot", "robots/planar_3r.urdf", "--object", "rectangle", "--task", task11,
                  "--rank-by", "volume")
    assert bad.exit_code != 0 and "expected mag, start-distance or a measure" in bad.output


def test_cli_measures_option_fills_the_columns_and_keeps_the_mag_ranking(task11, tmp_path):
    """--measures puts the measures' columns in --out (finite on feasible rows) with the ranking still by MAG;
    without it they are NaN; with --scene it is refused (the scene's arms are scored without them)."""
    import csv

    rows = {}
    for flag in ("--measures", None):
        out = tmp_path / f"{flag}.csv"
        result = run_cli("evaluate", "--robot", "robots/planar_3r.urdf", "--object", "rectangle", "--task", task11,
                         "--out", str(out), *([flag] if flag else []))
        assert result.exit_code == 0, result.output
        rows[flag] = [r for r in csv.DictReader(out.open()) if r["feasible"] == "true"]
    assert rows["--measures"] and all(np.isfinite(float(r["asada_fused_mean"])) for r in rows["--measures"])
    assert all(r["asada_fused_mean"] in ("", "nan") for r in rows[None])  # not computed
    assert [r["MAG"] for r in rows["--measures"]] == [r["MAG"] for r in rows[None]]
    refused = run_cli("evaluate", "--scene", "scenes/two_3r_bar.yaml", "--measures")
    assert refused.exit_code == 2 and "--measures" in refused.output


def test_the_memory_budget_counts_every_measure():
    """mag.budget's per pair-sample count of the measures is the number of measures."""
    from mag import budget

    assert budget.MEASURES == len(ms.MEASURES)
