"""Where sweep jobs run: a local process pool, or a Dask distributed cluster. One interface:
``engine.run(jobs, on_result)`` calls ``on_result`` in the parent for every job, as it finishes.

A job whose worker process dies is retried once, then reported as failed (``killed_result``). The
pool retries it alone in a fresh worker (so the job that killed its worker is told apart from the
others that shared the broken pool); Dask retries through ``distributed.scheduler.allowed-failures``.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import warnings
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol

import mag
from mag._atomic import die_with_parent, stop_pool
from mag.exceptions import UsageError
from mag.sweep.job import JobResult, run_job
from mag.sweep.spec import Job

OnResult = Callable[[JobResult], None]
SINGLE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
"""One BLAS thread per worker process (what Dask's nanny sets too): N workers use N cores."""


class Engine(Protocol):
    """Runs jobs and reports each result in the parent process."""

    def open(self) -> contextlib.AbstractContextManager[object]:
        """Connect or start what the engine needs (raises UsageError when it cannot); closed on exit."""

    def run(self, jobs: Sequence[Job], on_result: OnResult) -> None:
        """Run every job, inside :meth:`open`; ``on_result`` is called once per job (Ctrl-C stops early)."""


def killed_result(job: Job, detail: str) -> JobResult:
    """A failed result for a job whose worker died on both attempts (no result file is kept for it)."""

    record: dict[str, object] = {"job_id": job.job_id, "mag_version": mag.__version__, **job.keys(), "status": "failed",
                                 "error": f"worker died on both attempts ({detail}); retried once"}
    return JobResult(job.job_id, "failed", record, b"", 0.0)


@contextlib.contextmanager
def _single_thread_env() -> Iterator[None]:
    saved = {k: os.environ.get(k) for k in SINGLE_THREAD_ENV}
    os.environ.update(SINGLE_THREAD_ENV)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _ready() -> int:
    """A no-op job that proves a worker is up."""
    return os.getpid()


def _worker_init(parent_pid: int) -> None:
    """Pool-worker initializer: Ctrl-C is handled by the parent, which stops the workers; a worker ends
    when the parent dies (SIGKILL included: :func:`mag._atomic.die_with_parent`)."""
    die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class PoolEngine:
    """``--jobs N``: a ``concurrent.futures`` pool of N processes, at most N jobs in flight.

    The first pool is forked (where the platform can) in :meth:`open`, before the progress bar starts
    a thread, so its workers start at once with mag already imported; pools started later (to retry
    after a worker died) are spawned, which is safe with threads running.
    """

    def __init__(self, workers: int) -> None:
        """Check the worker count."""
        if workers < 1:
            raise UsageError(f"got {workers}; expected at least 1 worker", field="--jobs")
        self.workers = workers
        self._first: ProcessPoolExecutor | None = None

    @contextlib.contextmanager
    def open(self) -> Iterator[object]:
        """Start the first pool's workers now; stop any pool left when the block exits."""
        import pyarrow.parquet  # noqa: F401 - imported once here, inherited by the forked workers

        method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
        pool = self._pool(self.workers, method)
        try:
            for fut in [pool.submit(_ready) for _ in range(self.workers)]:
                fut.result()
        except BaseException:
            stop_pool(pool)
            raise
        self._first = pool
        try:
            yield pool
        finally:
            if self._first is not None:
                stop_pool(self._first)
                self._first = None

    def _pool(self, workers: int, method: str = "spawn") -> ProcessPoolExecutor:
        with _single_thread_env():
            return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context(method),
                                       initializer=_worker_init, initargs=(os.getpid(),))

    def run(self, jobs: Sequence[Job], on_result: OnResult) -> None:
        """Run the jobs; after a worker dies, the jobs that were in flight are retried one at a time."""
        queue = deque(jobs)
        while queue:
            suspects = self._run_until_broken(queue, on_result)
            for job in suspects:
                self._run_alone(job, on_result)

    def _run_until_broken(self, queue: deque[Job], on_result: OnResult) -> list[Job]:
        pool, self._first = (self._first, None) if self._first is not None else (self._pool(self.workers), None)
        inflight: dict[Future[JobResult], Job] = {}
        try:
            with _single_thread_env():
                while queue or inflight:
                    while queue and len(inflight) < self.workers:
                        job = queue.popleft()
                        inflight[pool.submit(run_job, job)] = job
                    done, _ = wait(inflight, return_when=FIRST_COMPLETED)
                    broken = False
                    for fut in done:
                        job = inflight[fut]
                        try:
                            result = fut.result()
                        except BrokenProcessPool:
                            broken = True
                            continue
                        except Exception as exc:  # noqa: BLE001 - the job could not reach the worker
                            result = transport_failure(job, exc)
                        del inflight[fut]
                        on_result(result)
                    if broken:
                        break
        except BaseException:
            stop_pool(pool)
            raise
        pool.shutdown(wait=True, cancel_futures=True)
        return list(inflight.values())

    def _run_alone(self, job: Job, on_result: OnResult) -> None:
        pool = self._pool(1)
        try:
            result = pool.submit(run_job, job).result()
        except BrokenProcessPool:
            result = killed_result(job, "process pool worker")
        except BaseException:
            stop_pool(pool)
            raise
        pool.shutdown(wait=True)
        on_result(result)


@contextlib.contextmanager
def _workers_ignore_sigint() -> Iterator[None]:
    """SIGINT ignored while a LocalCluster starts its worker processes, which keep it ignored (an ignored signal
    stays so across exec): a Ctrl-C to the terminal's process group then reaches mag alone, which closes the
    cluster, instead of printing each worker's KeyboardInterrupt traceback. Main thread only; else a no-op."""
    try:
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class DaskEngine:
    """``--scheduler ADDRESS`` (a running ``dask.distributed`` scheduler) or ``--scheduler local`` (a
    LocalCluster of ``workers`` single-threaded processes on 127.0.0.1)."""

    def __init__(self, address: str, workers: int) -> None:
        """Keep the address; nothing starts until :meth:`open`."""
        self.address = address
        self.workers = workers
        self.client: Any = None

    @contextlib.contextmanager
    def open(self) -> Iterator[object]:
        """Connect to the scheduler (or start the LocalCluster) for the duration of the block."""
        with self._client() as client:
            self.client = client
            try:
                yield client
            finally:
                self.client = None

    @contextlib.contextmanager
    def _client(self) -> Iterator[object]:
        import dask
        from dask.distributed import Client, LocalCluster

        if self.address != "local":
            try:
                client = Client(self.address, timeout="5s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise UsageError(f"cannot reach the Dask scheduler {self.address!r}: {exc}; expected a running "
                                 "scheduler (dask scheduler) or 'local'", field="--scheduler") from None
            try:
                yield client
            finally:
                client.close()
            return
        with dask.config.set({"distributed.scheduler.allowed-failures": 1}), _workers_ignore_sigint(), \
                warnings.catch_warnings():
            # the scheduler's HTTP server moves off a busy port 8787 (another cluster) with a warning, not ours
            warnings.filterwarnings("ignore", message=r"Port \d+ is already in use", category=UserWarning)
            cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address=None, silence_logs=40)
        try:
            client = Client(cluster)
            try:
                yield client
            finally:
                client.close()
        finally:
            cluster.close()

    def run(self, jobs: Sequence[Job], on_result: OnResult) -> None:
        """Submit every job, collect results as they complete; KilledWorker becomes a failed result."""
        from dask.distributed import as_completed
        from distributed.scheduler import KilledWorker

        if not jobs:
            return
        client = self.client
        if client is None:
            raise RuntimeError("DaskEngine.run called outside DaskEngine.open()")
        futures = client.map(run_job, list(jobs), key=[f"mag-job-{j.job_id}" for j in jobs], pure=False)
        by_key = {f.key: j for f, j in zip(futures, jobs, strict=True)}
        try:
            for fut in as_completed(futures):
                job = by_key[fut.key]
                try:
                    result = fut.result()
                except KilledWorker:
                    result = killed_result(job, "Dask worker")
                except Exception as exc:  # noqa: BLE001 - e.g. the job could not reach the worker
                    result = transport_failure(job, exc)
                fut.release()
                on_result(result)
        finally:
            client.cancel(futures)


def transport_failure(job: Job, exc: BaseException) -> JobResult:
    """A failed result for a job that raised outside :func:`run_job` (serialisation, lost scheduler); like a
    killed job it keeps no result file, so the next run tries it again."""

    record: dict[str, object] = {"job_id": job.job_id, "mag_version": mag.__version__, **job.keys(), "status": "failed",
                                 "error": f"{type(exc).__name__}: {exc}"}
    return JobResult(job.job_id, "failed", record, b"", 0.0)


def make_engine(jobs: int | None, scheduler: str | None) -> Engine:
    """The engine for ``--jobs`` / ``--scheduler`` (default: a pool with one worker per core)."""
    workers = jobs if jobs is not None else (os.cpu_count() or 1)
    if workers < 1:
        raise UsageError(f"got {workers}; expected at least 1 worker", field="--jobs")
    if scheduler is not None:
        return DaskEngine(scheduler, workers)
    return PoolEngine(workers)
