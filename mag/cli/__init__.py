"""The ``mag`` command line: the commands (``main``), the run guard (signals, outputs all or nothing),
output checks and ``mag inspect``.

May import: everything.
"""

from __future__ import annotations

import contextlib
import os
import signal
from typing import TYPE_CHECKING, Any

EARLY_SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP", "SIGQUIT")
""":data:`mag._atomic.SIGNALS`, named here so that the handlers come before any import (a test keeps the two
equal)."""

if TYPE_CHECKING:
    from mag.cli.commands import app

__all__ = ["app", "main"]

def main(argv: list[str] | None = None) -> None:
    """Console-script entry point (:func:`mag.cli.commands.main`). The signals are answered from the start:
    while the commands, Pinocchio and the rest load (about a second, before anything is written), a
    signal ends the run at once with the line and the exit code :func:`mag.cli.guard.run` gives later."""
    _exit_on_signals()
    from mag.cli.commands import main as run

    run(argv)


def _exit_on_signals() -> None:
    """Until :func:`mag.cli.guard.run` installs its own handlers: a signal prints ``interrupted`` (or
    ``interrupted (signal N)``) and exits with 130 (128 + N), no traceback."""

    def handler(signum: int, frame: object) -> None:
        text = "interrupted\n" if signum == signal.SIGINT else f"interrupted (signal {signum})\n"
        os.write(2, text.encode())
        os._exit(128 + signum)

    for name in EARLY_SIGNALS:
        sig = getattr(signal, name, None)
        if sig is not None:
            with contextlib.suppress(ValueError, OSError):  # not the main thread
                signal.signal(sig, handler)


def __getattr__(name: str) -> Any:
    """``app`` (the typer application), imported on first use."""
    if name == "app":
        from mag.cli.commands import app as typer_app

        return typer_app
    raise AttributeError(f"module 'mag.cli' has no attribute {name!r}")
