"""Command-line conventions: help, version, completion, metavars, panels, ignored options, early checks, pipes."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT, error_line, run_cli

import mag
import mag.cli.commands
from mag.cli.commands import DelayedProgress


def test_short_help_and_version():
    """-h is --help at every level; --version prints the package version."""
    for args in (["-h"], ["evaluate", "-h"], ["map", "-h"]):
        result = run_cli(*args)
        assert result.exit_code == 0 and "Usage:" in result.output, args
    result = run_cli("--version")
    assert result.exit_code == 0 and result.output.strip() == f"mag {mag.__version__}"


def test_completion_is_offered():
    """Shell completion can be installed or shown."""
    text = run_cli("-h").output
    assert "--install-completion" in text and "--show-completion" in text


def test_evaluate_help_panels_and_metavars():
    """evaluate's options are grouped into panels and show PATH, NAME, X,Y,Z metavars, never <str>."""
    from typer.testing import CliRunner

    text = CliRunner().invoke(mag.cli.commands.app, ["evaluate", "-h"], env={"COLUMNS": "160"}).output
    for panel in ("Inputs", "Task", "Scoring", "Outputs", "Robot overrides", "Several arms"):
        assert f"─ {panel}" in text, panel
    for metavar in ("PATH|NAME", "PATH", "NAME|W1,W2,W3", "X,Y,Z[,R,P,Y]", "JOINT=VALUE", "NAME"):
        assert metavar in text, metavar
    assert "<str>" not in text and "<list[str]>" not in text and "<float>" not in text and "<int>" not in text
    assert "[m, deg]" in text  # units in brackets survive the help markup
    assert text.count("<bool>") == 1  # only typer's own --help; flags show no type


@pytest.mark.parametrize("args,needle", [
    (["--load-sharing", "equal"], "--load-sharing: applies only to several arms"),
    (["--max-tuples", "3"], "--max-tuples: applies only to several arms"),
    (["--scene", "scenes/one_3r_bar.yaml", "--lc", "0.5"], "--lc would be ignored"),
    (["--scene", "scenes/one_3r_bar.yaml", "--tcp", "0,0,0.1"], "--tcp would be ignored"),
    (["--scene", "scenes/one_3r_bar.yaml", "--reject-saturated"],
     "--reject-saturated: a single arm's option, not available for a scene"),
    (["--scene", "scenes/one_3r_bar.yaml", "--approach", "0.1", "--min-clearance", "0.01"],
     "--approach, --min-clearance: single-arm options, not available for a scene"),
    (["--scene", "scenes/one_3r_bar.yaml", "--environment", "x.yaml"], "--environment would be ignored"),
])
def test_ignored_options_are_errors(args, needle):
    result = run_cli("evaluate", *args)
    assert result.exit_code == 2
    assert needle in error_line(result)


def test_weights_take_effect_on_a_scene(tmp_path):
    """--weights default overrides a scene's own (kinematic) weights instead of being dropped."""
    text = (ROOT / "scenes" / "one_3r_bar.yaml").read_text().replace("../", f"{ROOT}/")
    scene = tmp_path / "kin.yaml"
    scene.write_text(text.replace("weights: default", "weights: kinematic"))
    own = run_cli("evaluate", "--scene", str(scene), "--top", "1", "--quiet")
    over = run_cli("evaluate", "--scene", str(scene), "--top", "1", "--quiet", "--weights", "default")
    assert own.exit_code == 0 and over.exit_code == 0, own.output + over.output
    assert "weights (0.25, 0.5, 0.25)" in own.output.splitlines()[0]
    assert "weights (0.33, 0.33, 0.34)" in over.output.splitlines()[0]


def test_spatial_arm_needs_a_task():
    """A spatial arm without --task is a usage error naming the bundled spatial tasks."""
    result = run_cli("evaluate", "--robot", "ur5", "--object", "objects/box.yaml")
    assert result.exit_code == 2
    line = error_line(result)
    assert "ur5 is a spatial arm" in line and "tasks/spatial_line.yaml" in line


@pytest.fixture
def no_evaluation(monkeypatch):
    def refuse(*_a, **_k):
        raise AssertionError("evaluate was called before the output paths were checked")

    monkeypatch.setattr(mag.cli.commands, "evaluate", refuse)
    monkeypatch.setattr(mag.cli.commands, "evaluate_scene", refuse)


@pytest.mark.parametrize("args,needle", [
    (["evaluate", "--plot", "/nonexistent-dir/map.png"], "--plot: directory '/nonexistent-dir' does not exist"),
    (["evaluate", "--out", "/nonexistent-dir/r.csv"], "--out: directory '/nonexistent-dir' does not exist"),
    (["evaluate", "--trace", "/nonexistent-dir/t.csv"], "--trace: directory"),
    (["evaluate", "--plot", "map.jpg"], "expected a .png, .svg or .pdf file"),
    (["map", "--out", "map.gif"], "expected a .png, .svg or .pdf file"),
    (["evaluate", "--scene", str(ROOT / "scenes" / "three_3r_bar.yaml"), "--plot", "pairs.png"],
     "--plot: a pair map needs two arms; the scene has 3"),
])
def test_output_paths_checked_before_computation(no_evaluation, args, needle):
    result = run_cli(*args)
    assert result.exit_code == 2
    assert needle in error_line(result)


def test_closed_pipe_exits_zero_quietly():
    """`mag evaluate | head -2` exits 0 with nothing on stderr."""
    cmd = f"set -o pipefail; {sys.executable} -m mag.cli evaluate --top 0 | head -2"
    proc = subprocess.run(["bash", "-c", cmd], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    assert len(proc.stdout.splitlines()) == 2


def test_a_closed_pipe_still_writes_the_files(tmp_path):
    """A reader that closes standard output at once (`mag evaluate --out r.csv --trace t.csv | true`) ends the
    printing, not the run: the files of every object are written, status 0, nothing on stderr (they were lost)."""
    proc = subprocess.Popen([sys.executable, "-m", "mag.cli", "evaluate", "--quiet", "--object", "rectangle",
                             "--object", "bar", "--out", str(tmp_path / "r.csv"), "--trace", str(tmp_path / "t.csv")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT)
    assert proc.stdout is not None
    proc.stdout.close()  # before mag prints anything: its first ranking meets a closed pipe
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0 and err == b""
    assert sorted(f.name for f in tmp_path.iterdir()) == ["r_bar.csv", "r_rectangle.csv", "t_bar.csv",
                                                          "t_rectangle.csv"]
    assert (tmp_path / "r_bar.csv").read_text().startswith("id,")
    proc = subprocess.Popen([sys.executable, "-m", "mag.cli", "evaluate", "--quiet", "--object", "rectangle", "--out",
                             "-", "--trace", str(tmp_path / "t2.csv")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            cwd=ROOT)
    assert proc.stdout is not None
    proc.stdout.close()  # --out -: the CSV meets the closed pipe when the outputs are committed
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0 and err.decode().splitlines()[-1] == f"wrote {tmp_path / 't2.csv'}"


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="no /dev/full on this system")
def test_a_full_standard_output_is_named():
    """`mag evaluate > /dev/full`: one line naming standard output (it said only 'No space left on device'),
    exit 1."""
    with open("/dev/full", "w") as full:
        proc = subprocess.run([sys.executable, "-m", "mag.cli", "evaluate", "--quiet", "--object", "rectangle"],
                              stdout=full, stderr=subprocess.PIPE, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 1
    assert proc.stderr.splitlines() == ["error: standard output: no space left on device; expected free space for "
                                        "the output"], proc.stderr


def test_progress_names_its_stage():
    """The evaluator's bar says IK while candidates are solved, then physics and scoring."""
    bar = DelayedProgress("box", stages=("IK", "physics and scoring"))
    assert bar.describe(3, 10) == "box: IK"
    assert bar.describe(10, 10) == "box: physics and scoring"
    assert DelayedProgress("paper").describe(2, 20, "fig6_l_shape_map.png") == "paper: fig6_l_shape_map.png"


def test_console_entry_point_usage_errors():
    """Through the console entry point (main), an unknown option is a usage error with no traceback."""
    proc = subprocess.run([sys.executable, "-m", "mag.cli", "evaluate", "--bogus"], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)
    assert proc.returncode == 2
    assert "No such option: --bogus" in proc.stderr and "Traceback" not in proc.stderr
    proc = subprocess.run([sys.executable, "-m", "mag.cli", "--version"], capture_output=True, text=True, cwd=ROOT,
                          timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == f"mag {mag.__version__}"


def test_no_collisions_applies_to_a_scene(tmp_path):
    """--no-collisions with --scene turns the collision and gripper checks off for every arm (it was refused as
    'would be ignored'): the two Pandas' scene says so, and keeps every tuple it has without collisions."""
    out = tmp_path / "o.csv"
    result = run_cli("evaluate", "--scene", "scenes/two_panda_box.yaml", "--no-collisions", "--quiet", "--top", "1",
                     "--out", str(out))
    assert result.exit_code == 0, result.output
    assert "note: collisions and the gripper's opening are not checked (turned off)" in result.output
