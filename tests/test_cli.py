"""The `mag` CLI on the paper case and on bad input: exit codes and one-line messages."""

from __future__ import annotations

import csv
import io
import shutil
import subprocess
import sys
import sysconfig

import pytest
from conftest import ROOT, error_line, run_cli

from mag import __version__ as mag_version
from mag.cli.commands import DelayedProgress

URDF = str(ROOT / "robots" / "planar_3r.urdf")
RECT = str(ROOT / "objects" / "rectangle.yaml")
TASK = str(ROOT / "tasks" / "paper_line.yaml")

run = run_cli


def test_paper_case_csv(tmp_path):
    """The paper case exits 0 and writes the promised columns with the COM row first in the ranking."""
    out = tmp_path / "rect.csv"
    result = run("evaluate", "--robot", URDF, "--object", RECT, "--task", TASK, "--out", str(out))
    assert result.exit_code == 0, result.output
    rows = list(csv.DictReader(out.open()))
    assert list(rows[0])[:11] == ["id", "rx", "ry", "rz", "branch", "feasible", "reason", "C", "D", "R", "MAG"]
    assert len(rows) == 170
    com = [r for r in rows if r["id"] == "85"]
    assert {r["branch"] for r in com} == {"positive", "negative"}
    ranking = result.output.splitlines()
    assert "<- COM" in ranking[2] and ranking[2].split()[1] == "85"


def test_no_options_runs_builtin_paper_case(tmp_path):
    """`mag evaluate` alone ranks the three paper objects."""
    result = run("evaluate", "--top", "3")
    assert result.exit_code == 0, result.output
    for name in ("l_shape", "rectangle", "bar"):
        assert f"{name} on planar_3r" in result.output
    assert result.output.count("<- COM") >= 3


def test_several_objects_write_one_csv_each(tmp_path):
    """With several objects, --out writes <stem>_<object>.csv per object."""
    out = tmp_path / "res.csv"
    result = run("evaluate", "--out", str(out), "--top", "1")
    assert result.exit_code == 0, result.output
    for name in ("l_shape", "rectangle", "bar"):
        assert (tmp_path / f"res_{name}.csv").stat().st_size > 0


def test_trace_csv(tmp_path):
    """--trace writes per-sample q, qd, qdd, tau, CN, D, P per candidate and branch."""
    cands = tmp_path / "c.csv"
    cands.write_text("rx,ry\n0,0\n0.2,0.1\n")
    trace = tmp_path / "trace.csv"
    result = run("evaluate", "--object", RECT, "--candidates", str(cands), "--trace", str(trace))
    assert result.exit_code == 0, result.output
    rows = list(csv.DictReader(trace.open()))
    assert len(rows) == 2 * 2 * 101
    for col in ("t", "q_joint1", "qd_joint3", "qdd_joint2", "tau_joint1", "CN", "D", "P"):
        assert col in rows[0]
    assert float(rows[0]["P"]) == 0.0 and float(rows[50]["P"]) > 0.0


def test_help_states_units():
    """`mag evaluate --help` explains every option with its unit."""
    result = run("evaluate", "--help")
    assert result.exit_code == 0
    for text in ("--robot", "--object", "--task", "--weights", "--lc", "--candidates", "--out", "--trace", "[m]"):
        assert text in result.output


@pytest.mark.parametrize("args,code,needle", [
    (["--weights", "0.5,0.5,0.5"], 2, "summing to 1"),
    (["--weights", "-0.2,0.6,0.6"], 2, "non-negative"),
    (["--lc", "-1"], 2, "positive length"),
    (["--robot", "nope.urdf"], 1, "nope.urdf: file not found"),
    (["--object", "missing.yaml"], 1, "missing.yaml: file not found; expected an existing YAML file"),
    (["--armature", "-1"], 2, "error: --armature: got -1.0; expected a finite armature >= 0"),
    (["--out", "r.xlsx"], 2, "error: --out: got 'r.xlsx'; expected a .csv, .txt, .json, .parquet or .pq file"),
    (["--trace", "t.json"], 2, "error: --trace: got 't.json'; expected a .csv or .txt file"),
    (["--plot", "-"], 2, "error: --plot: got '-'; expected a .png, .svg or .pdf file"),  # before the run
    (["--plot", "figure"], 2, "error: --plot: got 'figure'; expected a .png, .svg or .pdf file"),
    (["--lock", "nojoint=0.1"], 1, "--lock / locked_joints option: unknown joint 'nojoint'; expected one of: joint1"),
    (["--armature", "nan"], 2, "--armature: got 'nan'; expected 1 to 64 comma-separated finite numbers (kg m^2"),
    (["--armature", "0.1,abc"], 2, "--armature: got '0.1,abc'; expected 1 to 64 comma-separated finite numbers"),
])
def test_bad_options(args, code, needle):
    """Bad option values give one line and the documented exit code."""
    result = run("evaluate", "--object", RECT, *args)
    assert result.exit_code == code, result.output
    assert needle in error_line(result)


@pytest.mark.parametrize("command,option", [("evaluate", "--robot"), ("evaluate", "--task"), ("inspect", None)])
def test_directory_given_as_file(tmp_path, command, option):
    """A directory where a file is expected is named as one (not 'file not found', which sends the user looking
    for a typo)."""
    args = [command] + ([option] if option else []) + [str(tmp_path)]
    result = run(*args)
    assert result.exit_code == 1, result.output
    assert error_line(result).startswith(f"error: {tmp_path}: a directory, not a file; expected a"), error_line(result)


def _copy_arm(tmp_path, urdf_edit=None, sidecar_edit=None):
    urdf = tmp_path / "arm.urdf"
    text = (ROOT / "robots" / "planar_3r.urdf").read_text()
    urdf.write_text(urdf_edit(text) if urdf_edit else text)
    side = (ROOT / "robots" / "planar_3r.yaml").read_text()
    (tmp_path / "arm.yaml").write_text(sidecar_edit(side) if sidecar_edit else side)
    return str(urdf)


def test_malformed_urdf(tmp_path):
    """A truncated URDF names the file and the XML problem."""
    urdf = _copy_arm(tmp_path, urdf_edit=lambda t: t[: len(t) // 2])
    result = run("evaluate", "--robot", urdf, "--object", RECT)
    assert result.exit_code == 1
    assert "arm.urdf: malformed XML" in error_line(result)


def test_negative_mass(tmp_path):
    """A negative link mass names the link and the expected value."""
    urdf = _copy_arm(tmp_path, urdf_edit=lambda t: t.replace('value="6.1"', 'value="-6.1"'))
    result = run("evaluate", "--robot", urdf, "--object", RECT)
    assert result.exit_code == 1
    assert "link 'link3': mass -6.1; expected a non-negative mass in kg" in error_line(result)


def test_non_positive_definite_inertia(tmp_path):
    """A link inertia with a negative moment is rejected naming the link."""
    urdf = _copy_arm(tmp_path, urdf_edit=lambda t: t.replace('izz="0.192"', 'izz="-0.192"'))
    result = run("evaluate", "--robot", urdf, "--object", RECT)
    assert result.exit_code == 1
    assert "link 'link3'" in error_line(result) and "positive-definite" in error_line(result)


def test_unknown_ee_frame(tmp_path):
    """An unknown EE frame in the sidecar lists the valid frames."""
    urdf = _copy_arm(tmp_path, sidecar_edit=lambda t: t.replace("ee_frame: ee", "ee_frame: gripper"))
    result = run("evaluate", "--robot", urdf, "--object", RECT)
    assert result.exit_code == 1
    line = error_line(result)
    assert "arm.yaml: ee_frame: unknown frame 'gripper'; expected one of:" in line and "link3" in line


def test_malformed_sidecar(tmp_path):
    """A malformed sidecar YAML names the file."""
    urdf = _copy_arm(tmp_path, sidecar_edit=lambda t: t + "\nik: [unclosed\n")
    result = run("evaluate", "--robot", urdf, "--object", RECT)
    assert result.exit_code == 1
    assert "arm.yaml: malformed YAML" in error_line(result)


@pytest.mark.parametrize("edit,needle", [
    (lambda t: t.replace("mass: 22.27", "mass: -22.27"), "mass: got -22.27; expected a number > 0"),
    (lambda t: t.replace("izz: 3.4611", "izz: -3.4611"), "inertia.izz: got -3.4611; expected a number > 0"),
    (lambda t: t.replace("izz: 3.4611", "izz: 30.0"), "triangle inequality"),
    (lambda t: t.replace("mass: 22.27", "mass: heavy"), "mass: got 'heavy'; expected a number"),
    (lambda t: t.replace("outline:", "outlines:"), "unknown key 'outlines'; did you mean 'outline'?"),
    (lambda t: t.replace("izz: 3.4611", "izz: 3.4611, ixy: 2.0"), "inertia: principal moments"),
    (lambda t: "mass: [oops\n" + t, "malformed YAML"),
])
def test_bad_object_file(tmp_path, edit, needle):
    """Object-file errors name the file and the field."""
    f = tmp_path / "obj.yaml"
    f.write_text(edit(open(RECT).read()))
    result = run("evaluate", "--object", str(f))
    assert result.exit_code == 1
    line = error_line(result)
    assert line.startswith(f"error: {f}") and needle in line


@pytest.mark.parametrize("edit,needle", [
    (lambda t: t.replace("samples: 101", "samples: 1"), "samples: got 1; expected a number >= 2 (K uniform samples "
     "on [0, T], both ends included; at least 3 for a line that moves)"),
    (lambda t: t.replace("duration: 2.0", "duration: -2.0"), "duration: got -2.0; expected a number >= 0.001"),
    (lambda t: t.replace("gravity: [0.0, -9.81, 0.0]", "gravity: [0, -9.81]"), "gravity: got"),
])
def test_bad_task_file(tmp_path, edit, needle):
    """Task-file errors name the file and the field."""
    f = tmp_path / "task.yaml"
    f.write_text(edit(open(TASK).read()))
    result = run("evaluate", "--object", RECT, "--task", str(f))
    assert result.exit_code == 1
    assert needle in error_line(result)


def test_unreachable_task(tmp_path):
    """A task out of the arm's reach is an error naming the task, not an empty table."""
    f = tmp_path / "far.yaml"
    f.write_text(open(TASK).read().replace("[0.0, 1.0, 0.0]", "[5.0, 1.0, 0.0]").replace("[1.5, 1.0, 0.0]",
                                                                                      "[6.0, 1.0, 0.0]"))
    result = run("evaluate", "--object", RECT, "--task", str(f))
    assert result.exit_code == 1
    line = error_line(result)
    assert "far.yaml" in line and "no (candidate, branch) pair is feasible" in line and "unreachable" in line


def test_unreachable_candidates_are_rows(tmp_path):
    """Unreachable candidates are rows with feasible=false and a reason, and the run succeeds."""
    cands = tmp_path / "c.csv"
    cands.write_text("rx,ry\n0,0\n-3.0,0.0\n")
    out = tmp_path / "o.csv"
    result = run("evaluate", "--object", RECT, "--candidates", str(cands), "--out", str(out))
    assert result.exit_code == 0, result.output
    rows = [r for r in csv.DictReader(out.open()) if r["id"] == "2"]
    assert all(r["feasible"] == "false" and r["reason"].startswith("unreachable") and r["MAG"] == "" for r in rows)


def test_empty_and_wrong_header_candidates(tmp_path):
    """An empty candidate list and a wrong header are errors naming the file."""
    empty = tmp_path / "e.csv"
    empty.write_text("rx,ry\n")
    wrong = tmp_path / "w.csv"
    wrong.write_text("x,y\n0,0\n")
    for f, needle in ((empty, "empty candidate list"), (wrong, "expected 'rx,ry' or 'rx,ry,rz'")):
        result = run("evaluate", "--object", RECT, "--candidates", str(f))
        assert result.exit_code == 1
        assert str(f) in error_line(result) and needle in error_line(result)


def test_output_directory_missing_leaves_nothing(tmp_path):
    """An --out into a missing directory fails cleanly (no partial file)."""
    result = run("evaluate", "--object", RECT, "--out", str(tmp_path / "no" / "r.csv"))
    assert result.exit_code == 2
    assert "does not exist" in error_line(result)
    assert not (tmp_path / "no").exists()


def test_console_script_installed():
    """The `mag` console script is installed next to this interpreter and answers."""
    exe = shutil.which("mag", path=sysconfig.get_path("scripts"))
    assert exe is not None
    done = subprocess.run([exe, "version"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stdout.strip() == mag_version


@pytest.mark.parametrize("module", ["mag", "mag.cli"])
def test_python_dash_m_runs_the_command_line(module):
    """``python -m mag`` and ``python -m mag.cli`` are the same command line: the version, and a usage error
    (an unknown command) with exit code 2 and no traceback."""
    done = subprocess.run([sys.executable, "-m", module, "version"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stdout.strip() == mag_version
    bad = subprocess.run([sys.executable, "-m", module, "evaluat"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr


def test_progress_bar_only_on_a_terminal_after_the_delay(monkeypatch):
    """The progress bar stays off when quiet or not on a terminal, and starts after its delay on one."""
    assert not DelayedProgress("x", quiet=True).enabled
    monkeypatch.setattr("sys.stderr", io.StringIO())
    off = DelayedProgress("x")
    off(1, 2)
    assert not off.enabled and off.bar is None

    class FakeTTY(io.StringIO):
        def isatty(self) -> bool:
            return True

    monkeypatch.setattr("sys.stderr", FakeTTY())
    slow = DelayedProgress("x", delay=3600.0)
    slow(1, 10)
    assert slow.enabled and slow.bar is None  # not yet: evaluation shorter than the delay
    now = DelayedProgress("x", delay=0.0)
    now(3, 10)
    assert now.bar is not None and now.bar.tasks[0].completed == 3
    now.close()
    assert now.bar is None


def test_inspect_names_its_argument():
    """`mag inspect nope`: the robot is the command's argument (it said --robot, an option inspect has not)."""
    result = run("inspect", "nope")
    assert result.exit_code == 2 and error_line(result).startswith("error: ROBOT: unknown robot 'nope'")


@pytest.mark.parametrize("command", ["map", "view"])
def test_a_figure_without_a_suffix_is_refused_before_the_run(command, tmp_path):
    """mag map's and mag view's --out must name a figure's suffix: no suffix (CSV for mag evaluate's table) is
    refused at once, not after the evaluation."""
    result = run(command, "--object", "bar", "--out", str(tmp_path / "figure"))
    assert result.exit_code == 2 and error_line(result).startswith("error: --out: got 'figure'; expected a .png")
