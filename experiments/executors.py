"""Where an experiment's cells run: in this process (the default, no Dask needed), on a local Dask cluster of worker
processes (`--workers N`) or on an existing cluster (`--scheduler ADDRESS`); docs/design.md, Sec. 16.

An executor takes the cells still to run and yields each one's outcome as it finishes, in any order; the runner
persists every outcome and combines the cells in their key order, so the tables do not depend on which executor
ran them or in what order the cells finished. Dask is imported only by `dask_executor`.
"""

import contextlib
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .datasets import MissingDataError
from .experiment import Experiment
from .kinds import KINDS

CONNECT_TIMEOUT_S = 5
"""How long `--scheduler` waits for the scheduler to answer: a wrong address fails fast, with a named error."""
Usage = dict[str, dict[str, int]]
"""estimator -> path ("compiled", "deferred", "reference", "own") -> problems answered (`backend.counting`)."""

RETRIES = 2
"""A cell whose worker dies is rerun by the scheduler; a cell that raises is retried this many times too (an
estimator's error raises again and is then reported)."""


class SchedulerUnreachableError(ConnectionError):
    """No Dask scheduler answers at the address given (`--scheduler`), or the address is not one."""


@dataclass(frozen=True)
class Outcome:
    key: tuple
    tables: dict[str, list[dict]] | None  # role -> rows, None when the cell raised
    error: BaseException | None = None  # what a cell raised, with its traceback (from the worker on Dask)
    usage: Usage | None = None  # which path answered how many problems, per estimator (`backend.counting`)
    seconds: float | None = None  # how long the cell took where it ran; None when it raised

    @property
    def described(self) -> str:
        return f"{type(self.error).__name__}: {self.error}"


def run_cell(experiment: Experiment, names: list[str], key: tuple, data_dir: Path | None) -> tuple[dict, Usage, float]:
    """One cell's tables, which path answered its estimates and the seconds it took, as any executor runs it (a
    plain top-level function, so that Dask can send it to a worker, which times it: the progress lines report the
    cell's own time, not its wait in the queue)."""
    from rigidbench.estimators import backend

    started = time.perf_counter()
    with backend.counting() as usage:
        tables = KINDS[experiment.kind].run_module().run_cell(experiment, names, key, data_dir)
    return tables, usage, time.perf_counter() - started


class InProcess:
    """Each cell in turn, in this process."""

    parallelism = 1

    def run(self, experiment: Experiment, names: list[str], keys: list[tuple], data_dir: Path | None):
        for key in keys:
            try:
                tables, usage, seconds = run_cell(experiment, names, key, data_dir)
                yield Outcome(key, tables, usage=usage, seconds=seconds)
            except MissingDataError:  # the experiment's data, not this cell: `run` and `reproduce` skip it
                raise
            except Exception as error:  # an estimator's or a cell's failure: reported with its key, the rest run
                yield Outcome(key, None, error)


class OnDask:
    """The cells as tasks of a Dask client, each retried when its worker dies."""

    def __init__(self, client: Any, distributed: Any) -> None:
        self.client, self._distributed = client, distributed

    @property
    def parallelism(self) -> int:
        return max(1, sum(self.client.nthreads().values()))

    def run(self, experiment: Experiment, names: list[str], keys: list[tuple], data_dir: Path | None):
        futures = {
            self.client.submit(run_cell, experiment, names, key, data_dir, pure=False, retries=RETRIES): key
            for key in keys
        }
        for future in self._distributed.as_completed(futures):
            key = futures[future]
            if future.status == "finished":
                tables, usage, seconds = future.result()
                yield Outcome(key, tables, usage=usage, seconds=seconds)
            elif isinstance(error := future.exception(), MissingDataError):
                raise error
            else:
                yield Outcome(key, None, error)
            future.release()


@contextlib.contextmanager
def dask_executor(workers: int | None = None, scheduler: str | None = None) -> Iterator[OnDask]:
    """An executor on Dask: a local cluster of `workers` single-threaded processes, or the scheduler at
    `scheduler` (started with `dask scheduler`, its workers with `dask worker ADDRESS`). Closed on exit."""
    if (workers is None) == (scheduler is None):
        raise ValueError("give the number of local workers or a scheduler address, not both or neither")
    if workers is not None and workers < 1:
        raise ValueError(f"--workers must be at least 1; got {workers}")
    from dask import distributed  # the `distributed` extra; experiments.cli names it when it is missing

    with contextlib.ExitStack() as stack:
        if scheduler is None:
            cluster = stack.enter_context(
                distributed.LocalCluster(
                    n_workers=workers,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                )
            )
            client = stack.enter_context(distributed.Client(cluster))
        else:
            client = stack.enter_context(_connected(distributed, scheduler))

        yield OnDask(client, distributed)


def _connected(distributed: Any, scheduler: str) -> Any:
    """A client of the scheduler at `scheduler`, or SchedulerUnreachableError within CONNECT_TIMEOUT_S."""
    try:
        # An unknown scheme would otherwise fail only after the timeout, with an AssertionError.
        distributed.comm.registry.get_backend(distributed.comm.parse_address(scheduler)[0])
        return distributed.Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
    except (OSError, ValueError) as error:
        raise SchedulerUnreachableError(
            f"no Dask scheduler reachable at --scheduler {scheduler} ({error}); start one with `dask scheduler` and "
            "give the address it prints, or run in-process (no --scheduler) or on local workers (--workers N)"
        ) from None
