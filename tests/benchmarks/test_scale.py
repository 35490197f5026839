"""Scale: the cells of `table3_large` (experiments/configs/scale/, outside `make reproduce`) in this process and
on a local Dask cluster of 2 worker processes (docs/design.md, Sec. 16), each timed once (`make bench`).

Each benchmark records in `extra_info` what `rigidbench bench-report` renders in its "Scale: cells on Dask"
section: the counts, the rates, every cell's time, the peak memory of each process that ran cells, the machine's
core count. The 2-worker tables must equal the in-process ones.
"""

import os
import resource
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rigidbench import estimators
from rigidbench.experiments import config, runner
from rigidbench.experiments.benchmarks import SCALE_CONFIG, Subject
from rigidbench.experiments.executors import InProcess
from rigidbench.experiments.paths import CONFIG_DIR
from rigidbench.experiments.provenance import csv_text

WORKERS = 2
EXPERIMENT = config.load(CONFIG_DIR / "scale" / f"{SCALE_CONFIG}.toml")
NAMES = runner.estimator_names(EXPERIMENT)
_IN_PROCESS_TABLES: dict[str, pd.DataFrame] = {}  # the in-process run's tables, which the 2-worker run must equal


def _peak_mib() -> float:
    """This process's peak resident memory so far. On Linux, VmHWM: the peak of its own address space, where
    ru_maxrss of a process started by fork and exec (a Dask worker) keeps its parent's peak at the fork."""
    status = Path("/proc/self/status")
    if status.is_file():
        kib = next(line.split()[1] for line in status.read_text().splitlines() if line.startswith("VmHWM:"))
        return int(kib) / 2**10
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB, bytes on macOS
    return peak / 2**20 if sys.platform == "darwin" else peak / 2**10


def _warm() -> None:
    """Load every built-in's kernels, single and batched, so that neither timed run pays for it."""
    model = np.random.default_rng(0).uniform(-1, 1, (2, 5, 3))
    for name in NAMES:
        estimators.get(name).estimate(model[0], model[0] + 1.0)
        estimators.get(name).estimate(model, model + 1.0)


def _thread_environment() -> dict[str, str | None]:
    """The variables that set this process's BLAS and OpenMP threads (a Dask worker starts with them at 1)."""
    return {name: os.environ.get(name) for name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")}


def _differing_columns(tables: dict[str, pd.DataFrame], reference: dict[str, pd.DataFrame]) -> list[str]:
    """Each "table.column" whose values differ between the two runs (NaN equal to NaN), or that one run lacks."""
    differing = []
    for role in sorted(set(tables) | set(reference)):
        mine, theirs = tables.get(role, pd.DataFrame()), reference.get(role, pd.DataFrame())
        for column in sorted(set(mine) | set(theirs)):
            if column not in mine or column not in theirs or not mine[column].equals(theirs[column]):
                differing.append(f"{role}.{column}")
    return differing


class _TimedInProcess(InProcess):
    """In-process, with each cell's time: how well unequal cells split over workers is computed from these."""

    def __init__(self) -> None:
        self.seconds: dict[tuple, float] = {}

    def run(self, experiment, names, keys, data_dir):
        for key in keys:
            start = time.perf_counter()
            for outcome in super().run(experiment, names, [key], data_dir):
                self.seconds[key] = time.perf_counter() - start
                yield outcome


def _record(benchmark, subject: str, workers: int, peaks: list[float], threads: list[dict], **more) -> None:
    settings = EXPERIMENT.settings
    wall = benchmark.stats.stats.median
    cells = len(settings.sizes)
    estimates = settings.trials.point_sets * settings.trials.noise_draws * cells * len(NAMES)
    benchmark.extra_info.update(
        scenario="scale",
        n=0,
        subject=subject,
        problems=estimates,
        config=EXPERIMENT.name,
        point_sets=settings.trials.point_sets,
        noise_draws=settings.trials.noise_draws,
        sizes=list(settings.sizes),
        estimators=len(NAMES),
        cells=cells,
        estimates=estimates,
        wall_s=wall,
        cells_per_s=cells / wall,
        estimates_per_s=estimates / wall,
        workers=workers,
        peak_mib_per_worker=peaks,
        cpu_count=os.cpu_count(),
        thread_environment=threads,
        **more,
    )


def test_scale_in_process(benchmark):
    _warm()
    executor = _TimedInProcess()
    before = _peak_mib()
    tables = benchmark.pedantic(runner.tables, (EXPERIMENT, NAMES), {"executor": executor}, rounds=1, iterations=1)
    _IN_PROCESS_TABLES.update(tables)
    # The peak of the whole benchmark process: `peak_before_mib` says how much of it earlier benchmarks set.
    _record(
        benchmark,
        Subject.SCALE_IN_PROCESS,
        1,
        [_peak_mib()],
        [_thread_environment()],
        peak_before_mib=before,
        cell_seconds=[[key[0], seconds] for key, seconds in executor.seconds.items()],
    )


def test_scale_on_local_dask_workers(benchmark):
    distributed = pytest.importorskip("distributed", reason="the scale benchmark on Dask needs the distributed extra")
    import cloudpickle  # a dependency of dask

    from rigidbench.experiments.executors import dask_executor

    reference = _IN_PROCESS_TABLES or runner.tables(EXPERIMENT, NAMES)  # when run alone (-k)
    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # so that workers need not import this test file
    start = time.perf_counter()
    with dask_executor(workers=WORKERS) as executor:
        client = executor.client
        client.wait_for_workers(WORKERS)
        client.run(_warm)  # imports and kernels on every worker: start-up, not cells
        startup = time.perf_counter() - start
        with distributed.get_task_stream(client) as stream:
            tables = benchmark.pedantic(
                runner.tables, (EXPERIMENT, NAMES), {"executor": executor}, rounds=1, iterations=1
            )
        peaks = client.run(_peak_mib)  # worker address -> the peak of its own process, which ran only cells
        threads = client.run(_thread_environment)
    busy: dict[str, list[float]] = {}
    for task in stream.data:
        busy.setdefault(task["worker"], []).extend(
            part["stop"] - part["start"] for part in task["startstops"] if part["action"] == "compute"
        )
    workers = sorted(peaks)
    differing = _differing_columns(tables, reference)
    _record(
        benchmark,
        Subject.SCALE_ON_DASK,
        WORKERS,
        [peaks[w] for w in workers],
        [threads[w] for w in workers],
        startup_s=startup,
        worker_cell_seconds=[busy.get(w, []) for w in workers],
        differing_columns=differing,
    )
    assert not differing, f"the tables on {WORKERS} workers differ from the in-process ones in {', '.join(differing)}"
    assert all(csv_text(tables[role]) == csv_text(reference[role]) for role in reference)  # the published bytes
