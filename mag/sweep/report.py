"""Sweep progress (a rich bar on a terminal, one line per job otherwise) and ``mag sweep --summary``."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any, TextIO

from mag.exceptions import InputFileError
from mag.sweep.job import JobResult
from mag.sweep.run import Progress, require_sweep_extra
from mag.sweep.spec import Job
from mag.sweep.store import INDEX_COLUMNS, INDEX_NAME, known_rows, verified


def _describe(job: Job) -> str:
    return " ".join(f"{k}={v}" for k, v in job.keys().items())


class LineProgress(Progress):
    """One line per finished job on ``stream``: ``[n/N] done|failed id keys MAG=... s``."""

    def __init__(self, stream: TextIO | None = None) -> None:
        """Log to ``stream`` (default stderr)."""
        self.stream = stream or sys.stderr
        self.n = 0
        self.total = 0

    def start(self, to_run: int, skipped: int) -> None:
        """Say how many jobs run and how many are skipped."""
        self.total = to_run
        print(f"sweep: {to_run} jobs to run, {skipped} skipped (already in the output)", file=self.stream, flush=True)

    def job(self, job: Job, result: JobResult) -> None:
        """Log the finished job."""
        self.n += 1
        rec = result.record
        what = f"MAG={rec['MAG']:.4f} best id {rec['best_id']} {rec['best_branch']}" if "MAG" in rec else \
            f"error: {rec.get('error', '')}"
        print(f"[{self.n}/{self.total}] {result.status:<6} {job.job_id} {_describe(job)} {what} "
              f"({result.wall_time_s:.2f} s)", file=self.stream, flush=True)


class BarProgress(Progress):
    """A rich progress bar on stderr: done, failed, skipped and ETA."""

    def __init__(self) -> None:
        """Nothing is drawn until :meth:`start`."""
        self.bar: Any = None
        self.counts = {"done": 0, "failed": 0}
        self.skipped = 0

    def _text(self) -> str:
        return f"done {self.counts['done']}  failed {self.counts['failed']}  skipped {self.skipped}"

    def start(self, to_run: int, skipped: int) -> None:
        """Draw the bar over the jobs that run."""
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        self.skipped = skipped
        self.bar = Progress(TextColumn("sweep"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.description}"),
                            TextColumn("ETA"), TimeRemainingColumn(), console=Console(stderr=True))
        self.bar.start()
        self.task = self.bar.add_task(self._text(), total=to_run)

    def job(self, job: Job, result: JobResult) -> None:
        """Advance the bar."""
        self.counts[result.status] = self.counts.get(result.status, 0) + 1
        self.bar.update(self.task, advance=1, description=self._text())

    def close(self) -> None:
        """Stop drawing."""
        if self.bar is not None:
            self.bar.stop()
            self.bar = None


def make_progress(quiet: bool = False) -> Progress:
    """A bar on a terminal, a line log otherwise, nothing when quiet."""
    if quiet:
        return Progress()
    return BarProgress() if sys.stderr.isatty() else LineProgress()


def _fmt(v: Any, spec: str) -> str:
    try:
        if v is None or v != v:  # None or NaN
            return "-"
    except TypeError:
        return str(v)
    return format(v, spec)


def _text(v: Any) -> str:
    return "-" if v is None or (isinstance(v, float) and v != v) else str(v)


DAMAGED = "result file missing or not as written (checksum); the next run of the sweep does the job again"


def checked_rows(out: Path) -> list[dict[str, Any]]:
    """The index rows with the journal's later entries (the jobs a killed run finished), each result file
    checked against its checksum: a job whose file fails the check is shown ``pending`` with :data:`DAMAGED`."""
    rows, latest = known_rows(out, strict=True)
    checked = []
    for row in rows or []:
        row = latest.get(row["job_id"], row)
        if row.get("status") in ("done", "failed") and row.get("result") and \
                not verified(out, row, readable_without_checksum=True):
            row = {**row, "status": "pending", "error": DAMAGED}
        checked.append(row)
    return checked


def summary(out: str | Path, width: int = 60) -> str:
    """The best combination per object and a table of every job, from ``DIR/sweep.parquet``.

    MAG is normalised within each job (D and R over that job's pairs), so the "best" across robots,
    tasks and weights compares each job's own best grasp.
    """
    require_sweep_extra()
    import pandas as pd

    index = Path(out) / INDEX_NAME
    if not index.is_file():
        raise InputFileError("no sweep index here; expected the --out directory of a `mag sweep` run", source=index)
    df = pd.DataFrame(checked_rows(Path(out)), columns=list(INDEX_COLUMNS))
    counts = df["status"].value_counts()
    lines = [f"{index}: {len(df)} jobs: {counts.get('done', 0)} done, {counts.get('failed', 0)} failed, "
             f"{counts.get('pending', 0)} pending", "", "best combination per object (highest MAG):"]
    keys = ["robot", "task", "weights", "base", "lc"]
    done = df[(df["status"] == "done") & df["MAG"].notna()]
    if done.empty:
        lines.append("  (no finished job)")
    for obj, group in done.groupby("object", sort=False):
        best = group.loc[group["MAG"].idxmax()]
        where = " ".join(f"{k}={best[k]}" for k in keys)
        point = f"({best['best_rx']:.4f}, {best['best_ry']:.4f}, {best['best_rz']:.4f}) m"
        lines.append(f"  {obj}: {where}: grasp id {int(best['best_id'])} {point}, branch {best['best_branch']}, "
                     f"MAG {best['MAG']:.4f}")
    cols = [("job_id", 16), ("robot", 12), ("object", 10), ("task", 12), ("weights", 9), ("base", 8), ("lc", 5),
            ("status", 7)]
    head = " ".join(f"{c:<{w}}" for c, w in cols) + f" {'best':>5} {'branch':<12} {'MAG':>7} {'time[s]':>8}  error"
    lines += ["", head]
    for _, r in df.iterrows():
        err = str(r["error"] or "")
        err = err if len(err) <= width else err[: width - 3] + "..."
        lines.append(" ".join(f"{str(r[c])[:w]:<{w}}" for c, w in cols)
                     + f" {_fmt(r['best_id'], '>5.0f'):>5} {_text(r['best_branch'])[:12]:<12} "
                     f"{_fmt(r['MAG'], '>7.4f'):>7} {_fmt(r['wall_time_s'], '>8.2f'):>8}  {err}")
    return "\n".join(lines)
