"""Checks of the evaluation options shared by the API entry points (one-line UsageErrors)."""

from __future__ import annotations

import os
from typing import Literal, Union

import numpy as np

from mag.exceptions import UsageError

LcOption = Union[float, Literal["unit"]]
"""Characteristic length Lc in [m], or ``"unit"`` for eq. 5/6 literally (Lc = |r_p|)."""


def check_lc(lc: LcOption | str) -> LcOption:
    """Validate the characteristic length option: a positive length [m] or ``"unit"``."""
    if isinstance(lc, bool) or not isinstance(lc, (str, int, float, np.floating, np.integer)):
        raise UsageError(f"got {lc!r}; expected a positive length in m or 'unit'", field="lc")
    if isinstance(lc, str):
        if lc.strip().lower() == "unit":
            return "unit"
        try:
            lc = float(lc)
        except ValueError:
            raise UsageError(f"got {lc!r}; expected a positive length in m or 'unit'", field="lc") from None
    if not np.isfinite(lc) or lc <= 0:
        raise UsageError(f"got {lc!r}; expected a positive length in m or 'unit'", field="lc")
    return float(lc)


def check_jobs(jobs: int | None) -> int:
    """Worker processes: a positive integer, or None for every core of the machine."""
    if jobs is None:
        return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))
    if isinstance(jobs, bool) or not isinstance(jobs, int | np.integer) or jobs < 1:
        raise UsageError(f"got {jobs!r}; expected a positive number of processes (none given: one per core)",
                         field="jobs")
    return int(jobs)


def check_min_distance(value: object) -> float:
    """Validate the least distance between two arms' grasp points: finite and >= 0 [m]."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) \
            or not np.isfinite(value) or value < 0:
        raise UsageError(f"got {value!r}; expected a distance >= 0 in m", field="min_distance")
    return float(value)


def check_cap(value: object) -> int | None:
    """Validate a cap on listed tuples: None or a positive integer."""
    if value is not None and (isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1):
        raise UsageError(f"got {value!r}; expected a positive number of tuples", field="max_tuples")
    return None if value is None else int(value)


def check_effects(collisions: bool, approach: float | None, min_clearance: float | None, rolls: int | None,
                  candidates_given: bool, spatial: bool, names: tuple[str, str, str, str] = (
                      "approach", "min_clearance", "rolls", "collisions=False"), environment: str | None = None
                  ) -> None:
    """Refuse options that would do nothing rather than drop them: the approach, a least clearance and obstacles
    given besides the task's (``environment``: how the caller calls them, None when none are given) are
    collision checks (none with the collisions off), rolls turn mag's default candidates about their approach
    axis (not candidates given, nor a planar task's). ``names``: how the caller calls the approach, the least
    clearance, the rolls and the collisions turned off (the CLI's options, the API's arguments).

    Raises:
        UsageError: one of them given where it has no effect.
    """
    for value, name in ((approach, names[0]), (min_clearance, names[1]), (environment, environment)):
        if value is not None and not collisions:
            raise UsageError(f"has no effect with {names[3]}: it is checked with the collisions; expected one of "
                             "the two", field=name)
    if rolls is not None and candidates_given:
        raise UsageError("turns mag's default candidates about their approach axis; the candidates given are taken "
                         "as given: expected no rolls with them", field=names[2])
    if rolls is not None and not spatial:
        raise UsageError("turns a spatial task's default candidates about their approach axis; a planar task's have "
                         "none: expected no rolls with a planar task", field=names[2])
    if approach is not None and not spatial:
        raise UsageError("backs the tool off along its z axis, out of a planar task's plane: expected no approach "
                         "with a planar task", field=names[0])
