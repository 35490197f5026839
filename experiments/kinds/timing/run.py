"""Solution time against the number of samples (the paper's Fig. 4), for every estimator.

Samples follow the paper: 3 samples are 3 points; larger counts are equal numbers of points and unit
directions (for an odd count the extra sample is a point). Estimators that take points only get all samples
as points.

Each estimator is one cell that times all its sizes in independent blocks, every block going through every size
in turn. At each size a block takes the fastest of a few single calls (the statistic timing tools use against
load: interference only ever adds time), the fastest of as many calls of a reference on the same machine at the
same moment (`A.T @ B` over two (samples, 3) arrays), and the fastest batched call over many problems divided by
their number. Times are the calling thread's CPU time (`CPU_CLOCK`), which a preemption does not lengthen. The
blocks give each time a median with a distribution-free 95% interval, and the ratio to the reference, which
carries across machines better than seconds do. The built-ins' kernels and BLAS run on one thread here: Fig. 4
is the per-sample cost of an algorithm, not of a machine's cores (which a neighbouring process can take); the
conditions cell times the largest size as the benchmarks do too, so that the report can say where the two differ.
"""

import contextlib
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from functools import partial

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from rigidbench import estimators

from ... import scenes
from ...experiment import Experiment
from ...stats import median_interval
from . import CONDITION_LABELS


def split_samples(n_samples: int, supports_directions: bool) -> tuple[int, int]:
    """(points, directions) for a sample count, as in the paper's Fig. 4."""
    if n_samples <= 3 or not supports_directions:
        return n_samples, 0
    return n_samples - n_samples // 2, n_samples // 2


def _problem(experiment: Experiment, n_points: int, n_directions: int, batch: int) -> dict[str, np.ndarray]:
    rng = scenes.rng_for(experiment, n_points, n_directions, batch)
    settings = experiment.settings
    model = scenes.model_of(settings.scene)
    T = scenes.true_motion(settings.motion)
    shape = (batch,) if batch > 1 else ()
    points, _ = model.sample_surface(rng, int(np.prod(shape, dtype=int)) * n_points)
    points = points.reshape(*shape, n_points, 3)
    inputs = {
        "model_points": points,
        "measured_points": points @ T[:3, :3].T + T[:3, 3] + settings.noise.sigma * rng.standard_normal(points.shape),
    }
    if n_directions:
        _, normals = model.sample_surface(rng, int(np.prod(shape, dtype=int)) * n_directions)
        normals = normals.reshape(*shape, n_directions, 3)
        if n_directions >= 2:
            # Normals of parallel faces are parallel; make the second direction the Feeder edge least parallel
            # to the first, so that every estimator (the separate solve too) gets its rotation from them.
            overlap = np.abs(normals[..., 0, :] @ model.edge_directions.T)
            normals[..., 1, :] = model.edge_directions[np.argmin(overlap, axis=-1)]
        inputs["model_directions"] = normals
        inputs["measured_directions"] = scenes.measure_directions(rng, T, normals, settings.noise.sigma / 100)
    return inputs


CPU_CLOCK = time.thread_time
"""The calling thread's CPU time (Linux: CLOCK_THREAD_CPUTIME_ID, to the nanosecond). For work on one thread it is
the solution time of an idle machine, and it does not run while another process holds the core, so a preemption
lengthens no timed call: on 2 cores beside busy processes a 25 ms call's wall time grows by half, its CPU time
does not, while a 0.25 ms call mostly escapes either way, which bent the slope of wall-clock times."""

WALL_CLOCK = time.perf_counter
"""For work on several threads (the conditions cell's), and for an estimator that uses other threads."""

OTHER_THREADS = 0.1
"""An estimator whose process uses more than this share of CPU time beyond its calling thread's is timed on
`WALL_CLOCK`: the calling thread's time would miss the work of the others."""

GROUP_SECONDS = 1e-4
"""Calls shorter than this are timed in groups that last about this long, so that the clock's own cost (about
1 us a reading for the CPU clock, a syscall, subtracted as measured) is a small part of any timed interval."""

OVERHEAD_READS = 2000


def clock_overhead(clock: Callable[[], float]) -> float:
    """The shortest interval the clock reports around nothing: its own cost, subtracted from every timing."""
    best = np.inf
    for _ in range(OVERHEAD_READS):
        start = clock()
        best = min(best, clock() - start)
    return float(best)


def _seconds(call, clock: Callable[[], float], calls: int) -> float:
    start = clock()
    for _ in range(calls):
        call()
    return clock() - start


def clock_for(call) -> Callable[[], float]:
    """`CPU_CLOCK`, unless the call keeps other threads of the process busy (`OTHER_THREADS`)."""
    calls = max(1, math.ceil(1e-3 / max(_seconds(call, CPU_CLOCK, 1), 1e-7)))  # about a millisecond of calls
    start_process, start_thread = time.process_time(), CPU_CLOCK()
    _seconds(call, CPU_CLOCK, calls)
    process, thread = time.process_time() - start_process, CPU_CLOCK() - start_thread
    return WALL_CLOCK if process - thread > OTHER_THREADS * process else CPU_CLOCK


@dataclass(frozen=True)
class Timer:
    """How a block times a call: the fastest of `groups` runs of `per_group` calls each, per call. The fastest is
    the statistic timing tools use against interference, which only ever adds time."""

    call: Callable[[], object]
    clock: Callable[[], float]
    seconds: float  # one call, from calibration
    groups: int
    per_group: int
    overhead: float

    def fastest(self) -> float:
        best = min(_seconds(self.call, self.clock, self.per_group) for _ in range(self.groups))
        return float(max(best - self.overhead, 0.0) / self.per_group)

    @property
    def clock_name(self) -> str:
        return "thread CPU" if self.clock is CPU_CLOCK else "wall"


def timer(call, least: int, block_seconds: float, clock: Callable[[], float] | None = None) -> Timer:
    """A warmed-up call (first-call costs are not the steady state) with as many groups as fill `block_seconds`,
    at least `least`."""
    call()
    clock = clock or clock_for(call)
    overhead = clock_overhead(clock)
    seconds = max(_seconds(call, clock, 1) - overhead, 1e-9)
    per_group = max(1, math.ceil(GROUP_SECONDS / seconds))
    seconds = max((_seconds(call, clock, per_group) - overhead) / per_group, 1e-9)
    groups = max(least, round(block_seconds / (per_group * seconds)))
    return Timer(call, clock, seconds, groups, per_group, overhead)


@contextlib.contextmanager
def kernel_threads(count: int) -> Iterator[None]:
    """The compiled kernels on `count` threads inside the block (results are the same on any number: Sec. 13)."""
    if estimators.backend.kernels() is None:
        yield
        return
    import numba

    threads = numba.get_num_threads()
    numba.set_num_threads(count)
    try:
        yield
    finally:
        numba.set_num_threads(threads)


def all_kernel_threads() -> int:
    """The threads the kernels run on by default (numba's count: the machine's cores unless configured)."""
    if estimators.backend.kernels() is None:
        return 1
    import numba

    return int(numba.config.NUMBA_NUM_THREADS)


@contextlib.contextmanager
def one_thread() -> Iterator[None]:
    """The kernels and BLAS (the reference `A.T @ B`, and any peer's numpy calls) on one thread each: Fig. 4 is the
    per-sample cost of an algorithm, not of a machine's cores, which a neighbouring process can take."""
    with kernel_threads(1), threadpool_limits(limits=1, user_api="blas"):
        yield


def _reference(experiment: Experiment, n_samples: int):
    """`A.T @ B` over two (n_samples, 3) arrays: one pass over as many numbers as the estimate reads."""
    rng = scenes.rng_for(experiment, n_samples, 0, 0)
    a, b = rng.standard_normal((2, n_samples, 3))
    return partial(np.matmul, a.T, b)


def timed_sizes(experiment: Experiment, name: str) -> list[int]:
    """The sizes an estimator is timed at: every size up to its cap in `timing.max_samples`, if it has one."""
    cap = experiment.settings.timing.max_samples.get(name)
    return [n for n in experiment.settings.sizes if cap is None or n <= cap]


def cells(experiment: Experiment, names: list[str]) -> list[tuple]:
    """One cell per estimator, timing all its sizes in each block, then the conditions cell (`conditions_cell`) when
    its estimator runs."""
    keys: list[tuple] = [(name,) for name in names]
    name = experiment.settings.timing.conditions_of
    if name in names:
        keys.append((name, CONDITIONS))
    return keys


CONDITIONS = "conditions"
"""The second element of the conditions cell's key."""


@dataclass(frozen=True)
class _Size:
    """One size's timers (`plan`)."""

    n: int
    n_points: int
    n_directions: int
    single: Timer
    reference: Timer
    batched: Timer | None
    batch: int


def plan(experiment: Experiment, name: str, n: int) -> _Size:
    """The timers of one estimator at one size."""
    timing = experiment.settings.timing
    estimator = estimators.get(name)
    n_points, n_directions = split_samples(n, estimator.supports_directions)
    least = least_calls(timing, n)
    single = timer(
        partial(estimator.estimate, **_problem(experiment, n_points, n_directions, 1)), least, timing.block_seconds
    )
    reference = timer(_reference(experiment, n), least, timing.block_seconds, CPU_CLOCK)
    batch = batch_size(timing, n, single.seconds)
    batched = None
    if batch:
        problems = _problem(experiment, n_points, n_directions, batch)
        batched = timer(partial(estimator.estimate, **problems), 1, timing.block_seconds, single.clock)
    return _Size(n, n_points, n_directions, single, reference, batched, batch)


def run_cell(experiment: Experiment, names: list[str], key: tuple, data_dir=None) -> dict[str, list[dict]]:
    """Every size of one estimator, interleaved: each block times every size in turn, so that a spell of load
    slows one block at all sizes (which the medians over blocks then leave out) rather than all blocks of one size
    (which would bend the slope)."""
    if key[1:] == (CONDITIONS,):
        return {"conditions": conditions_cell(experiment, key[0], max(experiment.settings.sizes))}
    (name,) = key
    timing = experiment.settings.timing
    with one_thread():
        sizes = [plan(experiment, name, n) for n in timed_sizes(experiment, name)]
        blocks = [
            {
                "estimator": name,
                "n_samples": size.n,
                "block": block,
                "single_s": size.single.fastest(),
                "reference_s": size.reference.fastest(),
                "per_problem_batched_s": size.batched.fastest() / size.batch if size.batched else float("nan"),
            }
            for block in range(timing.blocks)
            for size in sizes
        ]
    blocks.sort(key=lambda row: (row["n_samples"], row["block"]))
    frame = pd.DataFrame(blocks)
    summaries = [
        {
            "estimator": name,
            "n_samples": size.n,
            "n_points": size.n_points,
            "n_directions": size.n_directions,
            **intervals(frame[frame.n_samples == size.n]),
            "batch_size": size.batch,
            "blocks": timing.blocks,
            "clock": size.single.clock_name,
        }
        for size in sizes
    ]
    return {"timing": summaries, "blocks": blocks}


def least_calls(timing, n: int) -> int:
    """The fewest timed groups in a block: `calls`, or `large_calls` from `large_from` samples, so that a block's
    fastest is a call that no interference hit."""
    return timing.large_calls if n >= timing.large_from else timing.calls


def batch_size(timing, n: int, single_s: float) -> int:
    """Problems in the batched call: `batch_elements` samples, at most `max_batch` problems and at most what one
    call takes in `batch_seconds` (a peer that loops over a batch would spend seconds on a full one); 0, no batched
    call, below 2. The built-ins meet the first two bounds several times before the time bound (`fig4.toml`)."""
    batch = min(timing.max_batch, timing.batch_elements // n, int(timing.batch_seconds / single_s))
    return batch if batch >= 2 else 0


def conditions_cell(experiment: Experiment, name: str, n: int) -> list[dict]:
    """One estimator at one size under the `CONDITION_LABELS`, interleaved in the same blocks, so
    that the report can say how much of the gap between Fig. 4 and the benchmarks each difference makes. On all
    threads the time is wall-clock (the calling thread's CPU time would miss the others' work)."""
    timing = experiment.settings.timing
    estimator = estimators.get(name)
    n_points, n_directions = split_samples(n, estimator.supports_directions)
    fig4 = _problem(experiment, n_points, n_directions, 1)
    alone = {k: v for k, v in fig4.items() if k.endswith("points")}
    plain = _problem(experiment, n, 0, 1)
    everything = all_kernel_threads()
    # label -> (inputs, points, directions, kernel threads), in the order of CONDITION_LABELS
    setups = [(fig4, n_points, n_directions, 1), (plain, n, 0, 1), (plain, n, 0, everything), (alone, n_points, 0, 1)]
    plan = dict(zip(CONDITION_LABELS, setups, strict=True))
    least = least_calls(timing, n)
    timers, times = {}, {label: [] for label in plan}
    with threadpool_limits(limits=1, user_api="blas"):
        for label, (inputs, _, _, threads) in plan.items():
            with kernel_threads(threads):
                clock = CPU_CLOCK if threads == 1 else WALL_CLOCK
                timers[label] = timer(partial(estimator.estimate, **inputs), least, timing.block_seconds, clock)
        for _ in range(timing.blocks):
            for label, (_, _, _, threads) in plan.items():
                with kernel_threads(threads):
                    times[label].append(timers[label].fastest())
    rows = []
    for label, (_, points, directions, threads) in plan.items():
        median, low, high = median_interval(np.array(times[label]))
        rows.append(
            {
                "estimator": name,
                "n_samples": n,
                "condition": label,
                "n_points": points,
                "n_directions": directions,
                "threads": threads,
                "clock": timers[label].clock_name,
                "median_s": median,
                "low_s": low,
                "high_s": high,
                "blocks": timing.blocks,
            }
        )
    return rows


def intervals(blocks: pd.DataFrame) -> dict[str, float]:
    """One size's medians over its blocks with their 95% intervals: the single call, its ratio to the reference and
    the batched time per problem (NaN where there was no batch)."""
    median, low, high = median_interval(blocks.single_s)
    ratio, ratio_low, ratio_high = median_interval(blocks.single_s / blocks.reference_s)
    batched = blocks.per_problem_batched_s.dropna()
    batched_s, batched_low, batched_high = median_interval(batched) if len(batched) else (float("nan"),) * 3
    return {
        "median_s": median,
        "low_s": low,
        "high_s": high,
        "reference_s": float(blocks.reference_s.median()),
        "ratio": ratio,
        "ratio_low": ratio_low,
        "ratio_high": ratio_high,
        "per_problem_batched_s": batched_s,
        "batched_low_s": batched_low,
        "batched_high_s": batched_high,
    }
