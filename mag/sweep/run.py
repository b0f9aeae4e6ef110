"""Run a sweep into a directory: skip finished jobs, run the rest on an engine, write the index.

Layout of ``DIR``: ``results/<job_id>.parquet``, one per finished job (its keys and the ``mag evaluate
--out`` columns; a failed job's file has no rows and its error in the metadata), and ``sweep.parquet``,
the index (one row per job of the sweep file: keys, status, best grasp, MAG, wall time, error).
Every file is written whole (temporary file + rename) by the parent process only.
"""

from __future__ import annotations

import io
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mag._atomic import atomic_bytes
from mag.exceptions import UsageError
from mag.sweep.engines import make_engine
from mag.sweep.job import KEY_COLUMNS, METADATA_KEY, JobResult
from mag.sweep.spec import Job, load_sweep

INDEX_NAME = "sweep.parquet"
RESULTS_DIR = "results"
INDEX_COLUMNS = (*KEY_COLUMNS, "status", "this_run", "attempted", "best_id", "best_branch", "best_rx", "best_ry",
                 "best_rz", "MAG", "C", "D", "R", "pairs", "feasible_pairs", "wall_time_s", "error", "result")
"""Index columns. status: done, failed or pending; this_run: ran, skipped or pending."""


def require_sweep_extra() -> None:
    """Raise a :class:`UsageError` naming the extra when pyarrow or pandas is missing."""
    try:
        import pandas  # noqa: F401
        import pyarrow  # noqa: F401
    except ImportError as exc:
        raise UsageError(f"{exc.name} is not installed; expected the sweep extra: pip install 'mag[sweep]'",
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


class Progress:
    """What the runner reports to (the CLI passes a rich bar or a line log; the default is silent)."""

    def start(self, to_run: int, skipped: int) -> None:
        """``to_run`` jobs will run; ``skipped`` were found finished on disk."""

    def job(self, job: Job, result: JobResult) -> None:
        """``job`` has finished (done or failed)."""

    def close(self) -> None:
        """The run is over (or interrupted)."""


def read_record(path: Path, job_id: str) -> dict[str, Any] | None:
    """The job record stored in a result file, or None if the file is missing, unreadable or another job's."""
    import pyarrow.parquet as pq

    if not path.is_file():
        return None
    try:
        meta = pq.read_schema(path).metadata or {}
        record = json.loads(meta[METADATA_KEY])
    except (OSError, KeyError, ValueError, TypeError):
        return None
    return record if record.get("job_id") == job_id else None


def _previous_times(index: Path) -> dict[str, float]:
    import pyarrow.parquet as pq

    if not index.is_file():
        return {}
    try:
        table = pq.read_table(index, columns=["job_id", "wall_time_s"]).to_pydict()
    except (OSError, KeyError, ValueError):
        return {}
    return {j: t for j, t in zip(table["job_id"], table["wall_time_s"], strict=True) if t is not None}


def _row(job: Job, record: dict[str, Any] | None, this_run: str, wall: float | None, result: str) -> dict[str, Any]:
    record = record or {}
    row: dict[str, Any] = {"job_id": job.job_id, **job.keys(), "status": record.get("status", "pending"),
                           "this_run": this_run}
    for c in INDEX_COLUMNS[len(KEY_COLUMNS) + 2:]:
        row.setdefault(c, record.get(c))
    row["attempted"] = this_run == "ran"
    row["wall_time_s"] = wall
    row["error"] = record.get("error", "")
    row["result"] = result
    return row


def write_index(path: Path, rows: list[dict[str, Any]]) -> None:
    """Write the index Parquet (atomic)."""

    import pyarrow as pa
    import pyarrow.parquet as pq

    types = {"best_id": pa.int64(), "pairs": pa.int64(), "feasible_pairs": pa.int64(), "attempted": pa.bool_(),
             "best_branch": pa.string(), "error": pa.string(), "result": pa.string()}
    floats = {"best_rx", "best_ry", "best_rz", "MAG", "C", "D", "R", "wall_time_s"}
    schema = pa.schema([(c, pa.float64() if c in floats else types.get(c, pa.string())) for c in INDEX_COLUMNS])
    table = pa.table({c: [r.get(c) for r in rows] for c in INDEX_COLUMNS}, schema=schema)
    buf = io.BytesIO()
    pq.write_table(table, buf)
    atomic_bytes(path, buf.getvalue())


def run_sweep(sweep_file: str | Path, out: str | Path, *, jobs: int | None = None, scheduler: str | None = None,
              retry_failed: bool = False, progress: Progress | None = None,
              engine_factory: Callable[[int | None, str | None], Any] = make_engine) -> SweepRun:
    """Run every job of a sweep file that has no result in ``out`` yet; write the results and the index.

    Args:
        sweep_file: Sweep YAML.
        out: Output directory (created if missing).
        jobs: Worker processes (default: one per core).
        scheduler: A Dask scheduler address, or ``"local"`` for a LocalCluster on 127.0.0.1; None: a
            local process pool.
        retry_failed: Run again the jobs recorded as failed (by default they are skipped like done ones).
        progress: Progress reporter.
        engine_factory: Builds the engine from ``(jobs, scheduler)``.

    Returns:
        The run's counts. On Ctrl-C the finished jobs and the index are on disk and ``interrupted`` is True.

    Raises:
        InputFileError: a bad sweep file. UsageError: bad --jobs, unreachable scheduler, missing extra.
    """
    require_sweep_extra()
    sweep = load_sweep(sweep_file)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"{out} is a file; expected a directory", field="--out")
    results = out / RESULTS_DIR
    results.mkdir(parents=True, exist_ok=True)
    engine = engine_factory(jobs, scheduler)
    progress = progress or Progress()
    times = _previous_times(out / INDEX_NAME)
    rows, to_run = _plan(sweep.jobs, results, retry_failed, times)
    skipped = len(sweep.jobs) - len(to_run)
    by_id = {j.job_id: j for j in to_run}
    counts = {"done": 0, "failed": 0}

    def on_result(result: JobResult) -> None:
        job = by_id[result.job_id]
        name = ""
        if result.parquet:
            name = f"{RESULTS_DIR}/{result.job_id}.parquet"
            atomic_bytes(out / name, result.parquet)
        rows[job.job_id] = _row(job, result.record, "ran", result.wall_time_s, name)
        counts[result.status] = counts.get(result.status, 0) + 1
        progress.job(job, result)

    try:
        interrupted = _run_jobs(engine, to_run, skipped, progress, on_result)
    finally:
        write_index(out / INDEX_NAME, [rows[j.job_id] for j in sweep.jobs])
    pending = sum(1 for r in rows.values() if r["this_run"] == "pending")
    return SweepRun(total=len(sweep.jobs), done=counts["done"], failed=counts["failed"], skipped=skipped,
                    pending=pending, interrupted=interrupted, index=out / INDEX_NAME)


def _plan(jobs: tuple[Job, ...], results: Path, retry_failed: bool, times: dict[str, float]
          ) -> tuple[dict[str, dict[str, Any]], list[Job]]:
    """Index rows of every job (``skipped`` when its result is on disk, else ``pending``) and the jobs to run."""
    rows: dict[str, dict[str, Any]] = {}
    to_run: list[Job] = []
    for job in jobs:
        file = results / f"{job.job_id}.parquet"
        record = read_record(file, job.job_id)
        if record is not None and (record.get("status") == "done" or not retry_failed):
            rows[job.job_id] = _row(job, record, "skipped", times.get(job.job_id), f"{RESULTS_DIR}/{file.name}")
        else:
            rows[job.job_id] = _row(job, None, "pending", None, "")
            to_run.append(job)
    return rows, to_run


def _run_jobs(engine: Any, to_run: list[Job], skipped: int, progress: Progress,
              on_result: Callable[[JobResult], None]) -> bool:
    """Run the jobs on the engine, reporting progress; True when Ctrl-C stopped the run."""
    try:
        with engine.open():
            progress.start(len(to_run), skipped)
            try:
                engine.run(to_run, on_result)
            finally:
                progress.close()
    except KeyboardInterrupt:
        return True
    return False
