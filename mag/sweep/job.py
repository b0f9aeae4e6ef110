"""Run one sweep job in a worker: evaluate, build its table, return it as Parquet bytes (no disk writes).

The worker returns the bytes and the parent writes them, so a job's result reaches ``DIR`` the same
way from a local process or from a Dask worker on another host.
"""

from __future__ import annotations

import io
import json
import time
import traceback
from dataclasses import dataclass

import mag
from mag.evaluate import evaluate
from mag.exceptions import MagError
from mag.inputs.robot import load_robot_by_name_or_path
from mag.results.evaluation import RESULT_COLUMNS, Evaluation
from mag.scoring.terms import rank_feasible
from mag.sweep.spec import Job, file_digest

KEY_COLUMNS = ("job_id", "robot", "object", "task", "weights", "base", "lc")
JOB_COLUMNS = (*KEY_COLUMNS, *RESULT_COLUMNS)
"""Columns of a job's result file: its keys, then the ``mag evaluate --out`` columns."""
METADATA_KEY = b"mag.job"
"""Parquet schema-metadata key holding the job record (JSON) in each result file."""


@dataclass(frozen=True)
class JobResult:
    """What a worker sends back for one job.

    Attributes:
        job_id: The job's id. status: ``done`` or ``failed``.
        record: Index fields: status, error, best grasp, MAG, counts (also in the file's metadata).
        parquet: The result file's bytes (for failed jobs an empty table carrying the error); they hold
            no timing, so the same job gives the same bytes on every engine.
        wall_time_s: Time the worker spent on the job [s].
    """

    job_id: str
    status: str
    record: dict[str, object]
    parquet: bytes
    wall_time_s: float


def _table_columns(job: Job, ev: Evaluation) -> dict[str, object]:
    """The job's keys, then the ``--out`` columns from :meth:`Evaluation.row`, one list per column."""
    n = len(ev.ids)
    rows = [ev.row(i) for i in range(n)]
    cols: dict[str, object] = {"job_id": [job.job_id] * n}
    cols.update({k: [v] * n for k, v in job.keys().items()})
    cols.update({c: [r[c] for r in rows] for c in RESULT_COLUMNS})
    return cols


def _schema():
    import pyarrow as pa

    types = {"id": pa.int64(), "branch": pa.string(), "reason": pa.string(), "feasible": pa.bool_(),
             "saturated": pa.bool_(), "is_com": pa.bool_()}
    return pa.schema([(c, pa.string() if c in KEY_COLUMNS else types.get(c, pa.float64())) for c in JOB_COLUMNS])


def to_parquet(columns: dict[str, object] | None, record: dict[str, object]) -> bytes:
    """Parquet bytes of a job table (None: no rows) with ``record`` as JSON schema metadata."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema = _schema().with_metadata({METADATA_KEY: json.dumps(record, sort_keys=True).encode("utf-8")})
    table = schema.empty_table() if columns is None else pa.table(columns, schema=schema)
    buf = io.BytesIO()
    pq.write_table(table, buf, compression="zstd")
    return buf.getvalue()


def _best(ev: Evaluation) -> dict[str, object]:
    ranked = rank_feasible(ev.feasible, ev.MAG)
    out: dict[str, object] = {"pairs": int(len(ev.ids)), "feasible_pairs": int(ranked.size)}
    if ranked.size:
        i = int(ranked[0])
        out.update({"best_id": int(ev.ids[i]), "best_branch": str(ev.branches[i]),
                    "best_rx": float(ev.r_p[i, 0]), "best_ry": float(ev.r_p[i, 1]), "best_rz": float(ev.r_p[i, 2]),
                    "MAG": float(ev.MAG[i]), "C": float(ev.C[i]), "D": float(ev.D[i]), "R": float(ev.R[i])})
    return out


def evaluate_job(job: Job) -> Evaluation:
    """Load the job's inputs (checking they still hash as when the sweep was planned) and evaluate."""
    for path, digest in job.digests:
        try:
            now = file_digest(path)
        except OSError as exc:
            raise MagError(f"cannot read on this worker: {exc}; expected the sweep's input files at the same "
                           "paths on every host", source=path) from None
        if now != digest:
            raise MagError("changed since the sweep was planned; expected the same file (run the sweep again)",
                           source=path)
    robot = load_robot_by_name_or_path(job.robot_spec, job.robot_options)
    return evaluate(robot, job.object_path, job.task_path, weights=job.weights_value, lc=job.lc_value,
                    reject_saturated=job.reject_saturated)


def run_job(job: Job) -> JobResult:
    """Evaluate one job; bad input and unexpected exceptions become a ``failed`` result, never a raise."""

    start = time.perf_counter()
    base: dict[str, object] = {"job_id": job.job_id, "mag_version": mag.__version__, **job.keys()}
    try:
        ev = evaluate_job(job)
        columns = _table_columns(job, ev)
        record = {**base, "status": "done", "error": "", **_best(ev)}
    except MagError as exc:
        columns, record = None, {**base, "status": "failed", "error": str(exc)}
    except Exception as exc:  # noqa: BLE001 - a sweep records every job's failure and goes on
        last = traceback.extract_tb(exc.__traceback__)[-1]
        columns = None
        record = {**base, "status": "failed",
                  "error": f"{type(exc).__name__}: {exc} (at {last.filename}:{last.lineno})"}
    data = to_parquet(columns, record)
    return JobResult(job.job_id, str(record["status"]), record, data, time.perf_counter() - start)
