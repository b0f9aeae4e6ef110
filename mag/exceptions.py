"""Errors raised by mag for bad input (never for an infeasible grasp)."""

from __future__ import annotations

from pathlib import Path


class MagError(Exception):
    """Base class of every error mag raises for bad input.

    Attributes:
        exit_code: Exit code the CLI uses for this error (1: bad data, 2: bad usage).
    """

    exit_code: int = 1

    def __init__(self, message: str, *, source: str | Path | None = None, field: str | None = None):
        """Build a one-line message ``source: field: message``."""
        parts = [str(p) for p in (source, field) if p not in (None, "")]
        self.source = source
        self.field = field
        self.detail = message
        super().__init__(": ".join(parts + [message]))


class UsageError(MagError):
    """A command-line or API argument has a value that is not accepted."""

    exit_code = 2


class InputFileError(MagError):
    """An input file is missing, unreadable or malformed."""

    @classmethod
    def missing(cls, path: str | Path, expected: str = "") -> InputFileError:
        """The error for ``path`` not being a readable file: a directory says so, else 'file not found';
        ``expected`` (say 'a URDF file') ends the message."""
        what = "a directory, not a file" if Path(path).is_dir() else "file not found"
        return cls(f"{what}; expected {expected}" if expected else what, source=path)


class ModelError(MagError):
    """A robot model is invalid for the evaluation (bad inertia, unknown frame, ...)."""


class FrameNotFound(ModelError):
    """A frame name does not exist in the model; the message lists the valid names."""

    def __init__(self, name: str, valid: list[str], *, source: str | Path | None = None, field: str | None = None):
        """Record the missing name and the valid ones."""
        self.name = name
        self.valid = valid
        super().__init__(f"unknown frame {name!r}; expected one of: {', '.join(valid)}", source=source, field=field)


class TaskError(MagError):
    """The task cannot be evaluated (for example no candidate is reachable)."""


class BudgetError(MagError):
    """A problem would need more memory (or more items) than the budget allows; the message names the knob."""


class OutputError(MagError):
    """An output file cannot be written (permissions, read-only or full file system, not a directory, ...)."""


class IndexUsageError(UsageError, IndexError):
    """An index (a row of a result, say) is out of range or not an integer; also an :class:`IndexError`, so
    ``except IndexError`` keeps working."""


class NoFeasibleError(TaskError, ValueError):
    """Nothing feasible to choose from (``best()`` of a result without a feasible row); also a
    :class:`ValueError`, as documented, so ``except ValueError`` keeps working."""
