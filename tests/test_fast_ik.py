"""Analytic IK through EAIK, ik: auto, lockstep numerical IK, held redundancy joints, bases anywhere, --jobs."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROOT, run_cli

import mag
from mag.inputs.candidates import surface_candidates
from mag.inputs.objects import box_inertia
from mag.inputs.robot import IKKind, RobotOptions, load_robot_by_name_or_path
from mag.physics.ik import EAIKSolver, NumericalIK, chain_of, choose_ik, solver_for
from mag.physics.ik.eaik_ik import angles_to_q


@pytest.mark.parametrize("name", ["ur3", "ur5", "ur10", "z1", "kinova", "panda"])
def test_eaik_solutions_match_pinocchio_fk(name):
    """Every exact EAIK solution at a pose reached by a random configuration puts the tool frame on that
    pose by Pinocchio's forward kinematics (to 1e-10), and the configuration itself is among them."""
    robot = load_robot_by_name_or_path(name)
    chain, why = chain_of(robot)
    assert chain is not None, why
    model, data, fid = robot.model, robot.model.createData(), robot.ee_frame_id
    rng = np.random.default_rng(7)
    for _ in range(5):
        angles = rng.uniform(-2.5, 2.5, chain.n) * 0.6
        if chain.locked is not None:
            angles[chain.locked] = 0.4
        q = angles_to_q(chain, angles[None])[0]
        pin.framesForwardKinematics(model, data, q)
        target = data.oMf[fid].copy()
        sol = chain.solver(0.4 if chain.locked is not None else 0.0).calculate_IK(target.homogeneous)
        exact = np.asarray(sol.Q)[~np.asarray(sol.is_LS, dtype=bool)]
        assert len(exact) >= 2
        for a in exact:
            pin.framesForwardKinematics(model, data, angles_to_q(chain, a[None])[0])
            assert np.linalg.norm(pin.log6(data.oMf[fid].actInv(target)).vector) < 1e-10
        gap = np.abs(np.angle(np.exp(1j * (exact - angles)))).max(axis=1)
        assert gap.min() < 1e-8


@pytest.mark.parametrize(("name", "kind", "words"), [
    ("robots/planar_3r.urdf", IKKind.ANALYTIC_3R, "planar 3R chain"),
    ("ur5", IKKind.EAIK, "6R chain"),
    ("kinova", IKKind.EAIK, "6R chain"),
    ("panda", IKKind.EAIK, "panda_joint7 as redundancy parameter"),
    ("xarm7", IKKind.NUMERICAL, "leaves no exact EAIK decomposition"),
])
def test_auto_picks_the_first_solver_that_applies(name, kind, words):
    """ik: auto picks analytic 3R, then EAIK (6R, or 7R with the exact joint locked), then numerical, and says why."""
    robot = load_robot_by_name_or_path(name, RobotOptions(ik=IKKind.AUTO))
    choice = choose_ik(robot)
    assert choice.kind is kind and words in choice.why


def test_ik_eaik_on_an_arm_it_does_not_fit_is_an_error():
    """Asking for EAIK on xarm7 names why it does not apply."""
    robot = load_robot_by_name_or_path("xarm7", RobotOptions(ik=IKKind.EAIK))
    with pytest.raises(mag.MagError, match="EAIK does not apply: locking any one joint"):
        solver_for(robot)


def test_inspect_says_which_ik_applies():
    """`mag inspect` reports the IK solver and the reason."""
    result = run_cli("inspect", "ur5")
    assert result.exit_code == 0
    assert "IK: eaik (sidecar ik: auto): EAIK: 6R chain" in result.output


def test_ur5_eaik_agrees_with_numerical_ik(box, spatial_task):
    """On the UR5 the analytic and the numerical solver find the same 8 branches and the same scores (1e-9)."""
    robot = load_robot_by_name_or_path("ur5")
    cands = surface_candidates(box)[:4]
    analytic = mag.evaluate(robot, box, spatial_task, candidates=cands, ik=solver_for(robot))
    numerical = mag.evaluate(robot, box, spatial_task, candidates=cands, ik=NumericalIK())
    assert isinstance(solver_for(robot), EAIKSolver)
    assert len(analytic) == len(numerical) == 32
    np.testing.assert_array_equal(analytic.branches, numerical.branches)
    np.testing.assert_array_equal(analytic.feasible, numerical.feasible)
    f = analytic.feasible
    np.testing.assert_allclose(analytic.q[f], numerical.q[f], atol=1e-8)
    for key in ("C", "D", "R", "MAG"):
        np.testing.assert_allclose(getattr(analytic, key)[f], getattr(numerical, key)[f], atol=1e-9)


def test_ur5_box_task_matches_the_previous_numerical_release(box, spatial_task):
    """UR5 on the box task: the same 80 pairs, feasibility and scores (1e-9) as the numerical IK of mag 0.1
    (tests/data/ur5_box_numerical.csv, written by that release), and the lost branches say where and why."""
    import csv

    robot = load_robot_by_name_or_path("ur5")
    size = (0.20, 0.10, 0.08)  # that release's bundled box (now 0.06 m thin, for the Franka hand)
    then = dataclasses.replace(box, size=size, inertia=box_inertia(box.mass, size))
    ev = mag.evaluate(robot, then, spatial_task, collisions=False)  # that release checked no collisions
    with open(ROOT / "tests" / "data" / "ur5_box_numerical.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(ev) == 80
    position: dict[int, int] = {}
    for i, row in enumerate(rows):
        # that release numbered the branches b1..b8 per candidate, in the order they are still listed in
        position[int(row["id"])] = position.get(int(row["id"]), 0) + 1
        assert int(row["id"]) == ev.ids[i] and row["branch"] == f"b{position[int(row['id'])]}"
        assert (row["feasible"] == "true") == bool(ev.feasible[i])
        if ev.feasible[i]:
            for key in ("C", "D", "R", "MAG"):
                assert abs(float(row[key]) - getattr(ev, key)[i]) < 1e-9
        else:
            assert ev.reasons[i].startswith("branch lost at t = 1.52 s (two IK solutions meet")
            assert "elbow_joint" in ev.reasons[i]


@pytest.mark.parametrize("case", ["panda", "xarm7"])
def test_redundant_arm_is_at_rest_when_its_task_is(box, spatial_task, case):
    """The quintic task starts and ends at rest: so do the Panda (EAIK) and xarm7 (numerical) joints, and P = 0."""
    robot = load_robot_by_name_or_path(case)
    cands = surface_candidates(box)[5:8]
    ev = mag.evaluate(robot, box, spatial_task, candidates=cands)
    f = ev.feasible
    assert f.sum() >= 2
    assert np.abs(ev.qd[f][:, [0, -1]]).max() < 1e-12
    assert np.abs(ev.P[f][:, [0, -1]]).max() < 1e-9
    assert np.abs(ev.qd[f][:, len(ev.t) // 2]).max() > 1e-3  # it does move in between


def _turn_task(task: mag.Task, M: pin.SE3) -> mag.Task:
    """The task moved rigidly by M (poses and gravity)."""
    R, p = M.rotation, M.translation
    return dataclasses.replace(task, p0=R @ task.p0 + p, p1=R @ task.p1 + p, R0=R @ task.R0, R1=R @ task.R1,
                               gravity=R @ task.gravity)


@pytest.mark.parametrize(("name", "rpy", "xyz"), [
    ("robots/planar_3r.urdf", (0.0, 0.0, np.pi / 2), (0.4, -0.2, 0.0)),   # turned in its plane
    ("ur5", (0.3, -0.4, 1.2), (0.2, 0.1, 0.5)),
    ("panda", (np.pi, 0.0, 0.5), (0.0, 0.0, 1.2)),
])
def test_turned_base_equals_the_task_turned_with_it(name, rpy, xyz, box, spatial_task, paper_task, objects):
    """An arm whose base is placed by M, carrying the task moved by M (poses and gravity), scores as the
    arm at the origin carrying the original task, for every IK path (analytic 3R, EAIK 6R and 7R)."""
    planar = name.endswith("planar_3r.urdf")
    task, obj = (paper_task, objects["rectangle"]) if planar else (spatial_task, box)
    cands = None if planar else surface_candidates(box)[4:7]
    M = pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.array(xyz))
    here = mag.evaluate(load_robot_by_name_or_path(name), obj, task, candidates=cands)
    there = mag.evaluate(load_robot_by_name_or_path(name, RobotOptions(base=(*xyz, *rpy))), obj,
                         _turn_task(task, M), candidates=cands)
    np.testing.assert_array_equal(here.feasible, there.feasible)
    f = here.feasible
    assert f.sum() >= 2
    np.testing.assert_allclose(here.q[f], there.q[f], atol=1e-9)
    for key in ("C", "D", "R", "MAG", "max_tau_ratio", "max_qd_ratio"):  # peaks refined in the base frame too
        np.testing.assert_allclose(getattr(here, key)[f], getattr(there, key)[f], atol=1e-9)


def test_planar_arm_hung_from_a_ceiling(paper_task, objects):
    """A 3R arm hung upside down at (0, 2.5) m (base rolled by pi), gripping the bar with a flipped grasp
    orientation, equals the upright arm at the origin carrying the mirrored problem: path at y = 1.5 m,
    orientation -10 deg, gravity +9.81 m/s^2 along y, grasp points (rx, -ry)."""
    bar = objects["bar"]
    flip = pin.rpy.rpyToMatrix(np.pi, 0.0, 0.0)
    grid = mag.grid_candidates(bar)
    hung = [dataclasses.replace(c, R_g=flip) for c in grid]
    mirrored = [dataclasses.replace(c, r_p=np.array([c.r_p[0], -c.r_p[1], 0.0])) for c in grid]
    ceiling = load_robot_by_name_or_path("robots/planar_3r.urdf", RobotOptions(base=(0.0, 2.5, 0.0, np.pi, 0.0,
                                                                                       0.0)))
    upright = load_robot_by_name_or_path("robots/planar_3r.urdf")
    Rm = pin.rpy.rpyToMatrix(0.0, 0.0, -np.deg2rad(10.0))
    task_m = dataclasses.replace(paper_task, p0=np.array([0.0, 1.5, 0.0]), p1=np.array([1.5, 1.5, 0.0]), R0=Rm,
                                 R1=Rm, gravity=np.array([0.0, 9.81, 0.0]))
    a = mag.evaluate(ceiling, bar, paper_task, candidates=hung)
    b = mag.evaluate(upright, bar, task_m, candidates=mirrored)
    np.testing.assert_array_equal(a.feasible, b.feasible)
    assert a.feasible.sum() > 100
    for key in ("C", "D", "R", "MAG"):
        np.testing.assert_allclose(getattr(a, key)[a.feasible], getattr(b, key)[b.feasible], atol=1e-9)
    with pytest.raises(mag.MagError, match="needs the grasp orientation flipped"):
        mag.evaluate(ceiling, bar, paper_task, candidates=grid)


def test_turned_base_with_numerical_ik(box, spatial_task):
    """The numerical solver too: a UR5 placed anywhere equals the task moved the other way."""
    rpy, xyz = (0.5, 0.2, -0.7), (0.1, -0.3, 0.4)
    M = pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.array(xyz))
    cands = surface_candidates(box)[4:6]
    opts = RobotOptions(ik=IKKind.NUMERICAL)
    here = mag.evaluate(load_robot_by_name_or_path("ur5", opts), box, spatial_task, candidates=cands)
    there = mag.evaluate(load_robot_by_name_or_path("ur5", dataclasses.replace(opts, base=(*xyz, *rpy))),
                         box, _turn_task(spatial_task, M), candidates=cands)
    f = here.feasible
    np.testing.assert_array_equal(f, there.feasible)
    np.testing.assert_allclose(here.MAG[f], there.MAG[f], atol=1e-9)


def test_planar_arm_tilted_out_of_its_plane_is_refused(paper_task, objects):
    """A planar 3R base tilted about x (not a flip) would leave the task plane: a clear error, not wrong numbers."""
    robot = load_robot_by_name_or_path("robots/planar_3r.urdf", RobotOptions(base=(0.0, 0.0, 0.0, 0.4, 0.0, 0.0)))
    with pytest.raises(mag.MagError, match="out of the world x-y plane"):
        mag.evaluate(robot, objects["bar"], paper_task)


def test_scene_with_a_turned_planar_arm(tmp_path):
    """A scene whose 3R arm is turned by 90 deg in its plane evaluates (it was refused before)."""
    scene = (ROOT / "scenes" / "one_3r_bar.yaml").read_text()
    scene = scene.replace("../", str(ROOT) + "/").replace("xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]",
                                                         "xyz: [1.8, 0.2, 0.0], rpy: [0.0, 0.0, 1.5707963267948966]")
    path = tmp_path / "turned.yaml"
    path.write_text(scene)
    result = run_cli("evaluate", "--scene", str(path), "--top", "1")
    assert result.exit_code == 0, result.output
    assert "feasible" in result.output


def test_jobs_give_byte_identical_outputs(tmp_path, box, spatial_task):
    """--jobs 1 and --jobs 2 write the same results and trace CSVs, byte for byte (UR5, 40 candidates)."""
    robot = load_robot_by_name_or_path("ur5")
    cands = surface_candidates(box, 0.05)[:40]
    one = mag.evaluate(robot, box, spatial_task, candidates=cands, jobs=1)
    two = mag.evaluate(robot, box, spatial_task, candidates=cands, jobs=2)
    for ev, tag in ((one, "1"), (two, "2")):
        ev.to_csv(tmp_path / f"r{tag}.csv")
        ev.trace_to_csv(tmp_path / f"t{tag}.csv")
    assert (tmp_path / "r1.csv").read_bytes() == (tmp_path / "r2.csv").read_bytes()
    assert (tmp_path / "t1.csv").read_bytes() == (tmp_path / "t2.csv").read_bytes()


def test_cli_jobs_identical_on_the_paper_case(tmp_path):
    """`mag evaluate --jobs 2` and `--jobs 1` write identical CSVs on the paper rectangle."""
    outs = []
    for jobs in ("1", "2"):
        out = tmp_path / f"r{jobs}.csv"
        result = run_cli("evaluate", "--object", str(ROOT / "objects" / "rectangle.yaml"), "--jobs", jobs,
                         "--out", str(out), "--quiet")
        assert result.exit_code == 0, result.output
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]


def test_bad_jobs_is_a_usage_error(box, spatial_task):
    """jobs must be a positive integer."""
    with pytest.raises(mag.MagError, match="expected a positive number of processes"):
        mag.evaluate("ur5", box, spatial_task, candidates=surface_candidates(box)[:1], jobs=0)


def test_saturation_flags_do_not_depend_on_the_sampling(box, spatial_task):
    """With the Panda's velocity limits set between the K = 51 sampled peak and the true peak of one pair,
    the saturation flags at K = 51 equal those at K = 401 (peaks are refined between samples), although the
    51 samples alone miss that pair's saturation."""
    cands = surface_candidates(box)
    coarse, fine = (dataclasses.replace(spatial_task, samples=k) for k in (51, 401))
    robot = load_robot_by_name_or_path("panda")
    ev51 = mag.evaluate(robot, box, coarse, candidates=cands)
    ev401 = mag.evaluate(robot, box, fine, candidates=cands)
    f = ev51.feasible & ev401.feasible
    sampled = np.array([np.abs(ev51.qd[i]).max(axis=0) / robot.model.velocityLimit if f[i] else np.zeros(7)
                        for i in range(len(f))]).max(axis=1)
    true_peak = ev401.max_qd_ratio
    np.testing.assert_allclose(ev51.max_qd_ratio[f], true_peak[f], rtol=1e-3)  # refined at K = 51 too
    gap = np.where(f, true_peak - sampled, -np.inf)
    p = int(np.argmax(gap))
    assert gap[p] > 1e-3 * true_peak[p]
    scale = 0.5 * (sampled[p] + true_peak[p])  # limits x scale: saturated, but not at the 51 samples
    slow = load_robot_by_name_or_path("panda")
    slow.model.velocityLimit = slow.model.velocityLimit * scale
    a = mag.evaluate(slow, box, coarse, candidates=cands)
    b = mag.evaluate(slow, box, fine, candidates=cands)
    np.testing.assert_array_equal(a.saturated, b.saturated)
    assert a.saturated[p]
    assert np.nanmax(np.abs(a.qd[p]) / slow.model.velocityLimit) < 1.0  # the samples alone would miss it


def test_scene_jobs_identical():
    """A two-arm scene scores the same tuples, bit for bit, on one process and on two."""
    scene = mag.load_scene(ROOT / "scenes" / "two_3r_bar.yaml")
    one = mag.evaluate_scene(scene, max_tuples=50, jobs=1)
    two = mag.evaluate_scene(scene, max_tuples=50, jobs=2)
    np.testing.assert_array_equal(one.ids, two.ids)
    for key in ("C", "D", "R", "MAG"):
        np.testing.assert_array_equal(getattr(one, key), getattr(two, key))


def test_four_threads_share_one_robot(box, spatial_task):
    """Four threads evaluating with one Robot get the serial result bit for bit (no shared model is mutated)."""
    from concurrent.futures import ThreadPoolExecutor

    robot = load_robot_by_name_or_path("ur5")
    cands = surface_candidates(box)[:6]
    inertia_before = robot.model.inertias[robot.payload_joint].copy()
    gravity_before = robot.model.gravity.linear.copy()
    serial = mag.evaluate(robot, box, spatial_task, candidates=cands)
    with ThreadPoolExecutor(max_workers=4) as pool:
        results = list(pool.map(lambda _: mag.evaluate(robot, box, spatial_task, candidates=cands), range(4)))
    for ev in results:
        for key in ("C", "D", "R", "MAG", "tau", "q"):
            np.testing.assert_array_equal(getattr(ev, key), getattr(serial, key))
    assert robot.model.inertias[robot.payload_joint] == inertia_before
    np.testing.assert_array_equal(robot.model.gravity.linear, gravity_before)


def test_a_jump_between_samples_makes_the_branch_infeasible(arm, paper_task):
    """The 3R's wrist crossing its base between two samples turns joint 1 by pi in no time: the samples alone
    look smooth, the Hermite check of q against its rates flags the jump (a grasp beside it stays feasible)."""
    L3 = 0.92
    task = dataclasses.replace(paper_task, p0=np.array([L3 - 0.5, 0.0, 0.0]), p1=np.array([L3 + 0.5, 0.0, 0.0]),
                               R0=np.eye(3), R1=np.eye(3), samples=100)  # the crossing at T/2 is no sample
    cands = [mag.Candidate(id=1, r_p=np.zeros(3)), mag.Candidate(id=2, r_p=np.array([0.0, 0.3, 0.0]))]
    ev = mag.evaluate(arm, "bar", task, candidates=cands)
    crossing = ev.ids == 1
    assert not ev.feasible[crossing].any()
    assert all("jumps by 3.14 rad" in r and "a singularity between samples" in r for r in ev.reasons[crossing])
    assert ev.feasible[~crossing].all()


def _centring_cost(model: pin.Model, q: np.ndarray) -> float:
    """The documented joint-centring cost sum(((q - q_mid) / half_range)^2) (bounded joints)."""
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    return float(np.sum(((q - 0.5 * (lo + hi)) / (0.5 * (hi - lo))) ** 2))


def _onto_pose(robot: mag.Robot, q: np.ndarray, held: int, target: pin.SE3) -> np.ndarray:
    """q with joint ``held`` fixed and the others moved onto ``target`` by Gauss-Newton (Pinocchio only)."""
    model, data, fid = robot.model, robot.model.createData(), robot.ee_frame_id
    free = [j for j in range(model.nv) if j != held]
    q = q.copy()
    for _ in range(60):
        pin.framesForwardKinematics(model, data, q)
        err = pin.log6(data.oMf[fid].actInv(target)).vector
        if np.abs(err).max() < 1e-13:
            return q
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL)
        q[free] += np.linalg.lstsq(J[:, free], err, rcond=None)[0]
    raise AssertionError("no convergence onto the pose")


def test_a_walk_reaches_a_minimum_on_a_joint_limit(box, spatial_task):
    """A walk along a Panda self-motion towards a minimum that sits on a joint limit stops there: from seeds
    moved off a start posture on a limit along its own self-motion (an independent Pinocchio trace, the held
    joint moved by 0.02-0.1 rad), every walk converges, back onto that limit, to the same posture (the walk
    once halved its steps towards the limit until it ran out of iterations, and the branch was lost)."""
    robot = mag.load_robot("panda")
    solver = solver_for(robot)
    held = solver.chain.locked
    model, data = robot.model, robot.model.createData()
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    ev = mag.evaluate(robot, box, spatial_task)
    margin = np.array([np.min(np.minimum(q[0] - lo, hi - q[0])) for q in ev.q[ev.feasible]])
    on_limit = ev.q[ev.feasible][margin < 1e-6][:, 0]
    assert len(on_limit) >= 3
    seeds, poses, expected = [], [], []
    for q0 in on_limit:
        pin.framesForwardKinematics(model, data, q0)
        target = data.oMf[robot.ee_frame_id].copy()
        for dv in (-0.1, -0.05, -0.02, 0.02, 0.05, 0.1):
            q = q0.copy()
            for _ in range(int(round(abs(dv) / 0.01))):  # continuation along the curve, 0.01 rad at a time
                q[held] += np.copysign(0.01, dv)
                q = _onto_pose(robot, q, held, target)
                if not np.all((q > lo) & (q < hi)):
                    break
            if np.all((q > lo) & (q < hi)) and _centring_cost(model, q) > _centring_cost(model, q0):
                seeds.append(q)
                poses.append(target.homogeneous)
                expected.append(q0)
    assert len(seeds) >= 3
    found, a = solver._descend(robot, np.array(poses), np.array(seeds))
    assert found.all()
    np.testing.assert_allclose(a, np.array(expected), atol=1e-4)


def test_redundant_starts_are_minima_along_their_self_motion(box, spatial_task):
    """Every feasible Panda start posture on the box task is a local minimum of the joint-centring cost
    along its own self-motion: moving the held joint by +-1e-3 rad and solving the other six onto the same
    pose (an independent Pinocchio trace) never lowers the cost inside the limits; and no two branches of
    a candidate are one posture."""
    robot = mag.load_robot("panda")
    held = solver_for(robot).chain.locked
    model, data = robot.model, robot.model.createData()
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    ev = mag.evaluate(robot, box, spatial_task)
    assert ev.feasible.sum() >= 15
    for i in np.flatnonzero(ev.feasible):
        q0 = ev.q[i, 0]
        pin.framesForwardKinematics(model, data, q0)
        target = data.oMf[robot.ee_frame_id].copy()
        c0 = _centring_cost(model, q0)
        for dv in (-1e-3, 1e-3):
            q = q0.copy()
            q[held] += dv
            q = _onto_pose(robot, q, held, target)
            if np.all((q >= lo) & (q <= hi)):
                assert _centring_cost(model, q) >= c0 - 1e-10, (ev.ids[i], ev.branches[i], dv)
    for cid in np.unique(ev.ids):
        starts = ev.q[(ev.ids == cid) & ev.feasible, 0]
        for a in range(len(starts)):
            for b in range(a):
                assert np.abs(starts[a] - starts[b]).max() > 1e-3
