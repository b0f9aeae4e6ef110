"""The command line's error handling and output safety, kept out of :mod:`mag.cli.commands`.

Exit codes: 0 success, 1 bad data (a :class:`~mag.exceptions.MagError` of an input file, a model,
a task, a budget or an output write), 2 bad usage (options, output paths), 130 interrupted
(Ctrl-C), 128 + N on signal N (SIGTERM, SIGHUP, SIGQUIT). Every failure is one line on stderr. A
reader that closes the pipe (``mag evaluate | head -2``) ends what is printed quietly, with status 0; the
run's files are still written.
"""

from __future__ import annotations

import contextlib
import multiprocessing.util
import os
import signal
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import typer

from mag._atomic import (
    Interrupted,
    cleanup_all,
    install_signal_cleanup,
    os_error,
    raise_pending,
    regular_target,
    silence_stdout,
    transaction,
)
from mag.budget import DEFAULT_FRACTION, memory_limit
from mag.cli.outputs import check_output_dir, check_outputs, derived
from mag.exceptions import MagError, UsageError
from mag.inputs.robot import sidecar_path

__all__ = ["MAX_MEMORY_HELP", "all_or_nothing", "budget", "check_output_dir", "check_run_outputs", "check_top",
           "derived", "echo", "echo_written", "os_errors", "robot_inputs", "run", "scene_inputs"]

MAX_MEMORY_HELP = (f"Memory budget, e.g. 2G or 500M; a run whose estimate exceeds it stops before computing. "
                   f"Default: {DEFAULT_FRACTION:.0%} of the machine's memory.")


def budget(max_memory: str | None) -> contextlib.AbstractContextManager[int]:
    """The memory budget of ``--max-memory`` for the enclosed work."""
    return memory_limit(max_memory)


def check_top(top: int) -> None:
    """``--top`` must be >= 0 (0: all rows)."""
    if top < 0:
        raise UsageError(f"got {top}; expected 0 (all) or a positive number of rows", field="--top")


def robot_inputs(robot: Any) -> list[Path | None]:
    """The URDF of a loaded robot and its sidecar (when present)."""

    src = getattr(robot, "source", None)
    return [src, sidecar_path(src)] if src is not None else []


def scene_inputs(scene: Any) -> list[Path | None]:
    """Every file a loaded scene read: the scene, its object, task and robots."""
    files: list[Path | None] = [scene.source, scene.object.source, scene.task.source]
    for arm in scene.arms:
        files += robot_inputs(arm.robot)
    return files


def _not_special(path: Path, option: str) -> None:
    """Name the given path, not the per-object names derived from it, when it is a device, FIFO,
    socket or directory (``--out /dev/full`` with several objects)."""
    p = Path(path)
    special = str(os.path.abspath(p)).startswith(("/dev/", "/proc/")) or (p.exists() and not p.is_file())
    if special:
        regular_target(p)  # raises the one-line usage error naming ``path``


def _refuse_repeats(group: Any, args: list[str], cx: Any) -> None:  # noqa: ANN401 - click's types
    """Raise click's UsageError when an option of the command in ``args`` that takes one value is given more than
    once, or a flag with its ``--no-`` form as well: click would keep the last and drop the others unsaid (a flag
    repeated as it is loses nothing). A value-taking option's value is skipped, whatever it looks like."""
    name = next((a for a in args if not a.startswith("-")), None)
    command = getattr(group, "commands", {}).get(name) if name is not None else None
    if command is None or name is None:
        return
    owners = {opt: param for param in command.params if not param.is_eager
              for opt in (*param.opts, *getattr(param, "secondary_opts", ()))}
    seen: dict[str, set[str]] = {}
    tokens = iter(args[args.index(name) + 1:])
    for token in tokens:
        if token == "--":
            break
        opt = token.split("=", 1)[0] if token.startswith("--") else token[:2] if token.startswith("-") else None
        param = owners.get(opt) if opt else None
        if param is None or opt is None:
            continue
        flag = bool(getattr(param, "is_flag", False))
        if not flag and "=" not in token and not (opt != token and not token.startswith("--")):
            next(tokens, None)  # its value
        if getattr(param, "multiple", False) or getattr(param, "count", False):
            continue
        forms = seen.setdefault(param.name, set())
        if (flag and forms and opt not in forms) or (not flag and forms):
            shown = "/".join((*param.opts, *param.secondary_opts))
            raise cx.UsageError(f"{shown} given more than once; expected it once (only the last would count)",
                                ctx=command.context_class(command, info_name=f"mag {name}"))
        forms.add(opt)


def check_run_outputs(options: dict[str, Path | None], names: list[str], several: bool,
                      inputs: Iterable[str | Path | None]) -> bool:
    """Check the outputs of a run (one file per object name when ``several``); True when one is ``-``."""
    outputs: dict[str, list[Path | None]] = {}
    for option, path in options.items():
        if path is not None and several and str(path) == "-":
            raise UsageError("- with several objects would mix their files; expected a file path", field=option)
        if path is not None and several:
            _not_special(path, option)
        outputs[option] = [derived(path, n, several) for n in names] if several and names else [path]
    return check_outputs(outputs, inputs)


@contextlib.contextmanager
def all_or_nothing() -> Iterator[None]:
    """Every output written in the block is committed when it succeeds, none when it fails."""
    with transaction():
        yield


@contextlib.contextmanager
def folder_of_the_run(path: Path) -> Iterator[None]:
    """A run that fails in the block (an error, Ctrl-C, a signal) removes the folder ``path`` when the run created
    it and it is empty (its files are rolled back by :func:`all_or_nothing`): a failed run leaves no folder it
    created behind; one that was there stays."""
    existed = os.path.lexists(path)
    try:
        yield
    except BaseException:
        if not existed:
            with contextlib.suppress(OSError):
                os.rmdir(path)
        raise


@contextlib.contextmanager
def os_errors(path: Path) -> Iterator[None]:
    """Turn an ``OSError`` raised in the block into a one-line :class:`~mag.exceptions.OutputError`."""
    try:
        yield
    except OSError as exc:
        raise os_error(exc, getattr(exc, "filename", None) or path) from None


def echo_written(lines: list[str], to_err: bool) -> None:
    """Print the ``wrote FILE`` lines once the outputs are committed (stderr when stdout carries data)."""

    for line in lines:
        if line != "wrote -":
            echo(line, err=to_err)


def echo(text: str, err: bool = False) -> None:
    """Print ``text`` (a ranking, a note) as ``typer.echo`` does; a reader that closed standard output
    (``mag evaluate --out r.csv | head -2``) ends what is printed there, not the run: its files are still
    written, and it ends with status 0."""
    try:
        typer.echo(text, err=err)
    except BrokenPipeError:
        if err:
            raise
        _quiet_pipe()
    except OSError as exc:  # standard output on a full disk, /dev/full, ...: named as such
        if err:
            raise
        raise os_error(exc, "standard output") from None


def _one_line(text: str) -> str:
    return " ".join(part.strip() for part in str(text).splitlines() if part.strip())


def _quiet_pipe() -> int:
    """The reader closed the pipe: drop what is left of stdout (status 0, nothing on stderr)."""
    silence_stdout()
    return 0


API_OPTIONS = {"jobs": "--jobs", "max_tuples": "--max-tuples", "weights": "--weights", "lc": "--lc",
               "approach": "--approach", "min_clearance": "--min-clearance", "min_distance": "--min-distance",
               "rolls": "--rolls", "robot": "--robot", "load_sharing": "--load-sharing", "top": "--top"}
"""The options whose checks, shared with the API, name the API's argument: the CLI says the option instead."""

OPTION_FIELDS = {"ik option": "--ik"}
"""The fields of a robot's own errors that, from the CLI, can only come from an option (the robot's ``ik option``,
:attr:`mag.inputs.robot.Robot.ik_field`, is ``--ik``): the CLI says the option instead of the robot's file."""


def error_text(exc: MagError) -> str:
    """The one line the CLI prints for ``exc`` (after ``error: ``), naming the option where the check is the API's."""
    option = OPTION_FIELDS.get(exc.field or "") or (API_OPTIONS.get(exc.field or "") if exc.source is None else None)
    return _one_line(f"{option}: {exc.detail}" if option else str(exc))


def _leave_now(code: int) -> None:
    """End an interrupted run at once with ``code``: the stack has unwound (its ``finally`` blocks removed the
    temporary files), so skip the interpreter's shutdown, where a process pool's threads, stopped mid-message
    (:func:`mag._atomic.stop_pool`), could print a stray traceback, and a large figure could take a minute to
    free."""
    cleanup_all()
    with contextlib.suppress(Exception):  # unlink multiprocessing's named semaphores (a Dask cluster's), as an exit
        # does (left, the resource tracker warns of them on stderr): the finalizers of priority >= 0, no joins
        multiprocessing.util._run_finalizers(0)  # type: ignore[attr-defined]
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(code)


def run(app: Any, argv: list[str] | None = None) -> None:
    """Run the typer ``app`` and exit with mag's codes and one-line messages (see the module docstring)."""

    cx: Any
    try:  # typer >= 0.20 vendors click as typer._click; older releases use click itself
        from typer._click import exceptions as cx
    except ImportError:  # pragma: no cover - depends on the typer release
        from click import exceptions as cx
    abort = getattr(typer.exceptions, "Abort", None) or getattr(cx, "Abort")  # noqa: B009

    install_signal_cleanup()
    command = typer.main.get_command(app)
    code = 0
    try:
        _refuse_repeats(command, list(sys.argv[1:] if argv is None else argv), cx)
        rv = command.main(args=argv, prog_name="mag", standalone_mode=False)
        raise_pending()  # a signal whose Interrupted Python swallowed (in a finalizer) still ends the run so
        code = rv if isinstance(rv, int) else 0
    except (abort, KeyboardInterrupt):
        print("interrupted", file=sys.stderr)
        code = 130
    except Interrupted as exc:
        print("interrupted" if exc.signum == signal.SIGINT else f"interrupted (signal {exc.signum})",
              file=sys.stderr)
        _leave_now(128 + exc.signum)
    except cx.NoArgsIsHelpError as exc:
        print(exc.ctx.get_help() if exc.ctx else str(exc), file=sys.stderr)
        code = 2
    except cx.UsageError as exc:
        where = f" (see: {exc.ctx.command_path} --help)" if exc.ctx is not None else ""
        print(f"error: {_one_line(exc.format_message())}{where}", file=sys.stderr)
        code = 2
    except cx.ClickException as exc:
        print(f"error: {_one_line(exc.format_message())}", file=sys.stderr)
        code = exc.exit_code or 1
    except MagError as exc:
        print(f"error: {error_text(exc)}", file=sys.stderr)
        code = exc.exit_code
    except MemoryError:
        print("error: out of memory; expected a smaller problem (or a lower --max-memory to stop earlier)",
              file=sys.stderr)
        code = 1
    except BrokenPipeError:
        code = _quiet_pipe()
    except SystemExit as exc:
        # click answers EPIPE by wrapping stdout in its PacifyFlushWrapper and exiting with 1
        if exc.code == 1 and type(sys.stdout).__name__ == "PacifyFlushWrapper":
            code = _quiet_pipe()
        else:
            raise
    except OSError as exc:  # an input that cannot be read, found late
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        print(f"error: {where}{exc.strerror or exc}; expected a readable input and a writable output",
              file=sys.stderr)
        code = 1
    except Exception as exc:  # last resort: one line, never a traceback
        print(f"error: internal error ({type(exc).__name__}: {_one_line(str(exc))[:300]}); please report it",
              file=sys.stderr)
        code = 1
    sys.exit(code)
