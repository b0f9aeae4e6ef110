"""One BLAS thread per work unit (mag/blas.py): numpy's OpenBLAS is limited while a unit runs in the main thread,
and the caller's setting comes back after."""

from __future__ import annotations

import dataclasses
import threading

import numpy as np
import pytest
from threadpoolctl import ThreadpoolController, threadpool_limits

import mag
from mag.blas import one_blas_thread
from mag.scoring import series


def _blas_threads() -> list[int]:
    return [lib["num_threads"] for lib in ThreadpoolController().info() if lib["user_api"] == "blas"]


def _watched_units(monkeypatch: pytest.MonkeyPatch) -> list[list[int]]:
    """The BLAS thread counts each work unit starts with, from here on."""
    seen: list[list[int]] = []
    unit = series.unit_series

    def watched(*args, **kwargs):
        seen.append(_blas_threads())
        return unit(*args, **kwargs)

    monkeypatch.setattr(series, "unit_series", watched)
    return seen


def _ur5_task() -> tuple[mag.Robot, mag.GraspObject, mag.Task]:
    return mag.load_robot("ur5"), mag.load_object("box"), dataclasses.replace(mag.load_task("spatial_line"), samples=11)


def test_a_work_unit_runs_on_one_blas_thread_and_gives_the_setting_back(monkeypatch):
    """Inside each work unit of an evaluation (jobs = 1) every BLAS library has one thread; after it, the two the
    caller set."""
    seen = _watched_units(monkeypatch)
    robot, box, task = _ur5_task()
    with threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()  # a BLAS loaded under OPENBLAS_NUM_THREADS=1 (by another test) stays at 1
        assert max(before) == 2, before
        mag.evaluate(robot, box, task, jobs=1)
        assert _blas_threads() == before
    assert seen and all(set(s) == {1} for s in seen), seen


def test_one_blas_thread_gives_the_setting_back_after_an_error():
    with threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        try:
            with one_blas_thread():
                assert set(_blas_threads()) == {1}
                np.ones((3, 3)) @ np.ones((3, 3))
                raise RuntimeError("inside")
        except RuntimeError:
            pass
        assert _blas_threads() == before


def test_units_in_other_threads_leave_the_setting_alone(monkeypatch):
    """Four threads evaluating at once (a planner's pool): their units leave the process's BLAS setting as the caller
    set it (OpenBLAS takes no new count from a thread other than the one that last set it), and it is the caller's
    after them."""
    seen = _watched_units(monkeypatch)
    robot, box, task = _ur5_task()
    with threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        threads = [threading.Thread(target=mag.evaluate, args=(robot, box, task), kwargs={"jobs": 1})
                   for _ in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert _blas_threads() == before
    assert len(seen) >= 4 and all(s == before for s in seen), (seen, before)
