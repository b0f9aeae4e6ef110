"""Sweeps: many robots x objects x tasks x weights x bases, resumable, on local processes or Dask
(``spec``: the sweep file, ``job``: one evaluation, ``engines``: where jobs run, ``run``: the sweep,
``report``: its summary).

May import: mag.views, the entry points and everything below them.
"""

from mag.sweep.run import run_sweep

__all__ = ["run_sweep"]
