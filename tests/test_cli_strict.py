"""Inputs and options that used to be taken silently, or refused late or under another name (a review of the
command line on bad input): each case is one line, naming the file and field the user wrote."""

from __future__ import annotations

import contextlib
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT, error_line, run_cli

import mag
from mag.inputs.robot import IKKind
from mag.inputs.robot_library import example_robot_data_root, resolve_named_robot
from mag.physics.ik.select import choose_ik
from mag.sweep.run import run_sweep


def _mag(*args: str) -> subprocess.CompletedProcess[str]:
    """``python -m mag ARGS`` (the console's own error handling, as a user runs it)."""
    return subprocess.run([sys.executable, "-m", "mag", *args], capture_output=True, text=True, cwd=ROOT, timeout=300)


@pytest.mark.parametrize("args, option", [
    (["evaluate", "--robot", "ur5", "--object", "box", "--task", "spatial_line", "--task", "paper_line"], "--task"),
    (["evaluate", "--collisions", "--no-collisions"], "--collisions/--no-collisions"),
    (["map", "--object", "l_shape", "--object=bar"], "--object"),
    (["sweep", "x.yaml", "-j", "1", "--jobs=2"], "--jobs/-j"),
    (["evaluate", "--ee-frame", "--robot", "--robot", "ur5", "--robot", "panda"], "--robot"),
])
def test_an_option_given_twice_is_refused(args: list[str], option: str) -> None:
    """click keeps the last of a repeated one-value option: the first was dropped unsaid (``mag map`` with two
    objects drew the second only)."""
    done = _mag(*args)
    assert done.returncode == 2, done.stderr
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert lines == [f"error: {option} given more than once; expected it once (only the last would count) "
                     f"(see: mag {args[0]} --help)"]


def test_a_flag_repeated_as_it_is_and_an_option_value_like_an_option_are_taken() -> None:
    """``--no-collisions`` twice loses nothing; ``--ee-frame --robot`` gives the frame the value ``--robot`` (a
    frame the arm has not: the loader's error, not a repeat)."""
    done = _mag("evaluate", "--robot", "ur5", "--object", "box", "--task", "spatial_line", "--no-collisions",
                "--no-collisions", "--top", "1", "--quiet")
    assert done.returncode == 0, done.stderr
    done = _mag("evaluate", "--robot", "ur5", "--object", "box", "--task", "spatial_line", "--ee-frame", "--robot")
    assert done.returncode == 1 and "unknown frame '--robot'" in done.stderr


def test_two_objects_of_one_name_are_refused_with_outputs(tmp_path: Path) -> None:
    """Two objects named alike would write one ``<stem>_<name>`` file each, the second over the first."""
    heavy = tmp_path / "heavy.yaml"
    heavy.write_text((ROOT / "objects" / "box.yaml").read_text().replace("mass: 2.0", "mass: 3.0"))
    assert "mass: 3.0" in heavy.read_text()
    result = run_cli("evaluate", "--robot", "ur5", "--task", "spatial_line", "--object", "box", "--object",
                     str(heavy), "--out", str(tmp_path / "r.csv"))
    assert result.exit_code == 2
    assert error_line(result) == (f"error: --object: box and {heavy} are both objects named 'box': with several "
                                  "objects each writes <stem>_<name> files, and the second would overwrite the "
                                  "first's; expected objects with different names")
    assert list(tmp_path.iterdir()) == [heavy]


def _panda_copy(tmp_path: Path, sidecar: str) -> Path:
    """example-robot-data's Panda URDF in ``tmp_path`` with ``sidecar`` beside it (its meshes found there)."""
    urdf, _ = resolve_named_robot("panda")
    copy = tmp_path / "panda.urdf"
    copy.write_text(urdf.read_text())
    root = example_robot_data_root()
    assert root is not None
    (tmp_path / "panda.yaml").write_text(f"package_dirs: [{root.parents[1]}]\n{sidecar}")
    return copy


HAND = ("ee_frame: panda_hand_tcp\ngripper:\n  opening: [0.0, {top}]\n  closing_axis: [0, 1, 0]\n"
        "  finger_joints: [panda_finger_joint1, panda_finger_joint2]\n")


def test_fingers_that_cannot_open_so_far_are_refused_at_load(tmp_path: Path) -> None:
    """The sidecar's opening beyond the finger joints' travel is its error when the robot is loaded (``mag
    inspect`` showed it as valid; a sweep ran its jobs to fail each)."""
    urdf = _panda_copy(tmp_path, HAND.format(top=0.9))
    refused = ("panda.yaml: gripper.opening: the fingers open to 0.9 m: finger joint 'panda_finger_joint1' would "
               "move from 0 to 0.45 m, outside its limits [0, 0.04] [m]; expected an opening of at most 0.08 m")
    with pytest.raises(mag.MagError) as info:
        mag.load_robot(urdf)
    assert str(info.value).endswith(refused)
    done = _mag("inspect", str(urdf))
    assert done.returncode == 1 and done.stderr.strip().endswith(refused)
    (tmp_path / "panda.yaml").write_text((tmp_path / "panda.yaml").read_text().replace("0.9]", "0.08]"))
    assert mag.load_robot(urdf).gripper.opening == (0.0, 0.08)  # the full travel is fine


def test_sidecar_locks_and_ik_are_named_by_the_sidecar(tmp_path: Path) -> None:
    """``locked_joints`` and ``ik`` of a sidecar are its fields: their errors named the URDF."""
    urdf = _panda_copy(tmp_path, "locked_joints: {nojoint: 0.0}\n")
    with pytest.raises(mag.MagError, match=r"panda\.yaml: locked_joints: unknown joint 'nojoint'"):
        mag.load_robot(urdf)
    urdf = _panda_copy(tmp_path, "ik: analytic_3r\n")
    with pytest.raises(mag.MagError, match=r"panda\.yaml: ik: joints \[.*\]; the analytic_3r IK expects"):
        choose_ik(mag.load_robot(urdf))
    (tmp_path / "panda.yaml").write_text(f"package_dirs: [{example_robot_data_root().parents[1]}]\n")
    robot = mag.load_robot(urdf, mag.RobotOptions(ik=IKKind.ANALYTIC_3R))  # the caller's: the option's
    with pytest.raises(mag.MagError, match=r"panda\.urdf: ik option: joints"):
        choose_ik(robot)


def test_a_sweep_robot_whose_ik_does_not_apply_is_refused_before_any_job(tmp_path: Path) -> None:
    """``ik: analytic_3r`` in a sweep's Panda entry is ``robots[0].ik`` when the file is read."""
    sweep = tmp_path / "s.yaml"
    sweep.write_text("name: s\nrobots:\n  - robot: panda\n    ik: analytic_3r\nobjects: [box]\ntasks: [spatial_line]\n")
    with pytest.raises(mag.MagError, match=r"s\.yaml: robots\[0\]\.ik: joints"):
        run_sweep(sweep, tmp_path / "out", jobs=1)
    assert not (tmp_path / "out").exists()


class _NoWorkers:
    """A pool engine that must not be opened (nothing is left to run)."""

    def __init__(self, *_: object) -> None:
        self.workers = 2

    def open(self) -> contextlib.AbstractContextManager[object]:
        raise AssertionError("a pool was started for a sweep with no job to run")

    def run(self, jobs, on_result) -> None:  # noqa: ANN001
        assert not jobs


def test_a_sweep_with_nothing_to_run_starts_no_workers(tmp_path: Path) -> None:
    """Run again once every job is done, a sweep started a pool and killed it at once (seen once: a feeder thread's
    ``Bad file descriptor`` traceback)."""
    sweep = tmp_path / "s.yaml"
    sweep.write_text("name: s\nrobots: [planar_3r]\nobjects: [bar]\ntasks: [paper_line]\n")
    first = run_sweep(sweep, tmp_path / "out", jobs=1)
    assert first.done == 1
    again = run_sweep(sweep, tmp_path / "out", jobs=2, engine_factory=_NoWorkers)
    assert again.done == 0 and again.skipped == 1 and again.failed == 0


def test_an_output_folder_error_names_the_folder() -> None:
    """``mag paper --out`` named its probe file ``nodir/.mag-probe``, and offered ``-`` for a folder."""
    result = run_cli("paper", "--out", "no_such_dir/sub")
    assert error_line(result) == ("error: --out: 'no_such_dir/sub': directory 'no_such_dir' does not exist; expected "
                                  "an existing directory")
    result = run_cli("paper", "--out", "/proc/x")
    assert error_line(result) == ("error: --out: '/proc/x' is in a device or process folder (/proc); expected a "
                                  "directory for the output files")


def test_mesh_files_that_are_folders_or_not_meshes(tmp_path: Path) -> None:
    """A folder given as a mesh file says so (it said ``not found``); a text file says it has no triangles (it said
    ``not a closed solid``)."""
    (tmp_path / "adir").mkdir()
    (tmp_path / "notes.stl").write_text("not a mesh\n")
    for name, file, said in [("d", "adir", "mesh file '.*adir' is a directory, not a file"),
                             ("t", "notes.stl", "cannot read mesh '.*notes.stl': no triangles in it")]:
        obj = tmp_path / f"{name}.yaml"
        obj.write_text(f"name: {name}\nshape: mesh\nfile: {file}\nmass: 1.0\n")
        with pytest.raises(mag.MagError, match=rf"{name}\.yaml: file: {said}"):
            mag.load_object(obj)
    with pytest.raises(mag.MagError, match=r"mesh file '.*adir' is a directory, not a file"):
        mag.load_environment([{"name": "m", "shape": "mesh", "file": str(tmp_path / "adir")}])


def test_whole_mapping_rules_name_their_field(tmp_path: Path) -> None:
    """A solid with neither mass nor density, and a line with an end and no start, name the field (they named none);
    a value that is not finite reads ``a finite number`` (it read ``a finite a number``)."""
    obj = tmp_path / "o.yaml"
    obj.write_text("name: b\nshape: box\nsize: [0.2, 0.06, 0.08]\n")
    with pytest.raises(mag.MagError, match=r"o\.yaml: mass: missing; expected mass \[kg\]"):
        mag.load_object(obj)
    task = tmp_path / "t.yaml"
    task.write_text("name: t\nspace: spatial\nend: {position: [0.5, 0.1, 0.4]}\nduration: 2.0\nsamples: 11\n"
                    "gravity: [0, 0, -9.81]\n")
    with pytest.raises(mag.MagError, match=r"t\.yaml: start: missing \(end given\); expected start and end poses"):
        mag.load_task(task)
    from mag.inputs._yaml import as_float

    with pytest.raises(mag.MagError, match=r"got inf; expected a finite number$"):
        as_float(float("inf"), tmp_path / "x.yaml", "x")


def test_a_wrong_branch_lists_the_candidates_own() -> None:
    """``mag view --id N --branch NAME`` lists candidate N's branches (it listed every candidate's)."""
    from mag.cli.commands import pick_pair

    ev = mag.evaluate(mag.load_robot("ur5"), mag.load_object("box"), mag.load_task("spatial_line"), jobs=1,
                      collisions=False)
    mine = list(dict.fromkeys(str(b) for b in ev.branches[ev.ids == 2]))
    with pytest.raises(mag.MagError) as info:
        pick_pair(ev, 2, "NOPE")
    assert str(info.value) == f"--branch: got 'NOPE'; expected one of {', '.join(mine)} (candidate 2's branches)"
