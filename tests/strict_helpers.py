"""Run `mag` in-process through its real entry point (mag.cli.commands.main: exit codes, one-line errors)."""

from __future__ import annotations

import contextlib
import io
import signal
from dataclasses import dataclass


@dataclass
class Run:
    """Exit code and the two streams of one `mag` run."""

    code: int
    out: str
    err: str

    def error_line(self) -> str:
        """The single non-empty stderr line (asserting there is exactly one and no traceback)."""
        lines = [ln for ln in self.err.splitlines() if ln.strip()]
        assert len(lines) == 1, self.err
        assert "Traceback" not in self.err + self.out
        return lines[0]


def run_main(*args: str) -> Run:
    """`mag ARGS` via mag.cli.commands.main, streams captured, signal handlers restored afterwards."""
    from mag.cli.commands import main

    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT)}
    out, err = io.StringIO(), io.StringIO()
    code = 0
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            main(list(args))
    except SystemExit as exc:
        code = int(exc.code or 0)
    finally:
        for s, h in saved.items():
            signal.signal(s, h)
    return Run(code, out.getvalue(), err.getvalue())
