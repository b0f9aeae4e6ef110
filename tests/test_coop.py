"""Cooperative grasps (docs/method.md#cooperating-arms): tuples, load sharing, normalisation per arm, bad scenes."""

from __future__ import annotations

import csv
import dataclasses
import re

import numpy as np
import pytest
from conftest import ROOT
from typer.testing import CliRunner

import mag
from mag.cli.commands import app
from mag.coop import evaluate_scene, object_wrench
from mag.exceptions import MagError
from mag.inputs.scene import load_scene
from mag.inputs.task import TaskSpace
from mag.scoring.indices import grasp_matrix
from mag.scoring.load_sharing import min_norm_torques

SCENES = ROOT / "scenes"


@pytest.fixture(scope="module")
def two_bar():
    return evaluate_scene(load_scene(SCENES / "two_3r_bar.yaml"))


def test_one_arm_scene_reproduces_single_arm(paper_results):
    """A one-arm scene gives the single-arm C, D, R, MAG, ids and branches exactly."""
    coop = evaluate_scene(load_scene(SCENES / "one_3r_bar.yaml"))
    single = paper_results["bar"]
    assert len(coop) == len(single)
    np.testing.assert_array_equal(coop.ids[:, 0], single.ids)
    np.testing.assert_array_equal(coop.branches[:, 0], single.branches)
    np.testing.assert_array_equal(coop.feasible, single.feasible)
    for key in ("C", "D", "R", "MAG"):
        np.testing.assert_allclose(getattr(coop, key), getattr(single, key), rtol=0, atol=1e-12, equal_nan=True)


def test_one_arm_min_norm_equals_fused_payload():
    """min-norm with one arm: RNEA without payload + J^T G^-1 w equals the fused-payload torque to 1e-9."""
    scene = load_scene(SCENES / "one_3r_bar.yaml")
    fused = evaluate_scene(scene, load_sharing="equal")
    spread = evaluate_scene(scene, load_sharing="min-norm")
    chosen = np.flatnonzero(fused.feasible)[::17]
    tau = min_norm_torques(spread.series, spread.pair_index[chosen], spread.r_world, spread.wrench,
                            TaskSpace.PLANAR)[0]
    np.testing.assert_allclose(tau, fused.series[0].tau[fused.pair_index[chosen, 0]], atol=1e-9)
    np.testing.assert_allclose(spread.MAG, fused.MAG, atol=1e-9, equal_nan=True)


def test_stacked_cn_equals_independent_svd(two_bar):
    """CN of [G_hat_1 G_hat_2] equals sigma_min / sigma_max from numpy's SVD of the 3 x 6 matrix."""
    ev = two_bar
    for i in np.flatnonzero(ev.feasible)[::997]:
        blocks = [np.array([[1, 0, 0], [0, 1, 0], [-r[1], r[0], 1]]) for r in ev.r_p[i]]
        s = np.linalg.svd(np.hstack(blocks), compute_uv=False)
        assert ev.C[i] == pytest.approx(s[-1] / s[0], abs=1e-12)


def test_equal_sharing_torques_are_single_arm_with_half_object(two_bar):
    """Under equal sharing each arm's torques equal its single-arm inverse dynamics with a 1/2 object."""
    scene = load_scene(SCENES / "two_3r_bar.yaml")
    half = dataclasses.replace(scene.object, mass=scene.object.mass / 2, inertia=scene.object.inertia / 2)
    i = two_bar.best()
    for a, arm in enumerate(scene.arms):
        cid = int(two_bar.ids[i, a])
        cand = [c for c in scene.candidates if c.id == cid]
        single = mag.evaluate(arm.robot, half, scene.task, candidates=cand)
        k = list(single.branches).index(two_bar.branches[i, a])
        np.testing.assert_allclose(two_bar.series[a].tau[two_bar.pair_index[i, a]], single.tau[k], atol=1e-9)


def test_min_norm_wrenches_balance_the_object_without_internal_force():
    """With n = 3 arms, G f = w and f has no component in the null space of G (no internal force)."""
    scene = load_scene(SCENES / "three_3r_bar.yaml")
    ev = evaluate_scene(scene, load_sharing="min-norm", max_tuples=50)
    path = scene.task.sample()
    w = object_wrench(scene.object.mass, scene.object.inertia, path, scene.task.gravity)[:, [0, 1, 5]]
    i = ev.best()
    cand_idx = [[c.id for c in scene.candidates].index(int(x)) for x in ev.ids[i]]
    G = np.concatenate([grasp_matrix(ev.r_world[c], TaskSpace.PLANAR) for c in cand_idx], axis=-1)  # (K, 3, 9)
    f = np.linalg.pinv(G) @ w[..., None]
    np.testing.assert_allclose((G @ f)[..., 0], w, atol=1e-9)
    null = np.eye(9) - np.linalg.pinv(G) @ G
    np.testing.assert_allclose(null @ f, 0.0, atol=1e-9)
    # the implementation's torques are RNEA + J^T f_i with exactly these f_i
    taus = min_norm_torques(ev.series, ev.pair_index[[i]], ev.r_world, ev.wrench, TaskSpace.PLANAR)
    for a, s in enumerate(ev.series):
        p = ev.pair_index[i, a]
        expected = s.tau[p] + np.einsum("kji,kj->ki", s.J[p], f[:, 3 * a:3 * a + 3, 0])
        np.testing.assert_allclose(taus[a][0], expected, atol=1e-8)


@pytest.mark.parametrize("space", [TaskSpace.PLANAR, TaskSpace.SPATIAL])
@pytest.mark.parametrize("n", [2, 3])
def test_min_norm_torques_are_rnea_plus_jt_of_the_pseudo_inverse_wrenches(space, n):
    """The closed form of ``f = G^+ w`` equals numpy's pseudo-inverse of the stacked raw grasp matrices (random
    grasp points up to 0.5 m, wrenches, Jacobians and torques; spatial grasp points off the plane too)."""
    rng = np.random.default_rng(7 + n)
    C, K, nv, T = 6, 5, 7, 4
    rows = list(space.rows)
    r_world = rng.uniform(-0.5, 0.5, (C, K, 3))
    if space is TaskSpace.PLANAR:
        r_world[..., 2] = 0.0
    wrench = rng.normal(size=(K, 6)) * [20.0, 20.0, 20.0, 3.0, 3.0, 3.0]
    arms = [dataclasses.make_dataclass("Arm", ["candidate_index", "tau", "J"])(
        rng.permutation(C), rng.normal(size=(C, K, nv)), rng.normal(size=(C, K, len(rows), nv))) for _ in range(n)]
    tuples = np.stack([rng.choice(C, T, replace=False) for _ in range(n)], axis=1)
    taus = min_norm_torques(arms, tuples, r_world, wrench, space)
    for t in range(T):
        cands = [arm.candidate_index[tuples[t, a]] for a, arm in enumerate(arms)]
        G = np.concatenate([grasp_matrix(r_world[c], space) for c in cands], axis=-1)  # (K, m, n m)
        f = (np.linalg.pinv(G) @ wrench[:, rows, None])[..., 0]
        for a, arm in enumerate(arms):
            f_a = f[:, a * len(rows):(a + 1) * len(rows)]
            p = tuples[t, a]
            expected = arm.tau[p] + np.einsum("kmv,km->kv", arm.J[p], f_a)
            np.testing.assert_allclose(taus[a][t], expected, rtol=0, atol=1e-10)


def test_tuples_are_ordered_distinct_and_normalised_per_arm(two_bar):
    """Tuples are ordered (12|4 differs from 4|12), never repeat a candidate, and indices lie in [0, 1]."""
    ev = two_bar
    assert np.all(ev.ids[:, 0] != ev.ids[:, 1])
    labels = {ev.label(i) for i in range(len(ev))}
    assert ("1|2", "positive|positive") in labels and ("2|1", "positive|positive") in labels
    f = ev.feasible
    for v in (ev.C, ev.D, ev.R, ev.MAG):
        assert np.all((v[f] >= 0) & (v[f] <= 1))
    assert all(r.startswith("arm ") for r in ev.reasons[~f])


def test_three_arms_and_min_distance():
    """Three arms: grasp points at least min_distance apart; the cap keeps the best tuples."""
    scene = load_scene(SCENES / "three_3r_bar.yaml")
    ev = evaluate_scene(scene, max_tuples=100)
    assert ev.n_arms == 3 and len(ev) == 100 and ev.feasible.all()
    for a in range(3):
        for b in range(a + 1, 3):
            assert np.all(np.linalg.norm(ev.r_p[:, a] - ev.r_p[:, b], axis=1) >= 0.3 - 1e-12)
    assert any(n.startswith("cap: kept the best 100") for n in ev.notes)
    assert np.all(np.diff(ev.MAG[ev.ranking()]) <= 0)


def _scene_file(tmp_path, text: str):
    f = tmp_path / "scene.yaml"
    f.write_text(text.replace("ROOT", str(ROOT)))
    return f


BASE = """name: s
object: ROOT/objects/bar.yaml
task: ROOT/tasks/paper_line.yaml
"""


@pytest.mark.parametrize("body,needle", [
    ("arms: []\n", "arms: got \\[\\]; expected at least 1 item"),
    ("arms:\n  - {name: a, robot: ROOT/robots/planar_3r.urdf}\n  - {name: a, robot: ROOT/robots/planar_3r.urdf}\n",
     "duplicate arm name 'a'"),
    ("arms:\n  - {name: a, robot: ur55}\n", "arms\\[0\\].robot: unknown robot 'ur55'"),
    ("arms:\n  - {name: a, robot: ROOT/robots/planar_3r.urdf, ee_frame: nosuch}\n",
     "arms\\[0\\].ee_frame: unknown frame 'nosuch'"),
    ("arms:\n  - {name: a, robot: ROOT/robots/planar_3r.urdf, locked_joints: {foo: 1.0}}\n",
     "arms\\[0\\].locked_joints: unknown joint 'foo'"),
    ("arms:\n  - {name: a, robot: ROOT/robots/planar_3r.urdf, mount: wall}\n", "arms\\[0\\].mount: got 'wall'"),
])
def test_bad_scene_files(tmp_path, body, needle):
    """A scene with no arms, two arms of the same name, an unknown robot, or an arm's tool frame or locked joint
    that its robot does not have is refused, naming the scene file and the arm's field (not the URDF)."""
    f = _scene_file(tmp_path, BASE + body)
    with pytest.raises(MagError, match=needle) as info:
        load_scene(f)
    assert str(info.value).startswith(f"{f}: ")


def test_base_out_of_reach(tmp_path):
    """A base from which no candidate is reachable gives a clear message, not an empty table."""
    f = _scene_file(tmp_path, BASE + "arms:\n  - {name: far, robot: ROOT/robots/planar_3r.urdf, "
                               "base: {xyz: [9.0, 0.0, 0.0]}}\n")
    with pytest.raises(MagError, match="arm 'far': no candidate is reachable from its base at \\[9.0, 0.0, 0.0\\]"):
        evaluate_scene(load_scene(f))


def test_more_arms_than_candidates(tmp_path):
    """n larger than the number of candidates is a usage error."""
    cands = tmp_path / "c.csv"
    cands.write_text("rx,ry\n0,0\n")
    f = _scene_file(tmp_path, BASE + f"candidates: {cands}\narms:\n"
                               "  - {name: a, robot: ROOT/robots/planar_3r.urdf}\n"
                               "  - {name: b, robot: ROOT/robots/planar_3r.urdf, base: {xyz: [1.5, 0, 0]}}\n")
    with pytest.raises(MagError, match="2 arms but 1 candidates"):
        evaluate_scene(load_scene(f))


def test_cli_scene(tmp_path):
    """`mag evaluate --scene` ranks pairs and writes ids, branches, rx_i, ry_i, rz_i, ... and a pair map."""
    out, plot, trace = tmp_path / "pairs.csv", tmp_path / "pairs.png", tmp_path / "trace.csv"
    result = CliRunner().invoke(app, ["evaluate", "--scene", str(SCENES / "two_3r_bar.yaml"), "--out", str(out),
                                      "--plot", str(plot), "--trace", str(trace), "--top", "3"])
    assert result.exit_code == 0, result.output
    rows = list(csv.DictReader(out.open()))
    assert list(rows[0]) == ["ids", "branches", "rx_1", "ry_1", "rz_1", "rx_2", "ry_2", "rz_2", "feasible",
                             "reason", "C", "D", "R", "MAG"]
    assert len(rows) == 105 * 104 * 4
    assert "|" in rows[0]["ids"] and rows[0]["branches"].count("|") == 1
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    trace_rows = list(csv.DictReader(trace.open()))
    assert len(trace_rows) == 3 * 2 * 101  # the --top 3 tuples, 2 arms, 101 samples
    lines = result.output.splitlines()
    assert lines[2].split()[0] == "1" and "|" in lines[2].split()[1]


def test_cli_scene_rejects_robot_option():
    """--scene with --robot is a usage error."""
    result = CliRunner().invoke(app, ["evaluate", "--scene", str(SCENES / "two_3r_bar.yaml"), "--robot", "ur5"])
    assert result.exit_code == 2 and "the scene file names the robots" in result.output


def test_two_panda_box_scene():
    """Two Pandas facing each other rank box grasp pairs (a subset of the candidates, for speed)."""
    scene = load_scene(SCENES / "two_panda_box.yaml")
    assert [a.robot.nv for a in scene.arms] == [7, 7]
    small = dataclasses.replace(scene, candidates=tuple(c for c in scene.candidates if c.id in (6, 8, 12, 14, 16)),
                                max_tuples=None)  # side grasps the Franka hands close on (0.06 m) from both bases
    ev = evaluate_scene(small)
    assert ev.feasible.sum() > 0
    best = ev.best()
    assert ev.ids[best, 0] != ev.ids[best, 1]
    assert np.linalg.norm(ev.r_p[best, 0] - ev.r_p[best, 1]) >= 0.2
    assert all(re.fullmatch(r"[LR][UD][NF]@[+-]\d\.\d\d(#\d+)?", str(b)) for b in ev.branches[best])  # posture labels


def test_a_copy_of_a_bundled_scene_finds_its_files_and_a_missing_one_names_the_scene(tmp_path):
    """scenes/README.md: relative paths from the scene's folder first, then from mag's data. A copy of
    scenes/two_3r_bar.yaml elsewhere keeps its ``../objects/bar.yaml`` and ``../robots/planar_3r.urdf`` (mag's
    scenes/ folder sees them); a file found nowhere is a one-line error naming the scene, the field and the value."""
    text = (ROOT / "scenes" / "two_3r_bar.yaml").read_text()
    copy = tmp_path / "mine.yaml"
    copy.write_text(text)
    scene = load_scene(copy)
    assert scene.object.name == load_scene(ROOT / "scenes" / "two_3r_bar.yaml").object.name
    for old, new, field in (("../objects/bar.yaml", "../objects/nope.yaml", "object"),
                            ("../robots/planar_3r.urdf", "../robots/nope.urdf", "arms[0].robot")):
        assert old in text
        copy.write_text(text.replace(old, new, 1))
        with pytest.raises(MagError) as err:
            load_scene(copy)
        assert str(err.value).startswith(f"{copy}: {field}: {new}: file not found next to the scene or in mag's data")


def test_a_scene_trace_gives_a_continuous_joints_angles(tmp_path):
    """A Kinova in a scene: its q_j columns of the scene trace are its joint angles [rad], one per joint (they were
    Pinocchio's (cos, sin) coordinates); their cos and sin are the arm's configurations."""
    (tmp_path / "c.csv").write_text("rx,ry,rz\n0.1,0,0\n-0.1,0,0\n0,0,0.04\n0.05,0,0.04\n")
    (tmp_path / "s.yaml").write_text(
        f"name: kinova_ur5\nobject: {ROOT / 'objects' / 'box.yaml'}\ntask: {ROOT / 'tasks' / 'spatial_line.yaml'}\n"
        "candidates: c.csv\narms:\n  - {name: k, robot: kinova, base: {xyz: [0.0, -0.4, 0.0]}}\n"
        "  - {name: u, robot: ur5, base: {xyz: [0.0, 0.4, 0.0]}}\n")
    ev = evaluate_scene(load_scene(tmp_path / "s.yaml"))
    ev.trace_to_csv(tmp_path / "t.csv", top=1)
    rows = [r for r in csv.DictReader((tmp_path / "t.csv").open()) if r["arm"] == "k"]
    model = ev.series[0].source.robot.model
    assert model.nq > model.nv and rows and "q_6" not in rows[0]
    q = ev.series[0].joint_rows([int(ev.pair_index[ev.ranking()[0], 0])]).q[0]
    for k, r in enumerate(rows):
        angles = [float(r[f"q_{j}"]) for j in range(model.nv)]
        rebuilt = np.concatenate([[np.cos(a), np.sin(a)] if model.nqs[j] == 2 else [a]
                                  for j, a in zip(range(1, model.njoints), angles, strict=True)])
        np.testing.assert_allclose(rebuilt, q[k], atol=1e-12)


def test_tuple_lookups_and_the_trace_refuse_bad_rows(tmp_path):
    """CoopEvaluation.label, reason and trace_to_csv's top take what Evaluation's rows take: an index out of range
    or not an integer is an IndexUsageError (a numpy IndexError escaped), a negative top a UsageError (top=-1
    silently left the last tuple out)."""
    from mag.exceptions import IndexUsageError, UsageError

    ev = evaluate_scene(load_scene(SCENES / "two_3r_bar.yaml"), max_tuples=5)
    assert ev.label(-1) == ev.label(len(ev) - 1)
    for bad in (len(ev), 1.5):
        with pytest.raises(IndexUsageError, match="^i: "):
            ev.label(bad)
        with pytest.raises(IndexUsageError, match="^i: "):
            ev.reason(bad)
    with pytest.raises(UsageError, match=r"^top: got -1; expected a number of tuples >= 0$"):
        ev.trace_to_csv(tmp_path / "t.csv", top=-1)
    assert not (tmp_path / "t.csv").exists()


def test_the_scene_trace_takes_top(tmp_path):
    """A scene's --trace writes the --top best feasible tuples (it wrote 5 whatever --top said; found by a helper),
    --top 0 all of them, as the ranking prints all; the API's top=0 is all too (it wrote none)."""
    ev = evaluate_scene(load_scene(SCENES / "two_3r_bar.yaml"), max_tuples=7)
    feasible = int(ev.feasible.sum())
    assert feasible > 3

    def traced(path):
        return len({r["ids"] for r in csv.DictReader(path.open())})

    ev.trace_to_csv(tmp_path / "all.csv", top=0)
    assert traced(tmp_path / "all.csv") == feasible
    for top in ("3", "0"):
        out = tmp_path / f"t{top}.csv"
        result = CliRunner().invoke(app, ["evaluate", "--scene", str(SCENES / "two_3r_bar.yaml"), "--top", top,
                                          "--trace", str(out), "--quiet", "--jobs", "1", "--max-tuples", "7"])
        assert result.exit_code == 0, result.output
        n = traced(out)
        assert n == (3 if top == "3" else feasible)  # all of them: 9888 tuples without --max-tuples (a 0.6 GB trace)
