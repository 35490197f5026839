"""Benchmark tables from pytest-benchmark JSON: per-problem times, the performance targets, baseline comparison.

Every figure is a ratio between benchmarks of one run on one machine, so targets do not depend on how fast
the machine is, and a comparison with a baseline run normalises each time by a reference of its own run. The scale
section is the exception: wall times of one experiment's cells in-process and on local Dask workers, and their ratio.
"""

import functools
import itertools
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from rigidbench.estimators.registry import builtin_names

from .markdown import table as markdown_table


@functools.cache
def built_ins() -> tuple[str, ...]:
    """The built-in estimators, asked of the registry when a table is made: importing this module loads no plugin."""
    return tuple(builtin_names())


class BenchmarkFileError(ValueError):
    """A pytest-benchmark JSON file that cannot be read, or lacks what the tables need; the message names it."""


class Subject:
    """What the benchmarks beside the estimators time: the names tests/benchmarks records and the report reads."""

    OPEN3D = "open3d"
    OPEN3D_CONVERSION = "open3d + conversion"
    SCIPY = "scipy align_vectors"
    NUMPY_SVD = "plain numpy SVD"
    MATMUL = "A.T @ B"
    BATCHED_MATMUL = "batched A.T @ B"
    OPEN3D_PER_PROBLEM = "open3d, one call per problem"
    OPEN3D_CONVERSION_PER_PROBLEM = "open3d + conversion, one call per problem"
    COLD_START = "compiling the kernels, then a first call"
    SCALE_IN_PROCESS = "in-process"
    SCALE_ON_DASK = "local Dask workers"

    @staticmethod
    def numpy_path(name: str) -> str:
        """A built-in run on the numpy reference path (`estimators.backend`)."""
        return f"{name} (numpy path)"


SCALE_CONFIG = "table3_large"
"""The config (experiments/configs/scale/, outside `make reproduce`) that tests/benchmarks/test_scale.py runs."""

NOISE_BAND = 0.30
"""bench-compare flags a benchmark whose time relative to its run's reference grew by more than this."""


def _document(path: Path) -> dict:
    try:
        document = json.loads(Path(path).read_text())
    except (OSError, ValueError, RecursionError) as error:
        raise BenchmarkFileError(f"{path} is not a readable pytest-benchmark JSON file ({error})") from None
    if not isinstance(document, dict):
        raise BenchmarkFileError(f"{path} is not a pytest-benchmark JSON file: it holds no JSON object")
    return document


def load(path: Path) -> tuple[pd.DataFrame, dict]:
    """(one row per benchmark: scenario, n, subject, problems, median_s, per_problem_s; machine info)."""
    document = _document(path)
    rows = []
    try:
        for bench in document["benchmarks"]:
            info = bench["extra_info"]
            rows.append(
                {
                    "scenario": info["scenario"],
                    "n": info["n"],
                    "subject": info["subject"],
                    "problems": info["problems"],
                    "median_s": bench["stats"]["median"],
                    "per_problem_s": bench["stats"]["median"] / info["problems"],
                    **_median_interval(bench["stats"], info["problems"]),
                    "name": bench["fullname"],
                    "import_s": info.get("import_s"),
                    "first_call_s": info.get("first_call_s"),
                    **{key: info.get(key) for key in ("baseline_commit", "baseline_compile_s", "current_compile_s")},
                }
            )
    except (KeyError, TypeError) as error:  # the document's structure, not this code: the benchmarks record these
        raise BenchmarkFileError(
            f"{path} lacks what the benchmark tables need ({type(error).__name__}: {error}); "
            "give the JSON of a `make bench` run"
        ) from None
    return pd.DataFrame(rows), document.get("machine_info", {})


def _median_interval(stats: dict, problems: int) -> dict[str, float]:
    """The per-problem median's approximate 95% interval from the rounds' quartiles (McGill, Tukey & Larsen's
    notch: median +- 1.58 IQR / sqrt(rounds))."""
    half = 1.58 * stats.get("iqr", float("nan")) / max(stats.get("rounds", 1), 1) ** 0.5
    return {"low_s": (stats["median"] - half) / problems, "high_s": (stats["median"] + half) / problems}


def _time(frame: pd.DataFrame, scenario: str, n: int, subject: str) -> float:
    row = frame[(frame.scenario == scenario) & (frame.n == n) & (frame.subject == subject)]
    return float(row.per_problem_s.iloc[0]) if len(row) else float("nan")


@dataclass(frozen=True)
class Target:
    description: str
    scenario: str
    n: int
    reference: str | None  # peer or reference subject; None for an absolute bound
    bound: float  # estimator / reference must be at most this (or the time itself, in seconds)

    def value(self, frame: pd.DataFrame, estimator: str) -> float:
        time = _time(frame, self.scenario, self.n, estimator)
        return time if self.reference is None else time / _time(frame, self.scenario, self.n, self.reference)


TARGETS = [
    Target(
        "single problem at N = 30, validation included: at most half of open3d's fit with the numpy conversion",
        "single",
        30,
        Subject.OPEN3D_CONVERSION,
        0.5,
    ),
    Target("single problem at N = 30: at most 2x open3d's fit alone", "single", 30, Subject.OPEN3D, 2.0),
    Target("single problem at N = 1,000: not slower than open3d's fit alone", "single", 1_000, Subject.OPEN3D, 1.0),
    Target(
        "batch of 10,000 at N = 30: at least 4x faster per problem than open3d called once per problem",
        "batch",
        30,
        Subject.OPEN3D_PER_PROBLEM,
        0.25,
    ),
    Target(
        "single problem at N = 1,000,000: at most one A.T @ B over the same arrays",
        "single",
        1_000_000,
        Subject.MATMUL,
        1.0,
    ),
]


def _microseconds(seconds: float) -> str:
    return "-" if pd.isna(seconds) else f"{seconds * 1e6:,.2f}" if seconds < 1e-4 else f"{seconds * 1e6:,.0f}"


def times_table(frame: pd.DataFrame, scenario: str) -> str:
    """Per-problem median times in microseconds: one row per subject, one column per size."""
    part = frame[frame.scenario == scenario]
    pivot = part.pivot_table(index="subject", columns="n", values="per_problem_s", aggfunc="first")
    order = [s for s in built_ins() if s in pivot.index] + sorted(s for s in pivot.index if s not in built_ins())
    pivot = pivot.loc[order]
    table = pd.DataFrame({"subject": [f"`{s}`" if s in built_ins() else s for s in pivot.index]})
    for n in pivot.columns:
        table[f"N = {n:,}"] = [_microseconds(v) for v in pivot[n]]
    return markdown_table(table)


def targets_table(frame: pd.DataFrame) -> tuple[str, int, int]:
    """(markdown, targets met, targets checked) over every built-in estimator."""
    rows, met, checked = [], 0, 0
    for target in TARGETS:
        cells = [target.description]
        for name in built_ins():
            value = target.value(frame, name)
            if pd.isna(value):
                cells.append("not measured")
                continue
            checked += 1
            ok = value <= target.bound
            met += ok
            shown = f"{value * 1e6:.2f} us" if target.reference is None else f"{value:.2f}x"
            cells.append(f"{shown} {'met' if ok else f'missed ({value / target.bound:.2f}x over)'}")
        rows.append(cells)
    return markdown_table(pd.DataFrame(rows, columns=["target", *(f"`{n}`" for n in built_ins())])), met, checked


WHY = """\
What sets the costs:
- A single call on the compiled path is a fixed cost of Python (the registry's dispatch, the lean entry's type
  and shape checks, one kernel call) plus one pass over the points. open3d's fit alone is one C++ call that
  checks nothing; the numpy conversion it needs costs more than the fit.
- From a few hundred points on, the pass over the data dominates. The kernel reads each coordinate once, in
  chunks summed in a fixed order (on threads from 131,072 points), as `A.T @ B` does in BLAS; at N = 1,000,000
  both are one pass over 48 MB, and their ratio moves with whatever else the machine runs.
- A batch spreads its problems over the machine's threads (from 64 problems); open3d has no batched fit. The
  rows marked "(numpy path)" are the reference implementation, which answers the problems the kernel leaves.
"""


def cold_start(frame: pd.DataFrame) -> list[str]:
    """The cold-start lines: the one-time compile, and a fresh process's import and first call on a warm cache."""
    row = frame[frame.scenario == "cold"]
    if not len(row):
        return ["Not measured in this run."]
    row = row.iloc[0]
    compared = []
    if isinstance(row.get("baseline_compile_s"), list) and isinstance(row.get("current_compile_s"), list):
        baseline, current = float(np.median(row.baseline_compile_s)), float(np.median(row.current_compile_s))
        compared = [
            f"- In the same run, compiled alternately twice each into empty caches: this code {current:.0f} s "
            f"against {baseline:.0f} s for the code of commit {row.baseline_commit} ({current / baseline:.2f}x; "
            "`make bench RIGIDBENCH_COMPILE_BASELINE=<commit>`)."
        ]
    return [
        "- Compiling every kernel into an empty cache (`python -m rigidbench.estimators.compiled`, which `make setup` "
        f"runs): {row.median_s:.0f} s, once per machine and version of the kernels.",
        *compared,
        f"- A fresh process after that: `from rigidbench import estimators` {row.import_s:.2f} s, then its first "
        f"estimate {row.first_call_s:.2f} s (importing numba and loading the cached kernels; target: at most 1 s), "
        "median of 5 processes.",
    ]


def scale_runs(document: dict | None) -> dict[str, dict]:
    """The scale benchmark's runs by subject (each its extra_info and wall time); none in a JSON from before it."""
    runs = {}
    for bench in (document or {}).get("benchmarks", []):
        info = bench["extra_info"]
        if info.get("scenario") == "scale":
            runs[info["subject"]] = info | {"wall_s": bench["stats"]["median"]}
    return runs


def best_split(seconds: list[float], workers: int, once: float = 0.0) -> float:
    """The shortest makespan of cells taking these times on `workers` workers, each worker that runs any also
    paying `once`: every assignment is tried, which is cheap for the handful of cells of a scale config."""
    return min(
        max(
            sum(t for t, w in zip(seconds, assignment, strict=True) if w == k) + once * (k in assignment)
            for k in range(workers)
        )
        for assignment in itertools.product(range(workers), repeat=len(seconds))
    )


@dataclass(frozen=True)
class ScaleFigures:
    """The speed-up measured on Dask, and what the in-process cell times predict for that many workers."""

    speed_up: float  # in-process wall time / on-Dask wall time
    split: float  # in-process time / the best split of the in-process cell times
    once_s: float  # one-time work: the first cell's time beyond the median of the others
    split_with_once: float  # as `split`, the first cell less `once_s`, which every worker pays


def _figures(runs: dict[str, dict]) -> ScaleFigures | None:
    if Subject.SCALE_IN_PROCESS not in runs or Subject.SCALE_ON_DASK not in runs:
        return None
    alone, dask = runs[Subject.SCALE_IN_PROCESS], runs[Subject.SCALE_ON_DASK]
    cells = [seconds for _, seconds in alone["cell_seconds"]]
    once = max(0.0, cells[0] - float(np.median(cells[1:]))) if len(cells) > 1 else 0.0
    total, workers = sum(cells), dask["workers"]
    return ScaleFigures(
        alone["wall_s"] / dask["wall_s"],
        total / best_split(cells, workers),
        once,
        total / best_split([cells[0] - once, *cells[1:]], workers, once),
    )


def scale_section(runs: dict[str, dict]) -> list[str]:
    """The "Scale: cells on Dask" lines of results/benchmarks.md; none when the JSON has no scale runs."""
    if not runs:
        return []
    first = next(iter(runs.values()))
    sizes = ", ".join(str(n) for n in first["sizes"])
    rows = [
        [
            run["subject"],
            run["workers"],
            f"{run['wall_s']:.1f}",
            f"{run['cells_per_s']:.3g}",
            f"{run['estimates_per_s']:,.0f}",
            ", ".join(f"{m:,.0f}" for m in run["peak_mib_per_worker"]),
        ]
        for run in runs.values()
    ]
    columns = ["executor", "processes running cells", "wall s", "cells/s", "estimates/s", "peak MiB per process"]
    lines = [
        "## Scale: cells on Dask",
        "",
        f"`{first['config']}` (`experiments/configs/scale/`, not part of `make reproduce`): the Table 3 protocol "
        f"with {first['point_sets']:,} point sets x {first['noise_draws']} noise draws at N = {sizes}, "
        f"{first['estimators']} estimators: {first['cells']} cells, {first['estimates']:,} estimates. Each executor "
        f"ran every cell once (`runner.tables`), on a machine with {first['cpu_count']} logical cores.",
        "",
        markdown_table(pd.DataFrame(rows, columns=columns)),
        "",
    ]
    if Subject.SCALE_IN_PROCESS in runs:
        lines += [
            f"Peak memory: in-process, the whole benchmark process's, earlier benchmarks included "
            f"({runs[Subject.SCALE_IN_PROCESS]['peak_before_mib']:,.0f} MiB before this run); on Dask, each "
            "worker's own process's.",
            "",
        ]
    figures = _figures(runs)
    if figures is None:
        return [*lines, "No run on Dask in this benchmark run, so no speed-up.", ""]
    alone, dask = runs[Subject.SCALE_IN_PROCESS], runs[Subject.SCALE_ON_DASK]
    cells = ", ".join(f"{seconds:.1f} s (N = {n})" for n, seconds in alone["cell_seconds"])
    busy = ", ".join(
        f"worker {i} {sum(times):.1f} s ({len(times)} cells)" for i, times in enumerate(dask["worker_cell_seconds"], 1)
    )
    differing = dask["differing_columns"]
    same = (
        f"The tables on the workers differ from the in-process ones in {', '.join(f'`{c}`' for c in differing)}, "
        "where they must be the same bytes (docs/design.md, Sec. 16): the benchmark fails."
        if differing
        else "The tables on the workers are the in-process ones, value for value."
    )
    workers_threads = sorted({_threads(environment) for environment in dask["thread_environment"]})
    in_process_threads = _threads(alone["thread_environment"][0])
    threads = (
        []
        if workers_threads == [in_process_threads]
        else [
            f"- Threads: the workers ran with {' or '.join(workers_threads)} (Dask's default), in-process with "
            f"{in_process_threads}. What numpy hands to BLAS or OpenMP may use every core in-process and one per "
            "worker on Dask, and a sum those libraries split over threads may round differently."
        ]
    )
    return [
        *lines,
        f"**Speed-up on {dask['workers']} local workers against in-process: {figures.speed_up:.2f}x**, on "
        f"{dask['cpu_count']} logical cores. Starting the cluster and loading the kernels on its workers took "
        f"{dask['startup_s']:.1f} s, not counted. {same}",
        "",
        "What limits it:",
        f"- The cells themselves. In-process they took {cells}. Split as well as possible over {dask['workers']} "
        f"workers, those times give {figures.split:.2f}x.",
        "- One-time work: the first cell of a process also computes what its later cells reuse (for this kind, the "
        "distribution behind the limits table, cached per process), once in-process but once per worker on Dask. "
        f"Taken as the first cell's time beyond the median of the others ({figures.once_s:.1f} s) and paid by "
        f"every worker, the best split gives {figures.split_with_once:.2f}x.",
        *threads,
        f"- Computing cells took {busy}; the rest of the {dask['wall_s']:.1f} s is scheduling and moving cells and "
        "tables.",
        f"- {dask['workers']} workers on {dask['cpu_count']} logical cores, shared with whatever else the machine "
        f"runs, cannot exceed {min(dask['workers'], dask['cpu_count'])}x.",
        "",
    ]


def _threads(environment: dict[str, str | None]) -> str:
    """The thread variables a process was started with, as NAME=value."""
    return ", ".join(f"{name}={value}" for name, value in environment.items() if value is not None) or "none set"


def scale_summary(path: Path) -> str:
    """The report's line on the scale runs: the speed-up on local workers, with the core count; "" without them."""
    if not Path(path).is_file():
        return ""
    runs = scale_runs(json.loads(Path(path).read_text()))
    figures = _figures(runs)
    if figures is None:
        return ""
    alone, dask = runs[Subject.SCALE_IN_PROCESS], runs[Subject.SCALE_ON_DASK]
    return (
        f"Scale (`{dask['config']}`, {dask['cells']} cells, {dask['estimates']:,} estimates): {dask['workers']} local "
        f"Dask workers ran it in {dask['wall_s']:.1f} s against {alone['wall_s']:.1f} s in-process, a "
        f"{figures.speed_up:.2f}x speed-up on {dask['cpu_count']} logical cores (the best split of its "
        f"cells, timed in-process, gives {figures.split_with_once:.2f}x with the one-time work repeated on every "
        "worker)."
    )


def render(frame: pd.DataFrame, machine: dict, document: dict | None = None) -> str:
    """The Markdown of results/benchmarks.md (with the scale section when `document`, the JSON, holds its runs)."""
    targets, met, checked = targets_table(frame)
    cpu = machine.get("cpu", {}).get("brand_raw", machine.get("processor", "unknown CPU"))
    return "\n".join(
        [
            "# Benchmarks",
            "",
            "_Written by `rigidbench bench-report` from `results/benchmarks.json` (`make bench`); medians of "
            "pytest-benchmark rounds, all measured in one run._",
            "",
            f"Machine: {cpu}, {machine.get('cpu', {}).get('count', '?')} CPUs, Python "
            f"{machine.get('python_version', '?')}.",
            "",
            "## Targets",
            "",
            f"{met} of {checked} target checks met.",
            "",
            targets,
            "",
            WHY,
            "## Single problem: microseconds per call",
            "",
            times_table(frame, "single"),
            "",
            "## Batches of 10,000 problems: microseconds per problem",
            "",
            "open3d has no batched fit: it is timed over 1,000 calls, one per problem.",
            "",
            times_table(frame, "batch"),
            "",
            "## Cold start",
            "",
            *cold_start(frame),
            "",
            *scale_section(scale_runs(document)),
        ]
    )


def slim(document: dict) -> dict:
    """The pytest-benchmark document without each benchmark's raw round times (tens of MB for this suite)."""
    benchmarks = [
        bench | {"stats": {k: v for k, v in bench["stats"].items() if k != "data"}} for bench in document["benchmarks"]
    ]
    return document | {"benchmarks": benchmarks}


def write_report(json_path: Path, markdown_path: Path, summary_path: Path | None = None) -> list[Path]:
    """results/benchmarks.md from a pytest-benchmark run, and optionally its slimmed JSON to commit."""
    from .atomic import check_writable_folder, write_atomically

    for path, option in ((markdown_path, "--out"), (summary_path, "--summary")):
        if path is not None:
            check_writable_folder(Path(path).parent, [Path(path).name], what=f"{option} {path}: its folder")
    frame, machine = load(json_path)
    write_atomically(markdown_path, render(frame, machine, _document(json_path)))
    written = [markdown_path]
    if summary_path is not None:
        document = slim(_document(json_path))
        write_atomically(summary_path, json.dumps(document, indent=1, sort_keys=True) + "\n")
        written.append(summary_path)
    return written


def _normalised(frame: pd.DataFrame) -> pd.Series:
    """Each benchmark's time over its run's reference of the same scenario and size."""
    reference = {"single": Subject.MATMUL, "batch": Subject.BATCHED_MATMUL}
    values = {}
    for row in frame.itertuples():
        values[row.name] = row.per_problem_s / _time(frame, row.scenario, row.n, reference[row.scenario])
    return pd.Series(values)


def compare(baseline: Path, current: Path, band: float = NOISE_BAND) -> tuple[list[str], list[str]]:
    """(a line per benchmark, the regressions): time relative to the run's reference, baseline vs current."""
    # The cold start and the scale runs are single wall times with no reference of their own run: not compared.
    old, new = (
        _normalised(frame[frame.scenario.isin(["single", "batch"])]) for frame in (load(baseline)[0], load(current)[0])
    )
    lines, regressions = [], []
    for name in sorted(set(old.index) & set(new.index)):
        change = new[name] / old[name] - 1
        flag = change > band
        line = f"{'REGRESSION' if flag else 'ok':<10} {change:+7.1%}  {name}"
        lines.append(line)
        if flag:
            regressions.append(line)
    missing = sorted(set(old.index) ^ set(new.index))
    lines += [f"{'only in one run':<10}          {name}" for name in missing]
    return lines, regressions


def summary_rows(path: Path) -> list[list[str]]:
    """Rows of the report's "which estimator when" table that the benchmarks support, if they were run."""
    if not Path(path).is_file():
        return []
    frame, _ = load(path)
    rows = []
    batch = frame[(frame.scenario == "batch") & (frame.n == 30) & frame.subject.isin(built_ins())]
    open3d = frame[(frame.scenario == "batch") & (frame.n == 30) & (frame.subject == Subject.OPEN3D_PER_PROBLEM)]
    if len(batch):
        from .kinds.timing.report import SPEED_MARGIN, indistinguishable_from_fastest

        group = indistinguishable_from_fastest(batch.set_index("subject"), "per_problem_s", "low_s", "high_s")
        times = batch.set_index("subject").loc[group].per_problem_s * 1e6
        use = (
            f"`{group[0]}`, batched"
            if len(group) == 1
            else (f"any of {', '.join(f'`{n}`' for n in group)}, batched (within {SPEED_MARGIN}x of each other)")
        )
        against = f", against {open3d.per_problem_s.iloc[0] * 1e6:.2f} us for open3d per call" if len(open3d) else ""
        rows.append(
            [
                "many small problems (RANSAC, Monte Carlo)",
                use,
                f"{times.min():.2f}-{times.max():.2f} us per problem at N = 30{against}",
            ]
        )
    large = frame[(frame.scenario == "single") & (frame.n == 1_000_000) & frame.subject.isin(built_ins())]
    if len(large):
        rows.append(
            [
                "one large cloud (an ICP step)",
                "any built-in",
                f"{large.per_problem_s.min() * 1e3:.1f}-{large.per_problem_s.max() * 1e3:.1f} ms at 1,000,000 "
                "points; the sums dominate",
            ]
        )
    return rows
