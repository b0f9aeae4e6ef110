"""Every command and snippet of the README and the docs pages runs (issue 20).

- ``mag ...`` lines run in process (typer's runner) in a fresh folder, one folder per code block so
  that a block's commands see each other's files; a trailing ``(exit N)`` comment is the exit code
  expected, else 0.
- ``mag view`` without ``--out`` serves: it is started on a free port, its page fetched, then stopped
  with SIGINT (it must exit cleanly).
- The benchmarks run with small sizes and must print the lines the docs name; ``dask scheduler`` and
  ``dask worker`` start and stop cleanly on 127.0.0.1; ``tools/mutation.sh`` is only started (its run is
  minutes long) and stopped.
- Python blocks are executed in a fresh folder.
- Installs (``python3 -m venv``, ``pip install``) and the test command itself are what ``.ci/run`` runs.
- A command another test runs as written (``RUN_ELSEWHERE``, the 3R console examples that
  ``tests/test_readme.py`` compares line by line) runs there, once.
"""

from __future__ import annotations

import os
import re
import shlex
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest
from conftest import ROOT, run_cli

PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
INSTALL = ("python3 -m venv", ". .venv/bin/activate", "pip install", "ruff check", "mypy mag", "python -m pytest")
RUN_ELSEWHERE = {
    "mag paper --out paper_figures": "tests/test_plots.py::test_mag_paper_writes_everything (the same command)",
    **{command: "tests/test_browser_view.py::test_browser_shows_the_arm_holding_the_object (served as written, "
       "looked at in Chromium)" for command in (
           "mag view --robot panda --object objects/box.yaml --task tasks/spatial_line.yaml",
           "mag view --robot ur5 --object objects/box.yaml --task tasks/spatial_line.yaml --id 7 --branch RUN")},
}
"""Commands another test already runs as written (named here, so that each runs once)."""


def _compared_examples() -> set[str]:
    """The 3R console examples whose whole output tests/test_readme.py compares: run there."""
    import test_readme

    return {" ".join(command.split()) for command, _ in test_readme._examples()}


BENCH_ARGS = {"bench_paper.py": ["--repeat", "1"],
              "bench_arms.py": ["--candidates", "4", "--samples", "11", "--repeat", "1", "--arms", "ur5"],
              "bench_sweep.py": ["--samples", "6", "--weights", "default", "--control", "100000"]}
BENCH_LINES = {"bench_paper.py": "ratio:", "bench_arms.py": "total/floor", "bench_sweep.py": "speed-up on 2 workers:"}


def _blocks(languages: tuple[str, ...] = ("bash", "python")) -> list[tuple[str, str, str]]:
    """(page, language, body) of every block in one of ``languages``."""
    out = []
    pattern = r"```(" + "|".join(languages) + r")\n(.*?)```"
    for page in PAGES:
        for lang, body in re.findall(pattern, page.read_text(encoding="utf-8"), re.S):
            out.append((page.relative_to(ROOT).as_posix(), lang, body))
    return out


def _commands(body: str) -> list[tuple[str, int]]:
    """The block's commands (continuations joined, ``&&`` chains split, installs dropped) and exit codes."""
    out = []
    for line in body.replace("\\\n", " ").splitlines():
        code = re.search(r"\(exit (\d+)\)", line)
        command = line.split(" #")[0].strip() if not line.lstrip().startswith("#") else ""
        for part in (p.strip() for p in command.split("&&")):
            if part and not part.startswith(INSTALL):
                out.append((part, int(code.group(1)) if code else 0))
    return out


BASH = [(page, i, body) for i, (page, lang, body) in enumerate(_blocks()) if lang == "bash" and _commands(body)]
PYTHON = [(page, i, body) for i, (page, lang, body) in enumerate(_blocks()) if lang == "python"]


def test_the_pages_have_snippets():
    assert len(BASH) >= 10 and len(PYTHON) >= 2
    assert all(page.exists() for page in PAGES)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _wait_for_port(port: int, proc: subprocess.Popen, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if proc.poll() is not None:
            raise AssertionError(f"exited early with {proc.returncode}: {proc.stderr.read() if proc.stderr else ''}")
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=1):
                return
        except OSError:
            time.sleep(0.3)
    raise AssertionError(f"nothing listens on port {port} after {seconds} s")


def _stop(proc: subprocess.Popen) -> str:
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise AssertionError("did not stop within 20 s of SIGINT") from None
    return err or ""


def _env() -> dict[str, str]:
    # MAG_BENCH_REPEAT=1: the benchmarks' commands are run to check they work, not to time them (one run each)
    return {**os.environ, "MAG_BENCH_REPEAT": "1", "MPLBACKEND": "Agg",
            "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}


def _serve_view(args: list[str], cwd: Path) -> None:
    port = _free_port()
    proc = subprocess.Popen([sys.executable, "-m", "mag.cli", *args, "--port", str(port), "--quiet"], cwd=cwd,
                            env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        end, status = time.monotonic() + 90, None
        while status is None and time.monotonic() < end:  # HTTP requests only: a bare connect upsets websockets
            assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10) as page:
                    status = page.status
            except OSError:
                time.sleep(0.5)
        assert status == 200, status
    finally:
        err = _stop(proc)
    assert "Traceback" not in err, err


def _dask(command: str, cwd: Path, port: int) -> subprocess.Popen:
    words = shlex.split(command.replace("HOST_A:8786", f"127.0.0.1:{port}").replace("--port 8786", f"--port {port}"))
    env = _env()
    while words and "=" in words[0]:
        key, value = words.pop(0).split("=", 1)
        env[key] = value
    words = [w if w != "auto" else "1" for w in words]
    exe = str(Path(sys.executable).parent / words[0])
    return subprocess.Popen([exe, *words[1:], *(["--host", "127.0.0.1"] if words[1] == "scheduler" else [])],
                            cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _run_bench(command: str, cwd: Path) -> None:
    words = shlex.split(command)
    script = Path(words[1]).name
    if script == "bench_sweep.py":
        pytest.importorskip("dask")
    proc = subprocess.run([sys.executable, str(ROOT / words[1]), *words[2:], *BENCH_ARGS[script]], cwd=cwd,
                          env=_env(), capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert BENCH_LINES[script] in proc.stdout, proc.stdout


@pytest.mark.parametrize("page,index,body", BASH, ids=[f"{p}:{i}" for p, i, _ in BASH])
def test_bash_block_runs(page, index, body, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    dask_port, started = _free_port(), []
    try:
        elsewhere = _compared_examples()
        for command, code in _commands(body):
            if command in RUN_ELSEWHERE or " ".join(command.split()) in elsewhere:
                continue
            words = shlex.split(command)
            if words[0] == "mag":
                if words[1] == "view" and "--out" not in words:
                    _serve_view(words[1:], tmp_path)
                    continue
                if "--scheduler" in words:  # a sweep on a remote cluster: the cluster's start and stop is checked
                    continue
                if words[1] == "sweep":
                    pytest.importorskip("dask")
                result = run_cli(*words[1:])
                assert result.exit_code == code, f"{command}: {result.output}"
                assert "Traceback" not in result.output and "internal error" not in result.output, result.output
            elif words[0] == "python" and words[1].startswith("benchmarks/"):
                _run_bench(command, tmp_path)
            elif "dask" in words:
                pytest.importorskip("distributed")
                proc = _dask(command, tmp_path, dask_port)
                started.append(proc)
                if "scheduler" in words:
                    _wait_for_port(dask_port, proc, 60)
                else:
                    time.sleep(3)
                    assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
            elif words[0] == "tools/mutation.sh":
                proc = subprocess.Popen(["bash", str(ROOT / words[0])], cwd=ROOT, env=_env(), stdout=subprocess.PIPE,
                                        stderr=subprocess.PIPE, text=True, start_new_session=True)
                time.sleep(2)
                os.killpg(proc.pid, signal.SIGINT)
                proc.communicate(timeout=30)
            else:
                raise AssertionError(f"{page}: no rule to run {command!r}")
    finally:  # every process stopped before any verdict on one: a failed stop must not leave the others running
        errors = []
        for proc in reversed(started):
            try:
                errors.append(_stop(proc))
            except AssertionError as exc:
                errors.append(f"Traceback (not stopped): {exc}")
        for err in errors:
            assert "Traceback" not in err, err


YAML = [(page, i, body) for i, (page, lang, body) in enumerate(_blocks(("yaml",)))]


@pytest.mark.parametrize("page,index,body", YAML, ids=[f"{p}:{i}" for p, i, _ in YAML])
def test_yaml_block_loads(page, index, body, tmp_path):
    """A YAML snippet parses; a task snippet loads as a task."""
    import yaml

    import mag

    data = yaml.safe_load(body)
    assert isinstance(data, (dict, list)), body
    if isinstance(data, dict) and ("waypoints" in data or "start" in data):
        f = tmp_path / "snippet.yaml"
        f.write_text(body)
        assert mag.load_task(f).samples > 1


@pytest.mark.parametrize("page,index,body", PYTHON, ids=[f"{p}:{i}" for p, i, _ in PYTHON])
def test_python_block_runs(page, index, body, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exec(compile(body, page, "exec"), {"__name__": "__doc_snippet__"})


def _anchors(page: Path) -> set[str]:
    """GitHub-style anchors of a page's headings."""
    out = set()
    for line in page.read_text(encoding="utf-8").splitlines():
        if line.startswith("#"):
            title = line.lstrip("#").strip().lower()
            out.add(re.sub(r"[^a-z0-9 -]", "", title).replace(" ", "-"))
    return out


def test_every_link_resolves():
    """Each relative link of the README and the docs pages names a file of the repository, and its anchor a
    heading of that page."""
    broken = []
    for page in PAGES:
        for target in re.findall(r"\]\(([^)\s]+)\)", page.read_text(encoding="utf-8")):
            if target.startswith(("http://", "https://", "mailto:")):
                continue
            path, _, anchor = target.partition("#")
            file = (page.parent / path).resolve() if path else page
            if not file.exists():
                broken.append(f"{page.name}: {target}")
            elif anchor and file.suffix == ".md" and anchor not in _anchors(file):
                broken.append(f"{page.name}: {target} (no heading)")
    assert not broken, broken
