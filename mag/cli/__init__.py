"""The ``mag`` command line: the commands (``main``), the run guard (signals, outputs all or nothing),
output checks and ``mag inspect``.

May import: everything.
"""

from mag.cli.commands import app, main

__all__ = ["app", "main"]
