"""Benchmark: a 24-job sweep, serially in one process and on 2 workers (``mag sweep --jobs 2``).

The jobs: the paper's 3R arm on the paper's line and the UR5 on tasks/spatial_line.yaml, each with
the three paper objects and the box, under three weight presets (2 x 4 x 3 = 24). Prints the jobs
per second both ways, the cost per job, a control (a bare Python loop on 2 processes: what the machine
gives two workers at that moment), and last ``speed-up on 2 workers: X.XX``.

Run: python benchmarks/bench_sweep.py [--scheduler local] [--samples K] [--weights default] [--control N]
(needs the mag[sweep] extra)
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import pyarrow.parquet as pq
import yaml

from mag.inputs.data import data_root
from mag.sweep.job import run_job
from mag.sweep.run import run_sweep
from mag.sweep.spec import load_sweep

OBJECTS = ("l_shape", "rectangle", "bar", "box")
WEIGHTS = ("default", "static", "dynamic")


def write_sweep(folder: Path, samples: int | None = None, weights: tuple[str, ...] = WEIGHTS) -> Path:
    """The benchmark's sweep file: each robot with its own task, every object, every preset of ``weights``
    (``samples``: the tasks with that many samples instead of their own; both for a quick run)."""
    root = data_root()
    tasks = [root / "tasks" / "paper_line.yaml", root / "tasks" / "spatial_line.yaml"]
    if samples is not None:
        copies = []
        for task in tasks:
            data = yaml.safe_load(task.read_text())
            data["samples"] = samples
            copies.append(folder / task.name)
            copies[-1].write_text(yaml.safe_dump(data))
        tasks = copies
    combos = [{"robot": robot, "task": task, "object": obj, "weights": w}
              for robot, task in (("planar_3r", "paper_line"), ("ur5", "spatial_line"))
              for obj in OBJECTS for w in weights]
    body = {"name": "bench_sweep", "robots": ["planar_3r", "ur5"],
            "objects": [str(root / "objects" / f"{o}.yaml") for o in OBJECTS],
            "tasks": [str(t) for t in tasks],
            "weights": list(weights), "combinations": combos}
    path = folder / "bench_sweep.yaml"
    path.write_text(yaml.safe_dump(body, sort_keys=False))
    return path


def spin(n: int) -> float:
    """Seconds of a bare Python loop of ``n`` additions (the control: no numpy, no I/O)."""
    t0 = time.perf_counter()
    total = 0
    for i in range(n):
        total += i
    return time.perf_counter() - t0


def control_speedup(n: int = 20_000_000) -> float:
    """Speed-up of two bare loops on two processes over the same two loops one after the other: the most
    the machine gives two workers right now (2.0 on two free cores)."""
    import multiprocessing

    alone = spin(n) + spin(n)
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        pool.map(spin, [1000, 1000])  # start-up outside the timing
        t0 = time.perf_counter()
        pool.map(spin, [n, n])
        both = time.perf_counter() - t0
    return alone / both


def main() -> None:
    """Run and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scheduler", default=None, help="also time a Dask scheduler (address or 'local')")
    parser.add_argument("--samples", type=int, default=None, help="samples per task (default: the tasks' own)")
    parser.add_argument("--control", type=int, default=20_000_000, help="additions of the control loop")
    parser.add_argument("--weights", default=",".join(WEIGHTS), help="weight presets, comma-separated (quick runs)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        sweep = write_sweep(Path(tmp), args.samples, tuple(args.weights.split(",")))
        jobs = load_sweep(sweep).jobs
        assert len(jobs) == 2 * len(OBJECTS) * len(args.weights.split(","))

        t0 = time.perf_counter()
        results = [run_job(j) for j in jobs]
        serial = time.perf_counter() - t0
        failed = [r.record["error"] for r in results if r.status != "done"]
        per_job: dict[str, list[float]] = {}
        for j, r in zip(jobs, results, strict=True):
            per_job.setdefault(f"{j.robot}/{j.object}", []).append(r.wall_time_s)
        print(f"serial, one process: {len(jobs)} jobs in {serial:.2f} s = {len(jobs) / serial:.3f} jobs/s "
              f"({serial / len(jobs):.3f} s per job; {len(failed)} failed)")
        for key, times in per_job.items():
            print(f"  {key:<22} {sum(times) / len(times):8.3f} s per job (mean of {len(times)} weight presets)")

        t0 = time.perf_counter()
        run = run_sweep(sweep, Path(tmp) / "pool", jobs=2)
        pool = time.perf_counter() - t0
        print(f"process pool, 2 workers: {run.done} done, {run.failed} failed in {pool:.2f} s = "
              f"{len(jobs) / pool:.3f} jobs/s (worker start-up and result writing included)")
        busy = sum(pq.read_table(run.index, columns=["wall_time_s"]).column(0).to_pylist())
        print(f"  job time summed over the workers: {busy:.2f} s ({busy / serial:.2f} x the serial sum: above 1 "
              f"when the cores are shared with other work); idle or waiting: {2 * pool - busy:.2f} worker-s")
        if args.scheduler:
            t0 = time.perf_counter()
            run = run_sweep(sweep, Path(tmp) / "dask", jobs=2, scheduler=args.scheduler)
            dask = time.perf_counter() - t0
            print(f"dask ({args.scheduler}), 2 workers: {run.done} done in {dask:.2f} s = "
                  f"{len(jobs) / dask:.3f} jobs/s")
    control = control_speedup(args.control)
    print(f"control, a bare Python loop on 2 processes: speed-up {control:.2f} (2.00 on two free cores)")
    print(f"speed-up on 2 workers: {serial / pool:.2f}")


if __name__ == "__main__":
    main()
