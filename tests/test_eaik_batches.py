"""EAIK in batches: a 7R arm's end redundancy joint moved into the target pose, block-checked tracking,
and the batched RNEA of the torque stage, each against the direct computation."""

from __future__ import annotations

import dataclasses
import platform

import numpy as np
import pinocchio as pin
import pytest

import mag
from mag.allocator import release_free_memory
from mag.inputs.candidates import surface_candidates
from mag.inputs.robot import load_robot_by_name_or_path, set_payload
from mag.inputs.task import TaskSpace
from mag.physics.dynamics import batched_rnea, payload_torques
from mag.physics.ik import EAIKSolver, NumericalIK, chain_of
from mag.physics.ik.eaik_ik import EAIKChain, _angle_gap, _principal, _solve_batch, angles_to_q, base_frame_poses
from mag.physics.kinematics import ee_trajectories
from mag.physics.peaks import _max_ignoring_nan
from mag.scoring.series import SeriesJob, exact_corrector, mark_path_jumps


def _same_solution_sets(a: np.ndarray, b: np.ndarray, tol: float = 1e-9) -> None:
    """Each (S, n) NaN-padded set of ``a`` holds the same solutions as ``b``'s, in any order."""
    solved = 0
    for x, y in zip(a, b, strict=True):
        x, y = x[np.isfinite(x[:, 0])], y[np.isfinite(y[:, 0])]
        assert len(x) == len(y)
        if len(x):
            gap = np.abs(np.angle(np.exp(1j * (x[:, None, :] - y[None, :, :])))).max(axis=2)
            assert gap.min(axis=1).max() < tol
            solved += 1
    assert solved >= len(a) // 3


def _random_poses(robot: mag.Robot, chain: EAIKChain, rng: np.random.Generator, count: int) -> np.ndarray:
    """(count, 4, 4) base-frame tool poses of random configurations."""
    model, data = robot.model, robot.model.createData()
    out = []
    for _ in range(count):
        q = angles_to_q(chain, rng.uniform(-1.5, 1.5, (1, chain.n)))[0]
        pin.framesForwardKinematics(model, data, q)
        out.append(robot.base_in_world.actInv(data.oMf[robot.ee_frame_id]).homogeneous)
    return np.array(out)


def test_last_joint_held_by_moving_the_pose_equals_eaik_with_it_fixed():
    """Panda (joint 7 held): one EAIK robot on the moved poses gives the solution sets EAIK's own
    fixed-joint robots give, one per value, and every solution reaches its pose by Pinocchio FK."""
    robot = load_robot_by_name_or_path("panda")
    chain, _ = chain_of(robot)
    assert chain is not None and chain.locked == 6 and chain.end_locked
    solver = EAIKSolver(chain)
    rng = np.random.default_rng(3)
    poses = _random_poses(robot, chain, rng, 12)
    values = rng.uniform(-2.5, 2.5, len(poses))
    moved, far = solver.solve_locked(poses, values)
    direct, far_direct = solver.solve_per_value(poses, values)
    np.testing.assert_array_equal(far, far_direct)
    _same_solution_sets(moved, direct)
    model, data = robot.model, robot.model.createData()
    for T, sols, v in zip(poses, moved, values, strict=True):
        for a in sols[np.isfinite(sols[:, 0])]:
            assert a[6] == v
            pin.framesForwardKinematics(model, data, angles_to_q(chain, a[None])[0])
            reached = robot.base_in_world.actInv(data.oMf[robot.ee_frame_id])
            assert np.linalg.norm(pin.log6(reached.actInv(pin.SE3(T))).vector) < 1e-10


def test_first_joint_held_by_moving_the_pose_equals_eaik_with_it_fixed():
    """A 7R chain made of a base rotation before the UR5's six joints, the first joint held: the moved
    poses give the fixed-joint robots' solution sets."""
    ur5 = load_robot_by_name_or_path("ur5")
    six, _ = chain_of(ur5)
    assert six is not None
    H = np.vstack([[0.0, 0.0, 1.0], six.H])
    P = np.vstack([[0.0, 0.0, 0.0], six.P])
    chain = EAIKChain(H, P, six.R_tool, np.zeros(7, dtype=bool), locked=0, family="")
    assert chain.end_locked and chain.solver(0.3).has_known_decomposition()
    solver = EAIKSolver(chain)
    rng = np.random.default_rng(5)
    poses = []
    for _ in range(10):  # tool poses of the 7R chain by its own solver's forward kinematics
        poses.append(np.asarray(chain.solver(0.0).fwdkin(rng.uniform(-1.5, 1.5, 7).tolist())))
    poses = np.array(poses)
    values = rng.uniform(-np.pi, np.pi, len(poses))
    moved, far = solver.solve_locked(poses, values)
    direct, far_direct = solver.solve_per_value(poses, values)
    np.testing.assert_array_equal(far, far_direct)
    assert not far.all()
    _same_solution_sets(moved, direct)
    fk = chain.solver(0.0)
    for T, sols in zip(poses, moved, strict=True):  # each solution reaches its pose by the 7R chain's own FK
        for a in sols[np.isfinite(sols[:, 0])]:
            np.testing.assert_allclose(np.asarray(fk.fwdkin(a.tolist())), T, atol=1e-10)


@pytest.fixture(scope="module")
def ur5_case(box, spatial_task):
    """UR5 on the box task, 24 candidates: solver, robot, base-frame poses (C, K, 4, 4), times, starts, EE paths."""
    robot = load_robot_by_name_or_path("ur5")
    chain, _ = chain_of(robot)
    solver = EAIKSolver(chain)
    cands = surface_candidates(box, 0.1)[:24]
    ees = ee_trajectories(dataclasses.replace(spatial_task, samples=61).sample(), cands)
    T = base_frame_poses(robot, ees)
    starts = solver.start_solutions(robot, T[:, 0])
    return solver, robot, T, ees.t, starts, ees


def _tracked_sample_by_sample(solver, starts, solve, K, t, names):
    """The tracking rule applied one sample at a time (EAIKSolver._step alone), the reference of the
    block-checked tracker."""
    B = len(starts)
    path = np.full((B, K, starts.shape[1]), np.nan)
    path[:, 0] = starts
    alive = np.ones(B, dtype=bool)
    why = [None] * B
    held = "" if solver.chain.locked is None else f" with {names[solver.chain.locked]} held"
    for k in range(1, K):
        idx = np.flatnonzero(alive)
        if not idx.size:
            break
        sols, far = solve(idx, k, k + 1)
        solver._step(path, alive, why, idx, k, sols[:, 0], far[:, 0], t, list(names), held)
    return path, why


def test_block_checked_tracking_equals_the_sample_by_sample_rule(ur5_case, box, spatial_task):
    """UR5 (EAIK's order, and solutions shuffled at every sample: every block assumption then fails) and Panda
    (7R, solved block by block): the block-checked tracker, in blocks of 10, 1 and 7 samples, gives the paths
    (1e-12) and loss reasons of the rule applied one sample at a time."""
    solver, robot, T, t, starts, ees = ur5_case
    C, K = T.shape[:2]
    owners = [(c, a) for c in range(C) for a in starts[c]]
    cand = np.array([c for c, _ in owners])
    sol, far = _solve_batch(solver.chain.solver(), T.reshape(-1, 4, 4), 6)
    sol, far = sol.reshape(C, K, -1, 6), far.reshape(C, K)
    rng = np.random.default_rng(1)
    shuffled = np.take_along_axis(sol, rng.permuted(np.tile(np.arange(sol.shape[2]), (C, K, 1)), axis=2)[..., None],
                                  axis=2)
    cases = [(solver, robot, np.array([a for _, a in owners]), K, t,
              lambda idx, k0, k1, table=table: (table[cand[idx], k0:k1], far[cand[idx], k0:k1]))
             for table in (sol, shuffled)]
    panda = load_robot_by_name_or_path("panda")
    p_solver = EAIKSolver(chain_of(panda)[0])
    cands = surface_candidates(box, 0.1)[::5][:40]
    ees = ee_trajectories(dataclasses.replace(spatial_task, samples=41).sample(), cands)
    Tp = base_frame_poses(panda, ees)
    p_starts = p_solver.start_solutions(panda, Tp[:, 0])
    p_owners = [(c, a) for c in range(len(cands)) for a in p_starts[c]]
    cases.append((p_solver, panda, np.array([a for _, a in p_owners]), 41, ees.t, p_solver._block_solver(Tp, p_owners)))
    for s, arm, start, KK, tt, solve in cases:
        ref_path, ref_why = _tracked_sample_by_sample(s, start, solve, KK, tt, arm.joint_names)
        assert any(w is not None for w in ref_why) and any(w is None for w in ref_why)
        for block in (10, 1, 7):
            path, why = s.track(start, solve, KK, tt, arm.joint_names, block=block)
            assert [None if w is None else w.text for w in why] == [None if w is None else w.text for w in ref_why]
            np.testing.assert_allclose(path, ref_path, rtol=0, atol=1e-12)


def test_tracking_a_joint_faster_than_half_a_turn_per_sample():
    """A joint accelerating past pi per sample (each step within the 0.2 rad prediction tolerance) is
    followed continuously, as the sample-by-sample rule follows it: no whole-turn jumps in the path."""
    chain = EAIKChain(np.tile([0.0, 0.0, 1.0], (6, 1)), np.zeros((7, 3)), np.eye(3), np.zeros(6, dtype=bool),
                      locked=None, family="")
    solver = EAIKSolver(chain)
    K = 30
    k = np.arange(K)
    true = np.zeros((K, 6))
    true[:, 0] = 0.095 * k**2
    true[:, 1] = 0.05 * k
    sols = np.angle(np.exp(1j * true))[None, :, None, :]
    far = np.zeros((1, K), dtype=bool)
    t = np.linspace(0.0, 1.0, K)

    def solve(idx, k0, k1):
        return sols[idx, k0:k1], far[idx, k0:k1]

    path, why = solver.track(true[:1], solve, K, t, block=K)
    assert why == [None]
    np.testing.assert_allclose(path[0], true, rtol=0, atol=1e-9)


def test_block_checked_tracking_is_continuous_and_exact(ur5_case):
    """Every tracked sample is an exact solution of its pose (a whole number of turns away) and no joint
    steps by more than the jump tolerance between samples."""
    solver, robot, T, t, starts, ees = ur5_case
    paths = solver.branches_many(robot, ees, TaskSpace.SPATIAL)
    model, data = robot.model, robot.model.createData()
    checked = 0
    for c, per in enumerate(paths):
        for b in per:
            if b.q is None:
                continue
            assert np.abs(np.diff(b.q, axis=0)).max() <= solver.jump_tolerance
            for k in (0, len(t) // 3, len(t) - 1):
                pin.framesForwardKinematics(model, data, b.q[k])
                reached = robot.base_in_world.actInv(data.oMf[robot.ee_frame_id])
                assert np.linalg.norm(pin.log6(reached.actInv(pin.SE3(T[c, k]))).vector) < 1e-10
                checked += 1
    assert checked > 50


def test_batched_rnea_equals_pinocchio_rnea_state_by_state(box, spatial_task):
    """The torque stage (one batched RNEA per candidate on a pool model carrying the payload) equals
    pin.rnea state by state on a copy of the arm with the same payload, bit for bit."""
    robot = load_robot_by_name_or_path("ur5")
    cands = surface_candidates(box, 0.1)[:6]
    task = dataclasses.replace(spatial_task, samples=21)
    ev = mag.evaluate(robot, box, task, candidates=cands, jobs=1)
    rows = np.flatnonzero(ev.feasible)[:5]
    joint = ev.joint_rows(rows)
    model = pin.Model(robot.model)
    model.gravity.linear = np.array(task.gravity, dtype=float)
    arm = dataclasses.replace(robot, model=model, data=model.createData())
    by_id = {c.id: c for c in cands}
    for row, i in enumerate(rows.tolist()):
        c = by_id[int(ev.ids[i])]
        set_payload(arm, box.mass, -c.R_g.T @ c.r_p, c.R_g.T @ box.inertia @ c.R_g)
        expected = np.array([pin.rnea(model, arm.data, joint.q[row, k], joint.qd[row, k], joint.qdd[row, k])
                             for k in range(len(ev.t))])
        np.testing.assert_array_equal(joint.tau[row], expected)


@pytest.mark.parametrize("batched", [True, False])
def test_batched_rnea_takes_the_gravity_on_its_own_model(batched):
    """The batch runs under the given gravity, on its own model: the arm's model keeps its gravity, and
    the calling thread its OpenMP thread count."""
    threads = pin.omp_get_max_threads()
    robot = load_robot_by_name_or_path("ur5")
    before = robot.model.gravity.linear.copy()
    g = np.array([1.0, -2.0, -5.0])
    rnea = batched_rnea(robot, g, batched=batched)
    rng = np.random.default_rng(3)
    q, v, a = rng.uniform(-2, 2, (5, 6)), rng.normal(size=(5, 6)), rng.normal(size=(5, 6))
    model = pin.Model(robot.model)
    model.gravity.linear = g
    data = model.createData()
    expected = np.array([pin.rnea(model, data, *x) for x in zip(q, v, a, strict=True)])
    np.testing.assert_array_equal(rnea(q, v, a).T, expected)
    np.testing.assert_array_equal(robot.model.gravity.linear, before)
    assert pin.omp_get_max_threads() == threads


def test_payload_torques_do_not_depend_on_the_state_order(box):
    """States grouped by grasp (slices) and the same states shuffled (grouped by sorting) get the same
    torques bit for bit, each with its own grasp's payload (checked against pin.rnea)."""
    robot = load_robot_by_name_or_path("ur5")
    cands = surface_candidates(box, 0.1)[:3]
    rng = np.random.default_rng(5)
    M = 30
    owner = np.repeat(np.arange(3), M // 3)
    q, v, a = rng.uniform(-2, 2, (M, 6)), rng.normal(size=(M, 6)), rng.normal(size=(M, 6))
    rnea = batched_rnea(robot, np.array([0.0, 0.0, -9.81]))
    grouped = payload_torques(rnea, box.mass, box.inertia, cands, owner, q, v, a)
    perm = rng.permutation(M)
    shuffled = payload_torques(rnea, box.mass, box.inertia, cands, owner[perm], q[perm], v[perm], a[perm])
    np.testing.assert_array_equal(shuffled, grouped[perm])
    model = pin.Model(robot.model)
    arm = dataclasses.replace(robot, model=model, data=model.createData())
    for k in (0, 12, 29):
        c = cands[owner[k]]
        set_payload(arm, box.mass, -c.R_g.T @ c.r_p, c.R_g.T @ box.inertia @ c.R_g)
        np.testing.assert_array_equal(grouped[k], pin.rnea(model, arm.data, q[k], v[k], a[k]))


@pytest.mark.parametrize("name", ["ur5", "panda"])
@pytest.mark.parametrize("base", [None, (0.3, -0.2, 0.5, 0.4, 0.2, 1.0)])
def test_point_corrector_returns_the_exact_solution_nearest_the_guess(name, base):
    """The peaks' EAIK corrector (world-frame targets, any base): from a guess 1e-3 rad off a configuration it
    returns that configuration (to 1e-10, a 7R arm's redundancy joint kept at the guess's value); a guess
    0.5 rad off every solution is not found and comes back unchanged."""
    robot = load_robot_by_name_or_path(name, None if base is None else mag.RobotOptions(base=base))
    chain, _ = chain_of(robot)
    solver = EAIKSolver(chain)
    rng = np.random.default_rng(11)
    model, data = robot.model, robot.model.createData()
    q_true = angles_to_q(chain, rng.uniform(-1.2, 1.2, (8, chain.n)))
    R, p = [], []
    for q in q_true:
        pin.framesForwardKinematics(model, data, q)
        R.append(data.oMf[robot.ee_frame_id].rotation.copy())
        p.append(data.oMf[robot.ee_frame_id].translation.copy())
    targets = mag.physics.ik.base.Targets(np.array(R), np.array(p))
    near = q_true + rng.choice([-1e-3, 1e-3], q_true.shape)
    if chain.locked is not None:
        near[:, chain.locked] = q_true[:, chain.locked]
    q, found = solver.solve_many(robot, near, targets, list(range(6)))
    assert found.all()
    np.testing.assert_allclose(q, q_true, atol=1e-10)
    far = q_true + 0.5
    q_far, found_far = solver.solve_many(robot, far, targets, list(range(6)))
    assert not found_far.any()
    np.testing.assert_array_equal(q_far, far)


def test_allocator_is_tuned_on_glibc_and_nowhere_else(monkeypatch):
    """tune_allocator sets glibc's thresholds (True here, on Linux with glibc; again on a second call) and
    changes nothing where the C library is another one."""
    if platform.libc_ver()[0] != "glibc":
        pytest.skip("not glibc")
    assert mag.tune_allocator() and mag.tune_allocator()
    release_free_memory()  # malloc_trim before forking workers: no error, nothing to check from Python
    monkeypatch.setattr(platform, "libc_ver", lambda: ("musl", "1.2"))
    assert not mag.tune_allocator()
    release_free_memory()


def test_peak_maxima_ignore_nan_as_nanmax_does():
    """The peaks' NaN-ignoring maximum equals np.nanmax(..., initial=-inf), all-NaN rows included."""
    rng = np.random.default_rng(8)
    x = rng.normal(size=(30, 20, 6))
    x[x < -0.5] = np.nan
    x[4] = np.nan
    for axis in (1, 2):
        np.testing.assert_array_equal(_max_ignoring_nan(x, axis), np.nanmax(x, axis=axis, initial=-np.inf))


def test_angle_gap_formula_equals_wrapped_differences():
    """max |wrap(a - b)| by the principal-angle formula equals the wrapped differences for angles in
    [-pi, pi] (predictions anywhere); angles outside that range are detected and take the general path."""
    rng = np.random.default_rng(9)
    a = rng.uniform(-np.pi, np.pi, (40, 8, 6))
    a[3, 2] = np.nan
    b = rng.uniform(-12.0, 12.0, (40, 1, 6))
    expected = np.max(np.abs(np.angle(np.exp(1j * (a - b)))), axis=-1)
    assert _principal(a)
    np.testing.assert_allclose(_angle_gap(a, b, True), expected, rtol=0, atol=1e-12)
    wide = a + 2 * np.pi
    assert not _principal(wide)
    np.testing.assert_allclose(_angle_gap(wide, b, False), expected, rtol=0, atol=1e-12)


def test_openmp_thread_count_is_kept_across_an_evaluation(box, spatial_task):
    """Pinocchio's batched RNEA sets the thread's OpenMP default to one thread; the evaluation gives the
    caller's back."""
    before = pin.omp_get_max_threads()
    if before < 2:
        pytest.skip("one OpenMP thread only")
    mag.evaluate(load_robot_by_name_or_path("ur5"), box, dataclasses.replace(spatial_task, samples=11),
                 candidates=surface_candidates(box, 0.1)[:4], jobs=1)
    assert pin.omp_get_max_threads() == before


def test_rnea_fallback_without_the_batch_equals_the_batch():
    """Where a Pinocchio build has no batched RNEA, the pin.rnea loop gives the same torques bit for bit."""
    robot = load_robot_by_name_or_path("ur5")
    rng = np.random.default_rng(2)
    q, v, a = rng.normal(size=(3, 25, 6))
    batched, looped = batched_rnea(robot, batched=True), batched_rnea(robot, batched=False)
    assert batched.pool is not None and looped.pool is None
    for r in (batched, looped):
        set_payload(r.carrier, 1.5, np.array([0.0, 0.0, 0.1]), 0.01 * np.eye(3))
    np.testing.assert_array_equal(batched(q, v, a), looped(q, v, a))


def test_exact_corrector_only_for_eaik_on_spatial_tasks(box, spatial_task, paper_task):
    """Refined points are corrected by EAIK on spatial tasks only; a planar task keeps damped least squares on
    its three rows (EAIK would solve the whole pose)."""
    robot = load_robot_by_name_or_path("ur5")
    chain, _ = chain_of(robot)
    common = dict(robot=robot, obj=box, path=spatial_task.sample(), candidates=(), gravity=np.zeros(3))
    assert isinstance(exact_corrector(SeriesJob(solver=EAIKSolver(chain), space=TaskSpace.SPATIAL, **common)),
                      EAIKSolver)
    assert exact_corrector(SeriesJob(solver=EAIKSolver(chain), space=TaskSpace.PLANAR, **common)) is None
    assert exact_corrector(SeriesJob(solver=NumericalIK(), space=TaskSpace.SPATIAL, **common)) is None


def test_one_sample_and_no_pairs(ur5_case):
    """A one-sample path gives the start branches with nothing to track; no pairs leave the path-jump scan
    nothing to do."""
    solver, robot, T, t, starts, ees = ur5_case
    one = dataclasses.replace(ees, t=ees.t[:1], p=ees.p[:3, :1], R=ees.R[:3, :1], twist=ees.twist[:3, :1],
                              accel=ees.accel[:3, :1], r_world=ees.r_world[:3, :1])
    out = solver.branches_many(robot, one, TaskSpace.SPATIAL)
    assert [len(b) for b in out] == [len(x) or 1 for x in solver.start_solutions(robot, T[:3, 0])]
    why: list = []
    mark_path_jumps(robot, t, np.empty((0, len(t), 6)), np.empty((0, len(t), 6)), np.empty((0, len(t), 6)), why)
    assert why == []


def test_no_poses_to_solve():
    """A 7R batch with no poses (no posture minimum in a unit) solves to empty arrays, end-locked or not."""
    chain, _ = chain_of(load_robot_by_name_or_path("panda"))
    solver = EAIKSolver(chain)
    sol, far = solver.solve_locked(np.empty((0, 4, 4)), np.empty(0))
    assert sol.shape == (0, 1, 7) and far.shape == (0,)
    found, a = solver._solutions_near(np.empty((0, 4, 4)), np.empty(0), np.empty((0, 7)))
    assert found.shape == (0,) and a.shape == (0, 7)


def test_tracking_follows_uneven_sample_times():
    """A joint passing pi per sample at uneven times (steps 0.7-1.3 of the mean, a planner's time stamps): its
    prediction carries the last step scaled to the next time step (eaik_ik.step_ratios), so the branch follows
    it continuously, and the block-checked tracker (blocks of 30 and 7) agrees with the sample-by-sample rule.
    Predicted as if the times were uniform, the error would be up to 1.8 rad against the 0.2 rad tolerance."""
    chain = EAIKChain(np.tile([0.0, 0.0, 1.0], (6, 1)), np.zeros((7, 3)), np.eye(3), np.zeros(6, dtype=bool),
                      locked=None, family="")
    solver = EAIKSolver(chain)
    K = 30
    steps = np.concatenate([[0.0], np.cumsum(np.random.default_rng(2).uniform(0.7, 1.3, K - 1))])
    true = np.zeros((K, 6))
    true[:, 0] = 0.05 * steps**2
    true[:, 1] = 0.05 * steps
    sols = np.angle(np.exp(1j * true))[None, :, None, :]
    far = np.zeros((1, K), dtype=bool)
    t = steps / steps[-1]

    def solve(idx, k0, k1):
        return sols[idx, k0:k1], far[idx, k0:k1]

    names = [f"j{i}" for i in range(6)]
    ref_path, ref_why = _tracked_sample_by_sample(solver, true[:1], solve, K, t, names)
    assert ref_why == [None]
    np.testing.assert_allclose(ref_path[0], true, rtol=0, atol=1e-9)
    for block in (K, 7):
        path, why = solver.track(true[:1], solve, K, t, names, block=block)
        assert why == [None]
        np.testing.assert_allclose(path, ref_path, rtol=0, atol=1e-12)


def test_block_tracker_equals_the_sample_by_sample_rule_at_random_uneven_times():
    """120 seeded random cases of 1-4 branches over 2-39 samples: uneven times (steps 0.05-2, or uniform, or one
    step of 1e-6), joints up to 9 rad per sample, 1-3 solutions, shuffled at every sample in a third, 2 % of the
    poses out of reach: in blocks of 1, 3, 7 and 50 the tracker gives the sample-by-sample rule's paths and
    reasons (without the block's whole-turn check at uneven times, seed 570 loses a branch 1.5 s early)."""
    chain = EAIKChain(np.tile([0.0, 0.0, 1.0], (6, 1)), np.zeros((7, 3)), np.eye(3), np.zeros(6, dtype=bool),
                      locked=None, family="")
    solver = EAIKSolver(chain)
    names = [f"j{i}" for i in range(6)]
    for seed in range(500, 620):
        rng = np.random.default_rng(seed)
        K, B, S = int(rng.integers(2, 40)), int(rng.integers(1, 5)), int(rng.integers(1, 4))
        steps = rng.uniform(0.05, 2.0, K - 1) if seed % 4 else np.ones(K - 1)
        if seed % 4 == 2:
            steps[rng.integers(0, K - 1)] = 1e-6
        t = np.concatenate([[0.0], np.cumsum(steps)])
        s = t / t[-1] * (K - 1)
        true = (rng.uniform(-3, 3, (B, 1, 6)) + rng.uniform(-9, 9, (B, 6))[:, None] * s[None, :, None]
                + rng.uniform(-0.3, 0.3, (B, 6))[:, None] * s[None, :, None] ** 2)
        sols = np.full((B, K, S, 6), np.nan)
        sols[:, :, 0] = np.angle(np.exp(1j * true))
        for j in range(1, S):
            sols[:, :, j] = np.angle(np.exp(1j * (true + rng.uniform(0.3, 3.0, (B, 1, 6)))))
        if seed % 3 == 0:
            order = rng.permuted(np.tile(np.arange(S), (B, K, 1)), axis=2)
            sols = np.take_along_axis(sols, order[..., None], axis=2)
        far = rng.random((B, K)) < 0.02

        def solve(idx, k0, k1, sols=sols, far=far):
            return sols[idx, k0:k1], far[idx, k0:k1]

        ref_path, ref_why = _tracked_sample_by_sample(solver, true[:, 0], solve, K, t, names)
        for block in (1, 3, 7, 50):
            path, why = solver.track(true[:, 0], solve, K, t, names, block=block)
            assert [None if w is None else w.text for w in why] == [None if w is None else w.text for w in ref_why]
            np.testing.assert_allclose(path, ref_path, rtol=0, atol=1e-9, err_msg=f"seed {seed}, block {block}")
