"""Run a sweep into a directory: skip the finished jobs it can verify, run the rest on an engine, keep the index.

Layout of ``DIR``: ``results/<job_id>.parquet``, one per finished job (its keys and the ``mag evaluate
--out`` columns; a failed job's file has no rows and its error in the metadata), and ``sweep.parquet``,
the index (one row per job of the sweep file: keys, status, best grasp, MAG, wall time, error, the
result file's SHA-256); the lock and the journal of finished jobs (:mod:`mag.sweep.store`). Every file
is written whole (temporary file + rename) by the parent process only. A job is skipped only when its
result file has the checksum recorded when it was written; result files of jobs that are not in the
sweep (an input file, the sweep file or the mag version changed) stop the run unless ``fresh``.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mag._atomic import atomic_bytes, os_error
from mag.exceptions import UsageError
from mag.sweep.engines import make_engine
from mag.sweep.job import KEY_COLUMNS, JobResult
from mag.sweep.spec import Job, load_sweep
from mag.sweep.store import (
    INDEX_COLUMNS,
    INDEX_NAME,
    JOURNAL_NAME,
    LOCK_NAME,
    RESULTS_DIR,
    Journal,
    clean_own_temps,
    known_rows,
    sweep_lock,
    verified,
    write_index,
)

__all__ = ["INDEX_COLUMNS", "INDEX_NAME", "RESULTS_DIR", "Progress", "SweepRun", "require_sweep_extra",
           "run_sweep", "write_index"]

STALE_MESSAGE = "inputs changed since the last run; use --fresh or another DIR"


def require_sweep_extra() -> None:
    """Raise a :class:`UsageError` naming the extra when pyarrow or pandas is missing."""
    try:
        import pandas  # noqa: F401
        import pyarrow  # noqa: F401
    except ImportError as exc:
        raise UsageError(f"{exc.name} is not installed; expected the sweep extra: pip install -e '.[sweep]' in mag's "
                         "folder",
                         field="sweep") from None


@dataclass(frozen=True)
class SweepRun:
    """Counts of one ``mag sweep`` run (``pending``: not finished because the run was interrupted)."""

    total: int
    done: int
    failed: int
    skipped: int
    pending: int
    interrupted: bool
    index: Path
    failed_before: int = 0
    """Jobs skipped as finished whose recorded result is a failure (``--retry-failed`` runs them again)."""


class Progress:
    """What the runner reports to (the CLI passes a rich bar or a line log; the default is silent)."""

    def start(self, to_run: int, skipped: int) -> None:
        """``to_run`` jobs will run; ``skipped`` were found finished on disk."""

    def job(self, job: Job, result: JobResult) -> None:
        """``job`` has finished (done or failed)."""

    def close(self) -> None:
        """The run is over (or interrupted)."""


def _row(job: Job, record: dict[str, Any] | None, this_run: str, wall: float | None, result: str,
         sha256: str | None = None) -> dict[str, Any]:
    record = record or {}
    row: dict[str, Any] = {"job_id": job.job_id, **job.keys(), "status": record.get("status", "pending"),
                           "this_run": this_run}
    for c in INDEX_COLUMNS[len(KEY_COLUMNS) + 2:]:
        row.setdefault(c, record.get(c))
    row["attempted"] = this_run == "ran"
    row["wall_time_s"] = wall
    row["error"] = record.get("error", "") or ""
    row["result"] = result
    row["sha256"] = sha256
    return row


@dataclass
class _Plan:
    """What a run will do: every job's index row (skipped or pending), the jobs to run, and the result files
    of those jobs that failed their check (removed when the jobs start)."""

    rows: dict[str, dict[str, Any]]
    to_run: list[Job]
    unverified: list[Path]


def _refuse_stale(out: Path, ids: set[str]) -> None:
    """Raise :class:`UsageError` when ``DIR/results`` holds results of jobs that are not in the sweep."""
    results = out / RESULTS_DIR
    if not results.is_dir():
        return
    stale = sorted(p.name for p in results.iterdir()
                   if p.suffix == ".parquet" and not p.name.startswith((".", "_")) and p.stem not in ids)
    if stale:
        raise UsageError(f"{STALE_MESSAGE} ({len(stale)} result file(s) in {results} are of jobs not in this "
                         f"sweep, e.g. {stale[0]}: an input file, the sweep file or the mag version changed)",
                         source=out)


def _plan(jobs: tuple[Job, ...], out: Path, retry_failed: bool, fresh: bool) -> _Plan:
    """Skip a job when its recorded result file is on disk with its checksum (and it is done, or failed
    without ``retry_failed``); every other job is pending."""
    if not fresh:
        _refuse_stale(out, {j.job_id for j in jobs})
    known = {} if fresh else known_rows(out)[1]
    plan = _Plan({}, [], [])
    for job in jobs:
        row = known.get(job.job_id)
        status = None if row is None else row.get("status")
        if row is not None and (status == "done" or (status == "failed" and not retry_failed)) \
                and verified(out, row):
            plan.rows[job.job_id] = _row(job, row, "skipped", row.get("wall_time_s"), row["result"], row["sha256"])
            continue
        plan.rows[job.job_id] = _row(job, None, "pending", None, "")
        plan.to_run.append(job)
        file = out / RESULTS_DIR / f"{job.job_id}.parquet"
        if os.path.lexists(file):
            plan.unverified.append(file)
    return plan


@dataclass
class _Run:
    """A run in progress: once :meth:`begin` has run, the directory holds the results folder, the index
    (finished rows and pending ones) and the journal, to which :meth:`on_result` appends."""

    out: Path
    order: list[str]
    plan: _Plan
    progress: Progress
    fresh: bool
    by_id: dict[str, Job] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=lambda: {"done": 0, "failed": 0})
    journal: Journal | None = None

    def begin(self) -> None:
        """Clear what must go (``fresh``: every previous result; else the files that failed their check),
        write the index with the pending rows, start the journal."""
        results = self.out / RESULTS_DIR
        results.mkdir(exist_ok=True)
        clean_own_temps(self.out)
        doomed = list(self.plan.unverified)
        if self.fresh:
            doomed += [p for p in results.glob("*.parquet") if not p.name.startswith((".", "_"))]
            doomed += [self.out / INDEX_NAME, self.out / JOURNAL_NAME]
        for path in doomed:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(path)
        self.by_id = {j.job_id: j for j in self.plan.to_run}
        write_index(self.out / INDEX_NAME, self.index_rows())
        self.journal = Journal(self.out)

    def index_rows(self) -> list[dict[str, Any]]:
        """The index rows in sweep-file order."""
        return [self.plan.rows[j] for j in self.order]

    def on_result(self, result: JobResult) -> None:
        """Journal the job (with its file's checksum), then write its result file."""
        assert self.journal is not None
        job = self.by_id[result.job_id]
        name = f"{RESULTS_DIR}/{result.job_id}.parquet" if result.parquet else ""
        sha = hashlib.sha256(result.parquet).hexdigest() if result.parquet else None
        row = _row(job, result.record, "ran", result.wall_time_s, name, sha)
        self.journal.append(row)
        if result.parquet:
            atomic_bytes(self.out / name, result.parquet)
        self.plan.rows[job.job_id] = row
        self.counts[result.status] = self.counts.get(result.status, 0) + 1
        self.progress.job(job, result)

    def end(self) -> None:
        """Fold the journal into the index (the journal goes only once the index is written)."""
        assert self.journal is not None
        folded = False
        try:
            write_index(self.out / INDEX_NAME, self.index_rows())
            folded = True
        finally:
            self.journal.close(folded)


def _make_dir(out: Path) -> Path | None:
    """Create ``out`` (and missing parents); the top-most directory created, None if ``out`` existed."""
    if out.exists() and not out.is_dir():
        raise UsageError(f"{out} is a file; expected a directory", field="--out")
    missing = None
    p = out.absolute()
    while not p.exists():
        missing, p = p, p.parent
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(os_error(exc, out).detail, source=out) from None
    return missing


def _undo(out: Path, created: Path | None, had: set[str]) -> None:
    """A run that failed before its jobs started: remove the lock file, results folder and directories it
    created (``had``: the names of ``out`` that existed before the run)."""
    if LOCK_NAME not in had:
        with contextlib.suppress(OSError):
            os.unlink(out / LOCK_NAME)
    if RESULTS_DIR not in had:
        with contextlib.suppress(OSError):
            os.rmdir(out / RESULTS_DIR)
    if created is None:
        return
    p = out.absolute()
    while True:
        with contextlib.suppress(OSError):
            os.rmdir(p)
        if p == created or p == p.parent:
            break
        p = p.parent


def run_sweep(sweep_file: str | Path, out: str | Path, *, jobs: int | None = None, scheduler: str | None = None,
              retry_failed: bool = False, fresh: bool = False, progress: Progress | None = None,
              engine_factory: Callable[[int | None, str | None], Any] = make_engine) -> SweepRun:
    """Run every job of a sweep file that has no verified result in ``out`` yet; write the results and the index.

    Args:
        sweep_file: Sweep YAML.
        out: Output directory (created if missing; removed again when the run fails before its jobs start).
        jobs: Worker processes (default: one per core).
        scheduler: A Dask scheduler address, or ``"local"`` for a LocalCluster on 127.0.0.1; None: a
            local process pool.
        retry_failed: Run again the jobs recorded as failed (by default they are skipped like done ones).
        fresh: Delete the previous results and index of ``out`` first (once the engine is up) and run every job.
        progress: Progress reporter.
        engine_factory: Builds the engine from ``(jobs, scheduler)``.

    Returns:
        The run's counts. On Ctrl-C the finished jobs and the index are on disk and ``interrupted`` is True.

    Raises:
        InputFileError: a bad sweep file. UsageError: bad --jobs, unreachable scheduler, missing extra,
            another sweep running on ``out``, results of jobs not in the sweep (without ``fresh``).
    """
    require_sweep_extra()
    sweep = load_sweep(sweep_file)
    out = Path(out)
    created = _make_dir(out)
    had = {n for n in (LOCK_NAME, RESULTS_DIR) if os.path.lexists(out / n)}
    run: _Run | None = None
    with contextlib.ExitStack() as stack:
        try:
            stack.enter_context(sweep_lock(out))
            plan = _plan(sweep.jobs, out, retry_failed, fresh)
            run = _Run(out, [j.job_id for j in sweep.jobs], plan, progress or Progress(), fresh)
            interrupted = _run_jobs(engine_factory(_workers(jobs, len(plan.to_run)), scheduler), run)
        except BaseException:
            if run is None or run.journal is None:
                _undo(out, created, had)  # under the lock: nothing of this run is left
            raise
        finally:
            if run is not None and run.journal is not None:
                run.end()
    rows = run.index_rows()
    return SweepRun(total=len(sweep.jobs), done=run.counts["done"], failed=run.counts["failed"],
                    skipped=len(sweep.jobs) - len(plan.to_run),
                    pending=sum(1 for r in rows if r["this_run"] == "pending"), interrupted=interrupted,
                    index=out / INDEX_NAME,
                    failed_before=sum(1 for r in rows if r["this_run"] == "skipped" and r["status"] == "failed"))


def _workers(jobs: int | None, to_run: int) -> int | None:
    """The workers to start for ``to_run`` jobs with ``--jobs`` (None: one per core): no more than the jobs (a
    1-job sweep with --jobs 200 started 200 processes, and --jobs 100000 never got to its job); a bad value is
    left for the engine to refuse."""
    workers = jobs if jobs is not None else (os.cpu_count() or 1)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        return jobs
    return min(workers, max(1, to_run))


def _run_jobs(engine: Any, run: _Run) -> bool:
    """Run the jobs on the engine, reporting progress; True when Ctrl-C stopped the run after it began."""
    try:
        with engine.open() if run.plan.to_run else contextlib.nullcontext():  # no workers for nothing to run
            run.begin()
            run.progress.start(len(run.plan.to_run), len(run.order) - len(run.plan.to_run))
            try:
                engine.run(run.plan.to_run, run.on_result)
            finally:
                run.progress.close()
    except KeyboardInterrupt:
        if run.journal is None:
            raise
        return True
    return False
