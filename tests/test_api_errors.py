"""One error family: bad API calls raise MagError subclasses naming the argument; budgets stop early."""

from __future__ import annotations

import dataclasses
import re
import time

import numpy as np
import pytest
from conftest import ROOT
from strict_helpers import run_main

import mag
from mag import budget
from mag.coop import evaluate_scene
from mag.exceptions import BudgetError, InputFileError, MagError, UsageError
from mag.inputs.candidates import Candidate, grid_candidates
from mag.inputs.objects import GraspObject

RECT = ROOT / "objects" / "rectangle.yaml"


@pytest.fixture(scope="module")
def fast_task(paper_task):
    return dataclasses.replace(paper_task, samples=11)


@pytest.mark.parametrize("kwargs,cls,needle", [
    ({"gravity": np.array([0.0, np.nan, 0.0])}, InputFileError, "gravity: got [ 0. nan  0.]; expected 3 finite"),
    ({"gravity": np.zeros(2)}, InputFileError, "gravity: got"),
    ({"p0": [0.0, "x", 0.0]}, InputFileError, "p0: got"),
    ({"samples": 2.5}, InputFileError, "samples: got 2.5; expected an integer >= 2"),
    ({"duration": "2"}, InputFileError, "duration: got '2'"),
    ({"R0": np.zeros((3, 3))}, InputFileError, "R0: expected a rotation matrix"),
])
def test_bad_task_values(paper_task, kwargs, cls, needle):
    with pytest.raises(cls) as info:
        dataclasses.replace(paper_task, **kwargs)
    assert needle in str(info.value)


def test_nan_gravity_no_longer_gives_feasible_pairs(paper_task):
    with pytest.raises(MagError, match="gravity"):
        mag.Task(**{f.name: getattr(paper_task, f.name) for f in dataclasses.fields(paper_task)
                    if f.name != "gravity"}, gravity=np.array([np.nan, 0.0, 0.0]))


@pytest.mark.parametrize("kwargs,needle", [
    ({"r_p": np.zeros(3), "R_g": np.zeros((3, 3))}, "candidate 1: R_g: expected a rotation matrix"),
    ({"r_p": np.zeros(3), "R_g": -np.eye(3)}, "R_g: expected a rotation matrix"),
    ({"r_p": np.array([0.0, np.inf, 0.0])}, "r_p: got"),
    ({"r_p": np.zeros(2)}, "expected 3 finite numbers in m"),
    ({"r_p": "abc"}, "expected numbers"),
])
def test_bad_candidates(kwargs, needle):
    with pytest.raises(UsageError) as info:
        Candidate(id=1, **kwargs)
    assert needle in str(info.value)


@pytest.mark.parametrize("call,needle", [
    (lambda a, o, t: mag.evaluate(5, o, t), "robot: got int"),
    (lambda a, o, t: mag.evaluate(a, None, t), "obj: got NoneType"),
    (lambda a, o, t: mag.evaluate(a, o, [1, 2]), "task: got list"),
    (lambda a, o, t: mag.evaluate(a, o, t, candidates=[1, 2]), "candidates[0]: got int; expected a Candidate"),
    (lambda a, o, t: mag.evaluate(a, o, t, candidates=7), "candidates: got int"),
    (lambda a, o, t: mag.evaluate(a, o, t, weights=("a", "b", "c")), "weights: got"),
    (lambda a, o, t: mag.evaluate(a, o, t, weights=5), "weights: got int"),
    (lambda a, o, t: mag.evaluate(a, o, t, weights=[0.5, 0.5, True]), "weights: got"),
    (lambda a, o, t: mag.evaluate(a, o, t, lc=None), "lc: got None"),
    (lambda a, o, t: mag.evaluate(a, o, t, lc=[1.0]), "lc: got [1.0]"),
    (lambda a, o, t: mag.load_object(123), "path: got int"),
    (lambda a, o, t: mag.load_task(None), "path: got NoneType"),
])
def test_bad_api_calls_are_usage_errors(arm, objects, fast_task, call, needle):
    with pytest.raises(UsageError) as info:
        call(arm, objects["rectangle"], fast_task)
    assert needle in str(info.value)


@pytest.fixture(scope="module")
def small_scene():
    sc = mag.load_scene(ROOT / "scenes" / "two_3r_bar.yaml")
    task = dataclasses.replace(sc.task, samples=5)
    return dataclasses.replace(sc, task=task, candidates=sc.candidates[::20])


@pytest.mark.parametrize("kwargs,needle", [
    ({"min_distance": -1.0}, "min_distance: got -1.0; expected a distance >= 0"),
    ({"min_distance": float("nan")}, "min_distance: got nan"),
    ({"max_tuples": 0}, "max_tuples: got 0; expected a positive number"),
    ({"max_tuples": -5}, "max_tuples: got -5"),
    ({"load_sharing": "both"}, "load_sharing: got 'both'; expected equal or min-norm"),
])
def test_bad_scene_arguments(small_scene, kwargs, needle):
    with pytest.raises(UsageError) as info:
        evaluate_scene(small_scene, **kwargs)
    assert needle in str(info.value)


def test_scene_lc_zero_is_an_error_not_a_traceback(small_scene):
    with pytest.raises(UsageError, match="lc: got 0"):
        evaluate_scene(dataclasses.replace(small_scene, lc=0))


@pytest.mark.parametrize("args,needle", [
    (("--top", "-5"), "--top: got -5"),
    (("--scene", str(ROOT / "scenes" / "two_3r_bar.yaml"), "--min-distance", "-1"), "--min-distance: got -1.0"),
    (("--scene", str(ROOT / "scenes" / "two_3r_bar.yaml"), "--max-tuples", "0"), "--max-tuples: got 0"),
    (("--jobs", "0"), "--jobs: got 0; expected a positive number of processes"),
    (("--weights", "1,2"), "--weights: got '1,2'"),
    (("--max-memory", "lots"), "--max-memory: got 'lots'"),
])
def test_cli_bad_values_exit_2(args, needle):
    r = run_main("evaluate", *args)
    assert r.code == 2 and needle in r.error_line()


def test_click_usage_errors_are_one_line():
    r = run_main("evaluate", "--bogus")
    assert r.code == 2 and r.error_line().startswith("error: No such option: --bogus")
    r = run_main("evaluate", "--top", "many")
    assert r.code == 2 and "--top" in r.error_line()


# ---------------------------------------------------------------------------------------------- budgets
def test_parse_size():
    assert budget.parse_size("2G") == 2 * 2**30
    assert budget.parse_size("500M") == 500 * 2**20
    assert budget.parse_size("1.5GiB") == int(1.5 * 2**30)
    for bad in ("0", "-1G", "lots", "5X", "100"):
        with pytest.raises(UsageError, match="--max-memory"):
            budget.parse_size(bad)


def test_default_budget_is_a_fraction_of_the_machine():
    assert budget.max_memory() == int(budget.DEFAULT_FRACTION * budget.machine_memory())
    with budget.memory_limit("64M") as limit:
        assert limit == budget.max_memory() == 64 * 2**20
    assert budget.max_memory() == int(budget.DEFAULT_FRACTION * budget.machine_memory())


def test_huge_sample_count_stops_before_computing(arm, objects, fast_task):
    """10 million samples (19 GiB of series before): refused in well under a second, naming the knob."""
    big = dataclasses.replace(fast_task, samples=10_000_000)
    t0 = time.perf_counter()
    with budget.memory_limit("4G"), pytest.raises(BudgetError, match="--max-memory") as info:
        mag.evaluate(arm, objects["rectangle"], big)
    assert time.perf_counter() - t0 < 1.0
    assert "10000000 samples" in str(info.value)


def test_estimate_matches_the_arrays_it_bounds(arm, objects, fast_task):
    """The pair-series estimate is an upper bound of the arrays of an actual evaluation (but not wildly so)."""
    ev = mag.evaluate(arm, objects["rectangle"], fast_task)
    actual = sum(np.asarray(getattr(ev, k)).nbytes for k in ("q", "qd", "qdd", "tau", "CN", "Dm", "P"))
    n_cand = len(set(ev.ids.tolist()))
    est = budget.pair_series_bytes(n_cand, 2, len(ev.t), arm.nq, arm.nv)
    assert actual < est < 20 * actual


def test_large_outline_grid_is_refused_before_allocating():
    """A 1000 m outline at 0.1 m pitch (10^8 points, 6.6 GB before) is a budget error."""
    obj = GraspObject(name="huge", mass=1.0, inertia=np.eye(3),
                      outline=np.array([[-500.0, -500.0], [500.0, -500.0], [500.0, 500.0], [-500.0, 500.0]]))
    with budget.memory_limit("1G"), pytest.raises(BudgetError, match="10001 x 10001 candidates"):
        grid_candidates(obj, 0.1)


def test_cli_max_memory_names_the_knob():
    r = run_main("evaluate", "--object", str(RECT), "--max-memory", "1M")
    assert r.code == 1
    assert "more than the memory budget 1.0 MiB; expected a smaller problem or a larger --max-memory" \
        in r.error_line()


def test_scene_tuples_are_budgeted_and_streamed(small_scene):
    """Each arm's series fits in 4 MiB, the 43 680 listed tuples do not; the best 10 do, and they are the
    first 10 of the full ranking (the product is scored in blocks, never built whole)."""
    from mag.scoring import tuples

    sc = dataclasses.replace(small_scene, candidates=mag.load_scene(ROOT / "scenes" / "two_3r_bar.yaml").candidates)
    with budget.memory_limit("4M"), pytest.raises(BudgetError, match=r"43680 tuples listed .*--max-memory"):
        evaluate_scene(sc)
    full = evaluate_scene(sc)
    old = tuples.TUPLE_CHUNK
    tuples.TUPLE_CHUNK = 1000  # many blocks: the per-arm maxima and the best 10 are merged across them
    try:
        with budget.memory_limit("4M"):
            best = evaluate_scene(sc, max_tuples=10)
    finally:
        tuples.TUPLE_CHUNK = old
    top = full.ranking()[:10]
    assert len(best) == 10 and best.notes[-1].startswith("cap: kept the best 10 of")
    np.testing.assert_array_equal(best.pair_index, full.pair_index[np.sort(top)])
    np.testing.assert_array_equal(best.MAG, full.MAG[np.sort(top)])


@pytest.mark.parametrize("args,needle", [
    (("--lock", "joint1=nan"), "--lock: got 'joint1=nan'"),
    (("--base", "0,0,nan"), "--base: got '0,0,nan'"),
    (("--armature", "inf"), "--armature: got 'inf'"),
])
def test_cli_non_finite_numbers_exit_2(args, needle):
    r = run_main("evaluate", "--object", str(RECT), *args)
    assert r.code == 2 and needle in r.error_line()


def test_object_name_cannot_escape_the_output_directory(tmp_path):
    f = tmp_path / "o.yaml"
    f.write_text(RECT.read_text().replace("name: rectangle", "name: ../../evil"))
    with pytest.raises(InputFileError, match="name: got '../../evil'; expected string should match pattern"):
        mag.load_object(f)


def test_api_records_have_the_schema_ranges(paper_task, objects):
    """mass 1e308 or duration 1e-300 gave "feasible" rows with -inf ratios; the records now refuse them."""
    with pytest.raises(InputFileError, match=r"mass: got 1e\+308; expected a mass in kg in \(0, 10000\]"):
        dataclasses.replace(objects["rectangle"], mass=1e308)
    with pytest.raises(InputFileError, match=r"duration: got 1e-300; expected a duration in s in \[0.001, 10000\]"):
        dataclasses.replace(paper_task, duration=1e-300)


def test_branch_bound_of_each_solver_sets_the_estimate(arm):
    """The pair-series estimate counts each solver's most branches per candidate: 2 for the analytic 3R
    (elbow up and down), 16 for EAIK on a 6R arm (a general 6R chain has at most 16 IK solutions)."""
    from mag.evaluate import branch_bound
    from mag.inputs.robot import load_robot_by_name_or_path
    from mag.physics.ik import solver_for
    from mag.physics.ik.eaik_ik import EAIKSolver

    assert branch_bound(arm, solver_for(arm)) == 2
    ur5 = load_robot_by_name_or_path("ur5")
    solver = solver_for(ur5)
    assert isinstance(solver, EAIKSolver) and branch_bound(ur5, solver) == 16
    task = mag.load_task(ROOT / "tasks" / "spatial_line.yaml")
    with budget.memory_limit("1M"), pytest.raises(BudgetError, match=r"candidates x 16 IK branches x \d+ samples"):
        mag.evaluate(ur5, ROOT / "objects" / "box.yaml", task)


@pytest.mark.parametrize("joint,value,limits", [("panda_joint7", 10.0, "[-2.8973, 2.8973] [rad]"),
                                                ("panda_joint4", 0.0, "[-3.0718, -0.0698] [rad]"),
                                                ("panda_finger_joint1", 0.05, "[0, 0.04] [m]")])
def test_a_joint_locked_outside_its_limits_is_refused(joint, value, limits):
    """A locked value outside the URDF's limits is a model error naming the joint, the value and the limits (the
    Panda's joint 4, whose range excludes 0, gave an arm that reached nothing; joint 7 at 10 rad was ranked)."""
    text = f"joint '{joint}' locked at {value:g}, outside its limits {limits}; expected a value within them"
    with pytest.raises(mag.MagError, match=re.escape(text)):
        mag.load_robot("panda", mag.RobotOptions(locked_joints={joint: value}))
    full = mag.load_robot("panda").model  # at the limits, or past them by a rounding of the URDF's: accepted
    for near in (2.8973, 2.8973001, 2.8973 + 9e-4):
        assert mag.load_robot("panda", mag.RobotOptions(locked_joints={"panda_joint7": near})).model.nq < full.nq
    with pytest.raises(mag.MagError, match="locked at 2.8985, outside its limits"):
        mag.load_robot("panda", mag.RobotOptions(locked_joints={"panda_joint7": 2.8985}))


@pytest.mark.parametrize(("kwargs", "field", "needle"), [
    ({"collisions": False, "approach": 0.1}, "approach", "has no effect with collisions=False"),
    ({"collisions": False, "min_clearance": 0.01}, "min_clearance", "has no effect with collisions=False"),
    ({"rolls": 2, "candidates": [[0.0, 0.0, 0.02]]}, "rolls", "the candidates given are taken as given"),
    ({"collisions": False, "environment": [{"name": "post", "shape": "sphere", "radius": 0.05,
                                            "pose": {"xyz": [0.3, 0.3, 0.2]}}]},
     "environment", "has no effect with collisions=False"),
])
def test_options_without_effect_are_refused(kwargs, field, needle, tmp_path):
    """An option that would change nothing is refused, not dropped: the approach and a least clearance with the
    collision checks off, obstacles given besides the task's with them off too, rolls with the user's candidates
    (they were accepted and the ranking was the same); the CLI says the same with its option names."""
    with pytest.raises(UsageError) as info:
        mag.evaluate("ur5", "box", "spatial_line", **kwargs)
    assert info.value.field == field and needle in str(info.value)
    env = tmp_path / "env.yaml"
    env.write_text("- {name: post, shape: sphere, radius: 0.05, pose: {xyz: [0.3, 0.3, 0.2]}}\n")
    cli = {"approach": ["--approach", "0.1"], "min_clearance": ["--min-clearance", "0.01"],
           "environment": ["--environment", str(env)]}.get(field)
    if cli is not None:
        r = run_main("evaluate", "--robot", "ur5", "--object", "box", "--task", "spatial_line", "--no-collisions", *cli)
        assert r.code == 2 and r.error_line().startswith(f"error: {cli[0]}: has no effect with --no-collisions")


def test_rolls_on_a_planar_task_are_refused():
    """A planar task's default candidates have no approach axis to turn about."""
    with pytest.raises(UsageError, match="a planar task's have none"):
        mag.evaluate("planar_3r", "bar", "paper_line", rolls=2)


def test_a_scene_is_given_as_a_path_or_a_scene(tmp_path):
    """evaluate_scene takes a scene YAML's path as mag.evaluate takes an object's: the same result as the loaded
    scene's; something else is a one-line UsageError naming both."""
    (tmp_path / "line.yaml").write_text((ROOT / "tasks" / "paper_line.yaml").read_text().replace(
        "samples: 101", "samples: 5"))
    (tmp_path / "bar.csv").write_text("rx,ry\n0.1,0.0\n-0.1,0.0\n0.2,0.01\n")
    text = (ROOT / "scenes" / "one_3r_bar.yaml").read_text()
    path = tmp_path / "one.yaml"
    path.write_text(text.replace("../objects/", f"{ROOT / 'objects'}/").replace("../robots/", f"{ROOT / 'robots'}/")
                    .replace("task: ../tasks/paper_line.yaml", "task: line.yaml\ncandidates: bar.csv"))
    by_path = evaluate_scene(str(path))
    loaded = evaluate_scene(mag.load_scene(path))
    assert np.array_equal(by_path.MAG, loaded.MAG, equal_nan=True) and len(by_path.MAG) > 0
    with pytest.raises(UsageError, match=r"scene: got int; expected a Scene or a scene YAML's path"):
        evaluate_scene(3)  # type: ignore[arg-type]
