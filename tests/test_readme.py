"""The console examples of the paper's 3R arm (README and docs pages) are the current output (`...` stands for
rows left out).

Examples of general arms (the Panda) are not compared: their numbers follow the numerical IK, which changes.
"""

from __future__ import annotations

import re
import shlex

import pytest
from conftest import ROOT, run_cli

README = (ROOT / "README.md").read_text()
PAGES = README + "".join(p.read_text() for p in sorted((ROOT / "docs").glob("*.md")))
"""The README and the docs pages, whose 3R console examples are compared here."""


def _examples() -> list[tuple[str, list[str]]]:
    """(first command of a bash block, lines of the plain block right after it) for the 3R examples."""
    out = []
    for bash, text in re.findall(r"```bash\n([^`]*)```[ \t]*\n\s*```\n([^`]*)```", PAGES):
        command = bash.replace("\\\n", " ").strip().splitlines()[0].split("#")[0].strip()
        if "planar_3r" in command or "_3r_" in command:
            out.append((command, text.rstrip("\n").splitlines()))
    return out


def _matches(expected: list[str], actual: list[str]) -> bool:
    """Line-by-line equality where a line '...' (any indentation) matches any run of lines."""
    if not expected:
        return not actual
    head, rest = expected[0], expected[1:]
    if head.strip() == "...":
        return any(_matches(rest, actual[k:]) for k in range(len(actual) + 1))
    return bool(actual) and actual[0].rstrip() == head.rstrip() and _matches(rest, actual[1:])


def test_readme_has_3r_examples():
    assert len(_examples()) >= 2


@pytest.mark.parametrize("command,expected", _examples(), ids=lambda v: v if isinstance(v, str) else "")
def test_readme_console_example(command, expected, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the examples write results.csv, pairs.png, ... into the working directory
    args = shlex.split(command)
    assert args[0] == "mag"
    result = run_cli(*args[1:], "--quiet")
    assert result.exit_code == 0, result.output
    actual = result.output.rstrip("\n").splitlines()
    assert _matches(expected, actual), "\n".join(actual)


def _python_block() -> str:
    """The README's planner example: the first python block of its "From a planner" section."""
    section = README[README.index("## From a planner (Python)"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_readme_planner_example_runs_on_the_panda(tmp_path, monkeypatch):
    """The planner example is a real arm (the Panda, the UR5 in one line) and runs as written; its best
    grasp's joint path reproduces the commanded tool path by forward kinematics to 1e-9."""
    import numpy as np
    import pinocchio as pin

    code = _python_block()
    assert 'mag.load_robot("panda")' in code and 'mag.evaluate("ur5"' in code
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    best, robot = scope["best"], scope["robot"]
    assert robot.name.startswith("panda") and scope["ur5"].feasible.any()
    for qk, Mk in zip(best.q, best.ee_path, strict=True):
        pin.framesForwardKinematics(robot.model, robot.data, qk)
        assert np.abs(robot.data.oMf[robot.ee_frame_id].homogeneous - Mk).max() < 1e-9
    assert (tmp_path / "results.csv").is_file() and (tmp_path / "results.json").is_file()
    assert len(scope["ev"].to_dataframe(per_sample=True)) == len(scope["ev"]) * len(best.t)  # the comment's call
